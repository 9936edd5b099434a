# How many actions of a schedule revision one robot has completed; published by its agent on
# /termes/action_counts (RELIABLE + TRANSIENT_LOCAL) after every action another robot waits for,
# and when it stops. Other robots start the actions that wait for it when its count passes them.
std_msgs/Header header
string robot_id
# The revision (ScheduleRevision.epoch and .number) the count belongs to.
string epoch
int32 number
uint32 done
# The robot will complete no more actions of this revision (its part ended, it went home, or a
# newer revision stopped it); stranded: it stopped on the grid, unable to get home.
bool stopped
bool stranded
# The world's count of accepted actions after the robot's last action: a world state at least
# this fresh shows its effect.
uint32 world_actions
