# The simulated world's ground truth; published by the world node on /termes/world/state.
std_msgs/Header header
# The plan whose grid this is ("" before the first plan).
string plan_id
termes_msgs/HeightMap heights
termes_msgs/RobotPose[] robots
# Physical actions accepted and refused so far, and the last refusal's reason.
uint32 actions_accepted
uint32 actions_refused
string last_refusal
# Whether robots have bodies (false under the paper rules: robots pass through each other), and
# how many refusals were collisions (a cell taken, a swap, a block operation on a held cell).
bool collisions_modelled
uint32 collisions_refused
# Blocks dropped on the grid and picked up from it.
uint32 blocks_dropped
uint32 blocks_picked_up
# Block accounting: taken from the reservoir - returned to it = blocks on the grid + blocks
# carried by robots on the world + blocks held by retired (dead) robots.
uint32 blocks_taken_from_reservoir
uint32 blocks_returned_to_reservoir
uint32 blocks_held_by_retired
# The world's record of the plan's steps whose block moved, and the robot that moved it
# (parallel arrays, in the order the blocks moved): what the coordinator counts as done.
uint32[] done_steps
string[] done_by
