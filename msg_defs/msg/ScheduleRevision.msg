# A revision of the schedule a build runs under dag rules (docs/execution.md): one part per
# robot, executed as an action dependency graph. Published by the coordinator on
# /termes/schedule (RELIABLE + TRANSIENT_LOCAL) whenever it changes.
uint8 PHASE_GATHERING=0
uint8 PHASE_RUNNING=1
uint8 PHASE_DRAINING=2
uint8 PHASE_FINISHED=3
uint8 PHASE_STUCK=4

std_msgs/Header header
string plan_id
# One per coordinator start; revision numbers count within it (-1 before the first).
string epoch
int32 number
# One of PHASE_*. DRAINING: finish the step you are in, then stop at the reservoir.
uint8 phase
# Why the build is stuck (PHASE_STUCK); empty otherwise.
string detail
# robot_ids[slot] runs parts[slot] (the revision numbered `number`).
string[] robot_ids
termes_msgs/RobotPart[] parts
# Members of the revision whose remaining actions will never happen (PHASE_DRAINING): a wait on
# one of them is void.
string[] gone
# The offline makespan of the revision's schedule, in time units (one move or block operation).
uint32 makespan
