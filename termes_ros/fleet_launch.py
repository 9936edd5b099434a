"""Building blocks of the launch files in ``launch/``: their arguments, the DDS environment of
their nodes, and the nodes themselves (the lists of :mod:`termes_ros.fleet.deployment`).

Imported by ``central.launch.py`` and ``agents.launch.py`` only (it needs the ``launch`` and
``launch_ros`` packages, which ``termes`` itself does not); ``team.launch.py`` includes those
two. Every launch file takes ``params_file``, ``domain_id``, ``discovery_range`` and
``static_peers``; see :func:`environment` for how the last three meet the user's environment.
"""

from __future__ import annotations

import os
from typing import Any

from ament_index_python.packages import get_package_share_directory
from launch.action import Action
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, SetEnvironmentVariable
from launch.launch_context import LaunchContext
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from termes_ros.fleet.deployment import (agent_nodes, central_nodes, describe_discovery,
                                         discovery_settings, NodeSpec, robot_ids)
from termes_ros.planning.errors import TermesInputError

PACKAGE = 'termes_ros'
RESPAWN_DELAY_SECONDS = 1.0
"""Pause before a node with ``respawn`` is started again."""
_RESOLVED = 'termes_discovery'
"""Launch configuration holding the settings once resolved, so an included file that resolves
the same again does not log them twice."""


def _value(context: LaunchContext, name: str) -> str:
    return LaunchConfiguration(name).perform(context)


def _number(context: LaunchContext, name: str) -> int:
    text = _value(context, name)
    if not text.strip().isdigit():
        raise TermesInputError(f'{name} must be a whole number, got {text!r}')
    return int(text)


def common_arguments() -> list[Action]:
    """``params_file`` (default: the installed config/team.yaml) and the discovery arguments,
    each empty by default (empty: from the environment)."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config', 'team.yaml')
    return [
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for every node'),
        DeclareLaunchArgument('domain_id', default_value='',
                              description='ROS_DOMAIN_ID of the nodes (default: the '
                              "environment's, else 0)"),
        DeclareLaunchArgument('discovery_range', default_value='',
                              description='ROS_AUTOMATIC_DISCOVERY_RANGE: OFF, LOCALHOST, SUBNET '
                              "or SYSTEM_DEFAULT (default: the environment's, else LOCALHOST)"),
        DeclareLaunchArgument('static_peers', default_value='',
                              description='ROS_STATIC_PEERS, addresses separated by ";" '
                              "(default: the environment's)"),
    ]


def _environment(context: LaunchContext) -> list[Action]:
    settings = discovery_settings(context.environment, _value(context, 'domain_id'),
                                  _value(context, 'discovery_range'),
                                  _value(context, 'static_peers'))
    actions: list[Action] = [SetEnvironmentVariable(k, v) for k, v in settings.items()]
    summary = describe_discovery(settings)
    if context.launch_configurations.get(_RESOLVED) != summary:
        context.launch_configurations[_RESOLVED] = summary
        actions.append(LogInfo(msg=f'termes nodes run with {summary}'))
    return actions


def environment() -> OpaqueFunction:
    """Sets the nodes' discovery variables: each launch argument that is given, else the
    variable already in the environment, else ROS_DOMAIN_ID 0 and
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (so that nothing leaves this machine unless asked);
    logs the result once. A bad domain or range stops the launch with its one-line reason."""
    return OpaqueFunction(function=_environment)


def _nodes(specs: list[NodeSpec], params_file: str) -> list[Node]:
    return [Node(package=PACKAGE, executable=s.executable, name=s.executable,
                 namespace=s.namespace or None, output='screen',
                 parameters=[params_file, dict(s.parameters)], respawn=s.respawn,
                 respawn_delay=RESPAWN_DELAY_SECONDS) for s in specs]


def _central(context: LaunchContext) -> list[Node]:
    specs = central_nodes(_value(context, 'structure'), _number(context, 'robots'),
                          _value(context, 'rules'))
    return _nodes(specs, _value(context, 'params_file'))


def central() -> list[Any]:
    """The whole of ``central.launch.py``: its arguments, the environment, then world,
    coordinator and planner (``structure``, ``robots``, ``rules`` override the parameter
    file)."""
    return [
        DeclareLaunchArgument('structure', default_value='castle',
                              description='structure file or built-in name'),
        DeclareLaunchArgument('robots', default_value='3',
                              description='robot count the planner cuts batches for'),
        DeclareLaunchArgument('rules', default_value='dag',
                              description='synchronization rules: paper or dag'),
        *common_arguments(), environment(), OpaqueFunction(function=_central),
    ]


def _agents(context: LaunchContext) -> list[Node]:
    ids = robot_ids(_value(context, 'robot_ids'), _number(context, 'count'),
                    _value(context, 'prefix'), _number(context, 'first'))
    return _nodes(agent_nodes(ids), _value(context, 'params_file'))


def agents() -> list[Any]:
    """The whole of ``agents.launch.py``: its arguments, the environment, then one agent per
    robot id (``robot_ids``, else ``count`` ids ``<prefix><first>`` ...), each in namespace
    ``/<robot_id>``."""
    return [
        DeclareLaunchArgument('robot_ids', default_value='',
                              description='robot ids separated by commas, e.g. robot4,robot5 '
                              '(default: count, prefix, first)'),
        DeclareLaunchArgument('count', default_value='3', description='number of agents'),
        DeclareLaunchArgument('prefix', default_value='robot', description='robot id prefix'),
        DeclareLaunchArgument('first', default_value='1',
                              description='number of the first robot id'),
        *common_arguments(), environment(), OpaqueFunction(function=_agents),
    ]
