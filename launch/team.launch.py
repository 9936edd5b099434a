"""Launch a termes team: planner, coordinator, world and one agent per robot (``/robotN``).

    ros2 launch termes_ros team.launch.py robots:=3 structure:=castle rules:=paper
    ros2 launch termes_ros team.launch.py params_file:=/path/to/team.yaml robots:=5

Launch arguments: ``robots`` (agent count; also the planner's batch size), ``structure``,
``rules`` (paper or dag), ``params_file`` (default: the installed config/team.yaml; the
arguments above override it). Keep DDS on this machine with
``export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and pick a ``ROS_DOMAIN_ID``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'termes_ros'


def _team(context, *args, **kwargs):
    """The nodes, once the launch arguments are known (the agent count decides the list)."""
    robots = int(LaunchConfiguration('robots').perform(context))
    params = LaunchConfiguration('params_file').perform(context)
    planner_overrides = {
        'robots': robots,
        'structure': LaunchConfiguration('structure').perform(context),
        'rules': LaunchConfiguration('rules').perform(context),
    }
    nodes = [
        Node(package=PACKAGE, executable='world', name='world', output='screen',
             parameters=[params]),
        Node(package=PACKAGE, executable='coordinator', name='coordinator', output='screen',
             parameters=[params]),
        Node(package=PACKAGE, executable='planner', name='planner', output='screen',
             parameters=[params, planner_overrides]),
    ]
    for i in range(1, robots + 1):
        nodes.append(Node(package=PACKAGE, executable='agent', name='agent',
                          namespace=f'robot{i}', output='screen',
                          parameters=[params, {'robot_id': f'robot{i}'}]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    """Arguments, then the team."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config', 'team.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('robots', default_value='3', description='number of agents'),
        DeclareLaunchArgument('structure', default_value='castle',
                              description='structure file or built-in name'),
        DeclareLaunchArgument('rules', default_value='paper',
                              description='synchronization rules: paper or dag'),
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for every node'),
        OpaqueFunction(function=_team),
    ])
