"""Speed-aware schedules: ticks per action per robot, in the scheduler and in the referee."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from termes_ros.planning.dag import dag_schedule
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan, Step
from termes_ros.planning.planner import make_plan
from termes_ros.planning.reschedule import schedule_rest
from termes_ros.planning.simulate import GROUND
from termes_ros.planning.structure import load_structure, random_structure
from termes_ros.planning.timing import action_ticks, makespan, occupancy, positions, replay
from termes_ros.planning.timing import TICKS, Timed

CASTLE = make_plan(load_structure('castle'), tree='rays')
SMALL = make_plan(random_structure(6, 6, 3, 0.3, np.random.default_rng(3)), tree='rays')


def step(i: int, op: str, cell: tuple[int, int], *path: tuple[int, int]) -> Step:
    return Step(i, 1, op, cell, tuple(path))


def test_action_ticks_from_speeds():
    assert action_ticks([1.0, 0.5, 1.5, 10.0]) == [4, 8, 3, 1]
    assert action_ticks([1.0, 1.0]) is None and action_ticks([0.7] * 3) is None
    assert action_ticks(None) is None and action_ticks([]) is None
    with pytest.raises(ValueError):
        action_ticks([1.0, 0.0])


def test_one_tick_per_action_is_the_unit_time_model():
    for s in CASTLE.steps[:20]:
        assert occupancy(s) == [(k, c) for k, c in enumerate(positions(s)) if c is not GROUND]
    assert dag_schedule(SMALL, 3, ticks=[1, 1, 1]) == dag_schedule(SMALL, 3)


def test_a_move_of_several_ticks_holds_both_its_cells():
    s = step(0, 'add', (0, 1), (0, 0))  # reservoir, in, drop, out
    assert occupancy(s, 3) == [(4, (0, 0)), (5, (0, 0)), (6, (0, 0)), (7, (0, 0)), (8, (0, 0)),
                               (9, (0, 0)), (10, (0, 0)), (11, (0, 0))]


def test_replay_rejects_a_swap_between_ground_and_entry_in_ticks():
    plan = Plan([[0, 1, 1]], 0, [[0, 1, 1]], [(0, 0)], [(0, 1, 0, 0), (0, 2, 0, 1)], [
        step(0, 'add', (0, 2), (0, 0), (0, 1)), step(1, 'add', (0, 1), (0, 0))])
    # Robot 0 (2 ticks an action) crosses from the entry to the ground in ticks 10 and 11;
    # robot 1 (3 ticks) starting at 8 steps on from the ground in ticks 11 to 13.
    result = replay(plan, [Timed(0, 0, 0), Timed(1, 1, 8)], 2, ticks=[2, 3])
    assert not result.ok and 'swap' in result.error and result.time == 11
    assert replay(plan, [Timed(0, 0, 0), Timed(1, 1, 9)], 2, ticks=[2, 3]).ok
    timed = dag_schedule(plan, 2, ticks=[2, 3])
    assert replay(plan, timed, 2, ticks=[2, 3]).ok


def test_replay_holds_a_block_operation_for_all_its_ticks():
    plan = Plan([[1, 1]], 0, [[1, 1]], [(0, 0)], [(0, 1, 0, 0)], [
        step(0, 'add', (0, 1), (0, 0)), step(1, 'add', (0, 0))])
    # Robot 1 (3 ticks) drops on the root in ticks 3 to 5; robot 0 stands on it at 5 and 6.
    result = replay(plan, [Timed(0, 0, 3), Timed(1, 1, 0)], 2, ticks=[1, 3])
    assert not result.ok and result.step_id == 1 and 'is on [0, 0]' in result.error
    assert replay(plan, [Timed(0, 0, 0), Timed(1, 1, 1)], 2, ticks=[1, 3]).ok
    assert 'ticks per action' in replay(plan, [Timed(0, 0, 0), Timed(1, 1, 1)], 2,
                                        ticks=[1]).error


def test_faster_robots_get_more_work():
    timed = dag_schedule(CASTLE, 2, ticks=[2, 8])
    assert replay(CASTLE, timed, 2, ticks=[2, 8]).ok
    fast = sum(t.robot == 0 for t in timed)
    assert fast > 2 * (len(timed) - fast)
    # a robot at twice the pace and one at half (mean 1.25) beat two at the pace
    assert makespan(CASTLE, timed, [2, 8]) < TICKS * makespan(CASTLE, dag_schedule(CASTLE, 2))


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(['castle', 'small']),
       ticks=st.lists(st.integers(1, 8), min_size=2, max_size=4))
def test_speed_aware_schedules_pass_the_referee(name, ticks):
    plan = CASTLE if name == 'castle' else SMALL
    timed = dag_schedule(plan, len(ticks), ticks=ticks)
    result = replay(plan, timed, len(ticks), ticks=ticks)
    assert result.ok, result.error


def test_the_steps_left_are_scheduled_for_the_robots_speeds():
    heights = np.zeros(CASTLE.shape, dtype=int)
    done = range(10)
    for s in CASTLE.steps[:10]:
        heights[s.cell] += s.delta
    paced = schedule_rest(CASTLE, done, heights, 2, speeds=[0.5, 2.0])
    assert paced.steps == len(CASTLE.steps) - 10
    assert len(paced.parts[1].steps) > 2 * len(paced.parts[0].steps)
    assert schedule_rest(CASTLE, done, heights, 2, [1.0, 1.0]) == schedule_rest(
        CASTLE, done, heights, 2)
    for bad in ([1.0], [1.0, -1.0]):
        with pytest.raises(TermesInputError):
            schedule_rest(CASTLE, done, heights, 2, bad)
