# Where the world has a robot: on the grid at a cell, or off it at the reservoir.
string robot_id
bool on_grid
termes_msgs/Cell cell
bool carrying_block
