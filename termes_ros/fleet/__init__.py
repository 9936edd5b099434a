"""ROS-free fleet logic the nodes delegate to: coordinator rules, journal, world physics,
robot drivers, the agent loop and the rule observer."""
