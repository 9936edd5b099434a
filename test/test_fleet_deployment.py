"""One host's share of a fleet: node lists, robot ids, discovery settings, the ``termes
central`` / ``termes agents`` command lines and bad input, and an agent alone saying that it
cannot reach the coordinator."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest

from termes_ros.cli.host import node_commands
from termes_ros.cli.main import main
from termes_ros.fleet.deployment import (agent_nodes, central_nodes, describe_discovery,
                                         discovery_settings, robot_ids)
from termes_ros.planning.errors import TermesInputError


def test_central_nodes_start_the_world_first_and_plan_with_the_options():
    specs = central_nodes('castle', 4, 'dag')
    assert [s.executable for s in specs] == ['world', 'coordinator', 'planner']
    assert all(s.namespace == '' for s in specs)
    assert specs[2].parameters == {'structure': 'castle', 'robots': 4, 'rules': 'dag'}


def test_central_nodes_leave_the_world_to_the_agents_host_when_asked():
    specs = central_nodes('castle', 3, 'paper', world=False)
    assert [s.executable for s in specs] == ['coordinator', 'planner']


def test_each_agent_runs_in_the_namespace_of_its_robot_id():
    specs = agent_nodes(['robot4', 'robot5'])
    assert [(s.label, s.executable, s.namespace, dict(s.parameters)) for s in specs] == [
        ('robot4', 'agent', 'robot4', {'robot_id': 'robot4'}),
        ('robot5', 'agent', 'robot5', {'robot_id': 'robot5'})]


@pytest.mark.parametrize('names, count, prefix, first, ids', [
    ('robot4,robot5', 3, 'robot', 1, ['robot4', 'robot5']),
    ('robot4, robot5 ', 3, 'robot', 1, ['robot4', 'robot5']),
    (['a', 'b_2'], 3, 'robot', 1, ['a', 'b_2']),
    ('', 2, 'robot', 4, ['robot4', 'robot5']),
    ('', 3, 'r', 0, ['r0', 'r1', 'r2']),
])
def test_robot_ids_from_a_list_or_a_count(names, count, prefix, first, ids):
    assert robot_ids(names, count, prefix, first) == ids


@pytest.mark.parametrize('names, count, prefix, first, message', [
    ('robot1,robot1', 3, 'robot', 1, 'unique'),
    ('4robot', 3, 'robot', 1, 'namespace'),
    ('robot-1', 3, 'robot', 1, 'namespace'),
    ('', 0, 'robot', 1, 'at least 1'),
    ('', 2, 'robot', -1, 'at least 0'),
    ('', 2, '9', 1, 'namespace'),
])
def test_bad_robot_ids_are_refused(names, count, prefix, first, message):
    with pytest.raises(TermesInputError, match=message):
        robot_ids(names, count, prefix, first)


def test_discovery_settings_take_arguments_then_environment_then_defaults():
    assert discovery_settings({}) == {'ROS_DOMAIN_ID': '0',
                                      'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env = {'ROS_DOMAIN_ID': '30', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
           'ROS_STATIC_PEERS': '10.0.0.1', 'ROS_DISCOVERY_SERVER': '10.0.0.1:11811'}
    assert discovery_settings(env) == env
    assert discovery_settings(env, '', '', '') == env
    assert discovery_settings(env, 7, 'localhost', '10.0.0.9;host2') == {
        'ROS_DOMAIN_ID': '7', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_STATIC_PEERS': '10.0.0.9;host2', 'ROS_DISCOVERY_SERVER': '10.0.0.1:11811'}


@pytest.mark.parametrize('domain, scope, message', [
    (233, None, 'domain id'), ('x', None, 'domain id'), (-1, None, 'domain id'),
    (None, 'WAN', 'discovery range'),
])
def test_bad_discovery_settings_are_refused(domain, scope, message):
    with pytest.raises(TermesInputError, match=message):
        discovery_settings({}, domain, scope)


def test_the_discovery_line_names_every_variable():
    line = describe_discovery({'ROS_DOMAIN_ID': '5', 'ROS_LOCALHOST_ONLY': '1'})
    assert line == ('ROS_DOMAIN_ID=5, ROS_AUTOMATIC_DISCOVERY_RANGE unset, ROS_STATIC_PEERS '
                    'unset, ROS_DISCOVERY_SERVER unset, ROS_LOCALHOST_ONLY=1')


def test_node_commands_read_parameter_files_before_their_own_parameters(tmp_path):
    params = tmp_path / 'team.yaml'
    params.write_text('{}\n')
    commands = node_commands(agent_nodes(['robot7']), [str(params)])
    cmd = commands['robot7']
    assert cmd[:3] == [sys.executable, '-m', 'termes_ros.nodes.agent']
    assert cmd[3:] == ['--ros-args', '-r', '__ns:=/robot7', '--params-file', str(params),
                       '-p', 'robot_id:=robot7']


@pytest.mark.parametrize('argv, message', [
    (['central', '--structure', 'no_such_structure'], 'no_such_structure'),
    (['central', '--robots', '0'], 'robot count'),
    (['central', '--domain-id', '999'], 'domain id'),
    (['central', '--params-file', 'no_such.yaml'], 'no_such.yaml'),
    (['agents', '--robots', 'robot1,robot1'], 'unique'),
    (['agents', '--robots', 'robot1', '--first', '3'], '--count'),
    (['agents', '--count', '2', '--discovery-range', 'WAN'], 'discovery range'),
])
def test_bad_fleet_requests_fail_in_one_line(argv, message, capsys, ros_env):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('termes: error:') and message in err and '\n' not in err


def test_termes_agents_refuses_robots_and_count_together(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['agents', '--robots', 'robot1', '--count', '2'])
    assert exc.value.code == 2
    assert 'not allowed with' in capsys.readouterr().err


def test_an_agent_alone_says_it_cannot_reach_the_coordinator(ros_env, tmp_path):
    """No coordinator in the test's domain: the agent must say so in its log, not wait in
    silence."""
    log = tmp_path / 'agent.log'
    with open(log, 'w') as out:
        agent = subprocess.Popen([sys.executable, '-m', 'termes_ros.nodes.agent', '--ros-args',
                                  '-r', '__ns:=/robot9'], env=ros_env, stdout=out,
                                 stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while (time.monotonic() < deadline and agent.poll() is None
               and 'cannot reach' not in log.read_text()):
            time.sleep(0.2)
    finally:
        agent.kill()
        agent.wait()
    warnings = [line for line in log.read_text().splitlines() if 'cannot reach' in line]
    assert warnings, log.read_text()
    assert re.search(r'robot9: cannot reach the coordinator for \d+ s', warnings[0])
    assert f'ROS_DOMAIN_ID={ros_env["ROS_DOMAIN_ID"]}' in warnings[0]
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in warnings[0]
