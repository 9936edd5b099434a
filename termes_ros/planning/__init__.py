"""ROS-free planning core: structures, workspace, trees, marker DP, plans, simulation.

Nothing under this package imports rclpy, so it can be used from a notebook or a test alone.
"""
