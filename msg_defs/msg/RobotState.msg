# What one robot is doing; published by its agent on <namespace>/state on every step start and
# end and at a steady rate.
string MODE_STARTING="starting"
string MODE_IDLE="idle"
string MODE_WAITING="waiting"
string MODE_WORKING="working"
string MODE_FINISHED="finished"
string MODE_FAILED="failed"
int64 NO_STEP=-1

std_msgs/Header header
string robot_id
# One of MODE_*.
string mode
# Human-readable detail (last refusal, wait reason); empty when there is nothing to say.
string detail
string plan_id
# Where the robot is: on the grid at cell (at that cell's height), or off it at the reservoir.
bool on_grid
termes_msgs/Cell cell
int32 height
bool carrying_block
# The step being executed (NO_STEP when none), its batch, and when it started.
int64 step_id
uint32 batch
builtin_interfaces/Time step_started
# The last step this robot finished, with its start and end times (NO_STEP before the first).
int64 last_step_id
builtin_interfaces/Time last_step_started
builtin_interfaces/Time last_step_finished
uint32 steps_done
