# How far the build is; published by the coordinator on /termes/progress on change and at a
# steady rate.
string STATE_WAITING_FOR_PLAN="waiting_for_plan"
string STATE_BUILDING="building"
string STATE_FINISHED="finished"
string STATE_REFUSED_PLAN="refused_plan"

std_msgs/Header header
# One of STATE_*.
string state
# Human-readable detail, e.g. why a plan was refused; empty when there is nothing to say.
string detail
string plan_id
# Synchronization rules in force (paper or dag).
string rules
# Paper rules: the batch being executed (1-based) and how many batches there are.
# DAG rules: the lowest batch that still has unfinished steps.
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
float64 elapsed_seconds
# Estimated seconds to completion at the current rate; -1 when unknown.
float64 eta_seconds
