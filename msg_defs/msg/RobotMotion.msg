# One accepted physical action of one robot, as the world performed it; published by the world
# node on /termes/world/motions (RELIABLE, deep history) so an observer can check collisions from
# the world's pose stream alone.
uint8 KIND_MOVE=0
uint8 KIND_LEAVE=1
uint8 KIND_PICK_UP=2
uint8 KIND_DROP=3
# The world took the robot off (its lease lapsed); dst is off the grid.
uint8 KIND_RETIRE=4

string robot_id
uint8 kind
# Where the robot was (on_grid false: at the reservoir) and the cell it entered or acted on
# (dst_on_grid false: the reservoir).
bool src_on_grid
termes_msgs/Cell src
bool dst_on_grid
termes_msgs/Cell dst
# When the action started and ended, by the world's clock.
builtin_interfaces/Time start
builtin_interfaces/Time end
