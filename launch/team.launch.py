"""Launch a termes team: planner, coordinator, world and one agent per robot (``/robotN``).

    ros2 launch termes_ros team.launch.py robots:=3 structure:=castle rules:=paper
    ros2 launch termes_ros team.launch.py params_file:=/path/to/team.yaml robots:=5 domain_id:=30

Launch arguments: ``robots`` (agent count; also the planner's batch size), ``structure``,
``rules`` (paper or dag), ``params_file`` (default: the installed config/team.yaml; the
arguments above override it), ``domain_id`` (the team's ``ROS_DOMAIN_ID``, default 43: not
``termes team``'s 42, so the two never share a graph). Every node runs with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: DDS stays on this machine.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'termes_ros'
DEFAULT_DOMAIN = '43'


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
    """Arguments, the localhost-only DDS environment, then the team."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config', 'team.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('robots', default_value='3', description='number of agents'),
        DeclareLaunchArgument('structure', default_value='castle',
                              description='structure file or built-in name'),
        DeclareLaunchArgument('rules', default_value='paper',
                              description='synchronization rules: paper or dag'),
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for every node'),
        DeclareLaunchArgument('domain_id', default_value=DEFAULT_DOMAIN,
                              description='ROS_DOMAIN_ID of the team'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        SetEnvironmentVariable('ROS_DOMAIN_ID', LaunchConfiguration('domain_id')),
        OpaqueFunction(function=_team),
    ])
