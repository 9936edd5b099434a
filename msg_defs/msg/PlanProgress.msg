# How far the build is; published by the coordinator on /termes/progress on change and at a
# steady rate.
uint8 STATE_WAITING_FOR_PLAN=0
uint8 STATE_BUILDING=1
uint8 STATE_FINISHED=2
uint8 STATE_REFUSED_PLAN=3
# The rules field before any plan is loaded.
uint8 RULES_NONE=255

std_msgs/Header header
# One of STATE_*.
uint8 state
# Human-readable detail, e.g. why a plan was refused; empty when there is nothing to say.
string detail
string plan_id
# Synchronization rules in force: Plan.RULES_PAPER or Plan.RULES_DAG (RULES_NONE before a plan).
uint8 rules
# Whether robots have bodies (dag rules: one cell each, never two on a cell); false under the
# paper rules, the paper's model, in which robots pass through each other.
bool bodies
# Schedule revisions cut so far (dag rules: /termes/schedule); 0 under paper rules.
uint32 revisions
# Batches are numbered from 0 in the paper schedule's order, as StepBatch.index.
# Paper rules: the batch being executed; DAG rules: the lowest batch with unfinished steps
# (0 when there are no batches). batches_total is how many there are.
uint32 current_batch
uint32 batches_total
uint32 steps_done
uint32 steps_in_progress
uint32 steps_total
float64 percent_done
# Blocks dropped on the grid and picked up from it by finished steps.
uint32 blocks_placed
uint32 blocks_removed
# Robots holding a live lease.
uint32 robots_active
# Steps whose robot lost its lease and that went back to the pool (or were found done).
uint32 steps_reclaimed
# Time since the first claim (to the last report once finished).
builtin_interfaces/Duration elapsed
# Estimated time to completion at the current rate; negative (-1 s) when unknown.
builtin_interfaces/Duration eta
