"""Robust execution of the action dependency graph (ROS-free): any delays, no collision."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from termes_ros.fleet.execution import Delays, execute
from termes_ros.planning.adg import action_graph
from termes_ros.planning.dag import dag_schedule
from termes_ros.planning.planner import make_plan
from termes_ros.planning.structure import load_structure, random_structure
from termes_ros.planning.timing import makespan, replay

CASTLE = make_plan(load_structure('castle'), tree='rays')
SMALL = make_plan(random_structure(6, 6, 3, 0.3, np.random.default_rng(3)), tree='rays')
SCHEDULES = {(plan_name, k): dag_schedule(plan, k)
             for plan_name, plan in (('castle', CASTLE), ('small', SMALL)) for k in (2, 4)}


def _check(result) -> None:
    assert result.refused == 0, result.first_refusal
    assert result.collisions.total == 0, result.collisions
    assert result.reached_target and not result.stuck


def test_without_delays_the_run_takes_the_offline_makespan():
    for k in (1, 3):
        timed = dag_schedule(CASTLE, k)
        result = execute(CASTLE, action_graph(CASTLE, timed, k))
        _check(result)
        assert result.makespan == makespan(CASTLE, timed)
        assert result.steps_done == len(CASTLE.steps)


def test_a_robot_waits_only_on_other_robots_actions():
    graph = action_graph(SMALL, SCHEDULES[('small', 4)], 4)
    for r, acts in enumerate(graph.robots):
        assert all(other != r for a in acts for other, _ in a.waits_for)
    assert any(a.waits_for for acts in graph.robots for a in acts)


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(['castle', 'small']), robots=st.sampled_from([2, 4]),
       speeds=st.lists(st.floats(0.2, 5.0), min_size=4, max_size=4),
       pause=st.floats(0.0, 0.5), pause_units=st.floats(0.0, 20.0), seed=st.integers(0, 10**6))
def test_any_delays_give_the_target_and_no_collision(name, robots, speeds, pause, pause_units,
                                                     seed):
    plan = CASTLE if name == 'castle' else SMALL
    graph = action_graph(plan, SCHEDULES[(name, robots)], robots)
    _check(execute(plan, graph, Delays(speeds, pause, pause_units, seed)))


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(['castle', 'small']),
       ticks=st.lists(st.integers(1, 8), min_size=2, max_size=4),
       speeds=st.lists(st.floats(0.2, 5.0), min_size=4, max_size=4),
       pause=st.floats(0.0, 0.5), pause_units=st.floats(0.0, 20.0), seed=st.integers(0, 10**6))
def test_speed_aware_graphs_under_any_delays_give_the_target_and_no_collision(
        name, ticks, speeds, pause, pause_units, seed):
    """The graph of a schedule in ticks (robots of uneven nominal speeds) keeps the safety
    argument, whatever speeds the robots really have."""
    plan = CASTLE if name == 'castle' else SMALL
    robots = len(ticks)
    timed = dag_schedule(plan, robots, ticks=ticks)
    assert replay(plan, timed, robots, ticks=ticks).ok
    graph = action_graph(plan, timed, robots, ticks)
    _check(execute(plan, graph, Delays(speeds, pause, pause_units, seed)))


def test_a_speed_aware_graph_runs_at_its_planned_makespan():
    ticks = [2, 4, 8]
    timed = dag_schedule(CASTLE, 3, ticks=ticks)
    result = execute(CASTLE, action_graph(CASTLE, timed, 3, ticks),
                     Delays([4 / d for d in ticks]))
    _check(result)
    assert result.makespan == pytest.approx(makespan(CASTLE, timed, ticks) / 4)


def test_the_world_catches_a_graph_without_its_dependencies():
    """The property above is not vacuous: dropping the waits lets robots collide."""
    graph = action_graph(SMALL, SCHEDULES[('small', 4)], 4)
    bare = type(graph)([[type(a)(a.step, a.time, a.action, ()) for a in acts]
                        for acts in graph.robots])
    result = execute(SMALL, bare, Delays([0.3, 3.0, 1.0, 2.0]))
    assert result.refused > 0 or not result.reached_target


def test_bench_execution_runs_clean_on_the_castle(capsys):
    from termes_ros.cli.main import main
    assert main(['bench', 'execution', '--robots', '2', '--structures', 'castle']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and all(' 0       0 ' in line for line in lines[1:])
