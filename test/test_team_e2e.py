"""End to end: ``termes team`` starts real processes on localhost DDS and builds structures.

Each run is checked by the team observer (from the robots' own published states, against the
planner's batches and the plan's dependencies) and by the world's final heights and refusals.
Each test's team runs in a domain of its own; its nodes are forked from the module's launcher
(``forked_nodes`` in conftest.py), which spares most of their start-up imports.
"""

from __future__ import annotations

import needs_ros  # noqa: F401 - skips this module without rclpy and termes_msgs
import numpy as np
import pytest

from termes_ros.cli.team_run import run_team, TeamOptions
from termes_ros.planning.planner import make_plan
from termes_ros.planning.reschedule import schedule_rest
from termes_ros.planning.structure import load_structure, random_structure, save_structure

pytestmark = pytest.mark.usefixtures('forked_nodes')


def _build(ros_env, structure: str, robots: int, rules: str, tmp_path, seconds: float = 0.0,
           tree: str = ''):
    opts = TeamOptions(structure, robots=robots, rules=rules, tree=tree,
                       domain_id=int(ros_env['ROS_DOMAIN_ID']), move_seconds=seconds,
                       pickup_seconds=seconds, drop_seconds=seconds, timeout=240.0,
                       log_dir=str(tmp_path / 'logs'))
    summary = run_team(opts)
    assert summary.error == ''
    assert summary.steps_total > 0
    assert summary.steps_done == summary.steps_total
    assert summary.heights_match_target
    assert summary.refused_actions == 0
    assert summary.count_problems == []
    assert summary.rule_violations == []
    assert summary.steps_executed == summary.steps_total
    assert summary.ok
    return summary


@pytest.mark.parametrize('rules', ['paper', 'dag'])
def test_three_robots_build_the_castle(ros_env, tmp_path, rules):
    summary = _build(ros_env, 'castle', 3, rules, tmp_path)
    assert summary.batches < summary.steps_total


def test_three_robots_build_a_random_15x15_under_paper_rules(ros_env, tmp_path):
    path = tmp_path / 'random15.txt'
    save_structure(random_structure(15, 15, 8, 0.3, np.random.default_rng(7)), path)
    # on mst (1507 steps; the team default, rays, makes 3003): a long build, kept to a length
    # the suite can afford on a loaded machine
    _build(ros_env, str(path), 3, 'paper', tmp_path, tree='mst')


def test_three_robots_build_a_random_10x10_under_dag_rules(ros_env, tmp_path):
    """Dag rules pay one world request per action (about 40000 for the 15x15 above, some
    minutes on a loaded machine), so the suite's long dag build is a smaller random one."""
    path = tmp_path / 'random10.txt'
    save_structure(random_structure(10, 10, 5, 0.3, np.random.default_rng(7)), path)
    _build(ros_env, str(path), 3, 'dag', tmp_path)


@pytest.mark.parametrize('rules', ['paper', 'dag'])
def test_one_robot_executes_the_sequential_plan(ros_env, tmp_path, rules):
    """Paper rules: the plan's order; dag rules: the order of the one robot's schedule."""
    summary = _build(ros_env, 'castle', 1, rules, tmp_path)
    plan = make_plan(load_structure('castle'))
    order = ([s.id for s in plan.steps] if rules == 'paper' else
             list(schedule_rest(plan, set(), np.zeros(plan.shape, dtype=int), 1).parts[0].steps))
    assert summary.executed_order == order


def test_timed_robots_act_one_action_at_a_time(ros_env, tmp_path):
    """Non-zero action times: every action is its own world request, checked on its own."""
    summary = _build(ros_env, 'castle', 2, 'paper', tmp_path, seconds=0.0005)
    assert summary.build_seconds > 0.0005 * summary.steps_total


def test_two_timed_robots_whose_paths_cross_build_without_collisions(ros_env, tmp_path):
    """Robots with bodies on one entry (every path crosses it), one request per action."""
    opts = TeamOptions('castle', robots=2, rules='dag', tree='mst',
                       domain_id=int(ros_env['ROS_DOMAIN_ID']), move_seconds=0.001,
                       pickup_seconds=0.001, drop_seconds=0.001, timeout=240.0,
                       log_dir=str(tmp_path / 'logs'))
    summary = run_team(opts)
    assert summary.ok, summary
    assert summary.collisions_modelled and summary.collisions_seen == []
    assert summary.collisions_refused == 0
