"""ROS-free planning core: structures, workspace, trees, marker DP, plans, simulation.

Nothing under this package imports rclpy, so it can be used from a notebook or a test alone.
The local search's two hot modules run compiled when a build of their current source exists
(:mod:`termes_ros.planning.native`); ``TERMES_PURE_PYTHON=1`` keeps them plain Python.
"""

from termes_ros.planning.native import native_dir as _native_dir

if (_compiled := _native_dir()) is not None:
    __path__.insert(0, _compiled)
