"""The simulator: hand-made legal and illegal plans, and tampered planner output."""

from __future__ import annotations

import dataclasses

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from termes_ros.planning.plan import Plan, Step
from termes_ros.planning.simulate import (
    GROUND, action_error, execute_step, move_error, path_is_walkable, simulate, simulate_steps)

ENTRY = [(0, 0)]


def step(i: int, wave: int, op: str, cell: tuple[int, int], *path: tuple[int, int]) -> Step:
    return Step(i, wave, op, cell, tuple(path))


def plan_of(target: list[list[int]], steps: list[Step], entries=ENTRY) -> Plan:
    """A plan whose ``structure`` is the whole target (pad 0); only target/entries/steps matter."""
    return Plan(target, 0, target, list(entries), [], steps)


# Build [[0, 2]] from the entry (0, 0): a one-block temporary ramp on the entry, removed after.
RAMP_PLAN = [
    step(0, 1, 'add', (0, 1), (0, 0)),
    step(1, 1, 'add', (0, 0)),
    step(2, 1, 'add', (0, 1), (0, 0)),
    step(3, 2, 'remove', (0, 0)),
]


def test_legal_plan_with_a_ramp():
    result = simulate(plan_of([[0, 2]], RAMP_PLAN))
    assert result.ok and result.error is None
    assert result.steps_done == 4
    assert result.heights.tolist() == [[0, 2]]


def test_empty_plan_of_an_empty_structure_is_valid_and_of_a_block_is_not():
    assert simulate(plan_of([[0, 0]], [])).ok
    result = simulate(plan_of([[0, 1]], []))
    assert not result.ok and result.cell == (0, 1) and result.step_id is None


def test_leftover_ramp_block_is_reported():
    result = simulate(plan_of([[0, 2]], RAMP_PLAN[:3]))
    assert not result.ok
    assert result.step_id is None and result.cell == (0, 0)
    assert result.steps_done == 3
    assert 'at height 1, target 0' in result.error


def test_dropping_on_the_wrong_height():
    # Standing on the entry at height 1 cannot drop on a cell of height 0.
    steps = [step(0, 1, 'add', (0, 0)), step(1, 1, 'add', (0, 1), (0, 0))]
    result = simulate(plan_of([[1, 1]], steps))
    assert not result.ok and result.step_id == 1 and result.cell == (0, 1)
    assert result.error == ('step 1 (add [0, 1]) from [0, 0]: '
                            'robot at height 1 cannot drop on a cell of height 0')
    assert result.heights.tolist() == [[1, 0]]
    assert result.steps_done == 1


def test_picking_up_needs_height_one_above():
    steps = [step(0, 1, 'add', (0, 1), (0, 0)), step(1, 2, 'remove', (0, 0))]
    result = simulate(plan_of([[0, 1]], steps))
    assert not result.ok and result.step_id == 1
    assert 'cannot pick up from a cell of height 0' in result.error


def test_climbing_two_is_illegal():
    # (0, 1) is raised to 2 over a ramp, then a robot tries to walk onto it from height 0.
    steps = RAMP_PLAN + [step(4, 3, 'add', (0, 2), (0, 0), (0, 1))]
    result = simulate(plan_of([[0, 2, 1]], steps))
    assert not result.ok and result.step_id == 4
    assert 'on the way in' in result.error
    assert 'robot at height 0 on [0, 0] cannot move to [0, 1] at height 2' in result.error


def test_entering_onto_a_high_entry_is_illegal():
    # Two entries; (0, 0) is raised to 2 from (0, 1), then a robot tries to enter at (0, 0).
    steps = [step(0, 1, 'add', (0, 1), (0, 0)), step(1, 1, 'add', (0, 0)),
             step(2, 1, 'add', (0, 0), (0, 1)), step(3, 1, 'add', (0, 1), (0, 0))]
    result = simulate(plan_of([[2, 2]], steps, [(0, 0), (0, 1)]))
    assert not result.ok and result.step_id == 3
    assert 'the ground cannot move to [0, 0] at height 2' in result.error


def test_path_must_start_at_an_entry():
    steps = [step(0, 1, 'add', (0, 0), (0, 1))]
    result = simulate(plan_of([[1, 0]], steps))
    assert not result.ok and 'not an entry cell' in result.error


def test_path_cells_must_be_adjacent():
    steps = [step(0, 1, 'add', (1, 2), (0, 0), (1, 1))]
    result = simulate(plan_of([[0, 0, 0], [0, 0, 1]], steps))
    assert not result.ok and '[0, 0] and [1, 1] are not adjacent' in result.error


def test_target_must_be_adjacent_to_the_last_path_cell():
    steps = [step(0, 1, 'add', (0, 2), (0, 0))]
    result = simulate(plan_of([[0, 0, 1]], steps))
    assert not result.ok and '[0, 2] is not adjacent to [0, 0]' in result.error


def test_acting_from_the_ground_needs_an_entry_cell():
    steps = [step(0, 1, 'add', (0, 1))]
    result = simulate(plan_of([[0, 1]], steps))
    assert not result.ok and 'can only act on an entry cell' in result.error


def test_target_on_its_own_path():
    steps = [step(0, 1, 'add', (0, 1), (0, 0), (0, 1), (0, 0))]
    result = simulate(plan_of([[0, 1]], steps))
    assert not result.ok and 'the target cell is on its own path' in result.error


def test_wave_parity_and_order():
    result = simulate(plan_of([[1]], [step(0, 2, 'add', (0, 0))]))
    assert not result.ok and 'wave 2 is even' in result.error
    steps = [step(0, 1, 'add', (0, 0)), step(1, 1, 'remove', (0, 0))]
    result = simulate(plan_of([[0]], steps))
    assert not result.ok and result.step_id == 1 and 'wave 1 is odd' in result.error
    result = simulate(plan_of([[0]], [step(0, 0, 'remove', (0, 0))]))
    assert not result.ok and 'waves are numbered from 1' in result.error
    steps = [step(0, 3, 'add', (0, 0)), step(1, 1, 'add', (0, 0))]
    result = simulate(plan_of([[2]], steps))
    assert not result.ok and 'wave 1 comes after wave 3' in result.error


def test_a_failed_step_leaves_the_grid_unchanged():
    heights = np.array([[1, 2], [2, 3]])
    before = heights.copy()
    # In: ground 0 -> (0, 0) at 1 -> (0, 1) at 2 -> (1, 1) at 3; (1, 0) at 2 is not 4: illegal.
    bad = step(8, 2, 'remove', (1, 0), (0, 0), (0, 1), (1, 1))
    assert 'cannot pick up from a cell of height 2' in execute_step(heights, bad, {(0, 0)})
    assert (heights == before).all()
    good = step(9, 2, 'remove', (0, 1), (0, 0))
    assert execute_step(heights, good, {(0, 0)}) is None
    assert heights.tolist() == [[1, 1], [2, 3]]


def test_cells_outside_the_grid_are_illegal_not_crashes():
    result = simulate(plan_of([[1]], [step(0, 1, 'add', (3, 3))]))
    assert not result.ok and 'outside the grid' in result.error
    result = simulate(plan_of([[0, 1]], [step(0, 1, 'add', (0, 1), (0, 0), (0, -1))]))
    assert not result.ok and 'outside the grid' in result.error


def test_an_unreachable_huge_target_is_a_verdict_not_a_crash():
    result = simulate(plan_of([[10 ** 20]], [step(0, 1, 'add', (0, 0))]))
    assert not result.ok and f'target {10 ** 20}' in result.error


def test_low_level_checks():
    grid = np.array([[0, 1, 3]])
    entries = {(0, 0)}
    assert move_error(grid, GROUND, (0, 0), entries) is None
    assert 'not an entry cell' in move_error(grid, GROUND, (0, 1), entries)
    assert move_error(grid, (0, 0), (0, 1), entries) is None
    assert 'cannot move' in move_error(grid, (0, 1), (0, 2), entries)
    assert action_error(grid, 'add', (0, 0), (0, 1), entries).endswith('of height 1')
    assert action_error(grid, 'remove', (0, 0), (0, 1), entries) is None
    assert action_error(grid, 'add', GROUND, (0, 0), entries) is None
    assert 'unknown op' in action_error(grid, 'jump', GROUND, (0, 0), entries)


@settings(max_examples=200, deadline=None, database=None)
@given(grid=st.lists(st.lists(st.integers(0, 3), min_size=3, max_size=3), min_size=3,
                     max_size=3),
       start=st.tuples(st.integers(-1, 3), st.integers(-1, 3)),
       moves=st.lists(st.sampled_from([(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (0, 0)]),
                      max_size=6))
def test_fast_path_check_agrees_with_the_move_by_move_walk(grid, start, moves):
    # Mostly 4-adjacent walks (some leaving the grid), with diagonal and null moves mixed in.
    path = [start]
    for dr, dc in moves:
        path.append((path[-1][0] + dr, path[-1][1] + dc))
    heights = np.array(grid)
    route = [GROUND] + path
    walkable = all(move_error(heights, a, b, {path[0]}) is None for a, b in zip(route, route[1:]))
    assert path_is_walkable(heights, path) == walkable


def test_simulate_steps_from_a_given_grid_does_not_modify_it():
    start = np.array([[1, 0]])
    result = simulate_steps([[0, 0]], ENTRY, [step(0, 2, 'remove', (0, 0))], start)
    assert result.ok and start.tolist() == [[1, 0]]


# --- tampered planner output --------------------------------------------------------------------

@pytest.fixture(scope='module')
def built_plan() -> Plan:
    planner = pytest.importorskip('termes_ros.planning.planner')
    from termes_ros.planning.structure import load_structure
    plan = planner.make_plan(load_structure('taj_mahal'))
    assert simulate(plan).ok
    return plan


def tampered(plan: Plan, steps: list[Step]) -> Plan:
    return dataclasses.replace(plan, steps=steps)


def test_deleting_any_step_is_caught(built_plan):
    n = len(built_plan.steps)
    for i in range(0, n, max(1, n // 25)):
        steps = built_plan.steps[:i] + built_plan.steps[i + 1:]
        assert not simulate(tampered(built_plan, steps)).ok, f'deleting step {i}'


def test_postponing_a_step_past_a_robot_standing_on_its_cell_is_caught(built_plan):
    # Step i changes cell X; j is the next step that involves X at all. If the robot of step j
    # stands on X, moving step i just after j changes that robot's height by one and nothing
    # else step j sees, so its drop or pickup must become illegal.
    steps = built_plan.steps
    cases = 0
    for i, first in enumerate(steps):
        j = next((j for j in range(i + 1, len(steps))
                  if first.cell == steps[j].cell or first.cell in steps[j].path), None)
        if j is None or not steps[j].path or steps[j].path[-1] != first.cell:
            continue
        moved = steps[:i] + steps[i + 1:j + 1] + [first] + steps[j + 1:]
        result = simulate(tampered(built_plan, moved))
        assert not result.ok and result.step_id in (steps[j].id, first.id), f'postponing {i}'
        cases += 1
    assert cases > 10


def test_altering_a_step_is_caught(built_plan):
    steps = built_plan.steps
    rows, cols = built_plan.shape
    for i in range(0, len(steps), max(1, len(steps) // 10)):
        s = steps[i]
        flipped = dataclasses.replace(s, op='remove' if s.op == 'add' else 'add')
        moved = dataclasses.replace(s, cell=((s.cell[0] + 1) % rows, s.cell[1]))
        shortcut = dataclasses.replace(s, path=s.path[:-1]) if len(s.path) > 1 else moved
        for bad in (flipped, moved, shortcut):
            altered = steps[:i] + [bad] + steps[i + 1:]
            assert not simulate(tampered(built_plan, altered)).ok, f'altered step {i}: {bad}'
