"""Schedules: the time model, the paper rules, the DAG rules, and the event-level referee."""

from __future__ import annotations

import dataclasses
import random

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from termes_ros.planning.dag import (
    _first_clear, _free_robot, _HeightsAt, _Masks, _on_grid, _Timeline, CHUNK,
    block_predecessors, dag_predecessors, lower_bound)
from termes_ros.cli import schedule as schedule_cli
from termes_ros.cli.main import main
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan, Step, plan_from_dict, plan_to_dict, write_plan
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import (
    make_schedule, paper_batch_end, paper_batches, paper_timing, plan_index, schedule_from_plan,
    schedule_to_plan)
from termes_ros.planning.simulate import GROUND, move_error, simulate
from termes_ros.planning.structure import load_structure
from termes_ros.planning.timing import BLOCK, MOVE, RESERVOIR, Timed, actions, duration
from termes_ros.planning.timing import positions, replay


def step(i: int, wave: int, op: str, cell: tuple[int, int], *path: tuple[int, int]) -> Step:
    return Step(i, wave, op, cell, tuple(path))


# [[0, 2]] on a 1x2 grid rooted at (0, 0): a one-block ramp on the root, removed after.
RAMP = Plan([[0, 2]], 0, [[0, 2]], [(0, 0)], [(0, 1, 0, 0)], [
    step(0, 1, 'add', (0, 1), (0, 0)),
    step(1, 1, 'add', (0, 0)),
    step(2, 1, 'add', (0, 1), (0, 0)),
    step(3, 2, 'remove', (0, 0)),
])


# [[0, 2, 0, 1]] on a 1x4 path rooted at (0, 0). Step 2 walks over (0, 1) to drop on (0, 3);
# step 3 raises (0, 1) to 2. Sequentially fine, but the paper rules put 2 and 3 in one batch
# ((0, 3) is no ancestor of (0, 1)), and the robot of step 2 cannot climb back from (0, 2) at
# height 0 onto (0, 1) at height 2.
PAPER_TRAP = Plan([[0, 2, 0, 1]], 0, [[0, 2, 0, 1]], [(0, 0)],
                  [(0, 1, 0, 0), (0, 2, 0, 1), (0, 3, 0, 2)], [
    step(0, 1, 'add', (0, 1), (0, 0)),
    step(1, 1, 'add', (0, 0)),
    step(2, 1, 'add', (0, 3), (0, 0), (0, 1), (0, 2)),
    step(3, 1, 'add', (0, 1), (0, 0)),
    step(4, 2, 'remove', (0, 0)),
])


def comb_plan(heights: list[list[int]]) -> Plan:
    """A legal one-wave plan of a 0/1 structure (pad 0) on a comb tree rooted at (0, 0).

    Row 0 is the spine, every column hangs down from it; cells are added deepest first, so
    every robot walks on cells still at 0.
    """
    rows, cols = len(heights), len(heights[0])
    parent = {(r, c): ((r - 1, c) if r else (0, c - 1))
              for r in range(rows) for c in range(cols) if (r, c) != (0, 0)}

    def path(cell):
        out = []
        while cell in parent:
            cell = parent[cell]
            out.append(cell)
        return tuple(reversed(out))

    cells = sorted((c for c in parent if heights[c[0]][c[1]]), key=lambda c: -len(path(c)))
    steps = [Step(i, 1, 'add', c, path(c)) for i, c in enumerate(cells)]
    return Plan(heights, 0, heights, [(0, 0)], [k + v for k, v in parent.items()], steps)


COMB = comb_plan([[0, 1, 1, 1], [1, 1, 0, 1], [1, 0, 1, 1]])


def sequential(plan: Plan) -> list[Timed]:
    """One robot doing the steps back to back."""
    out, clock = [], 0
    for s in plan.steps:
        out.append(Timed(s.id, 0, clock))
        clock += duration(s)
    return out


# --- time model ------------------------------------------------------------------------------

def test_add_step_timeline():
    s = step(0, 1, 'add', (0, 2), (0, 0), (0, 1))
    acts = actions(s)
    assert duration(s) == len(acts) == 6
    assert [a.kind for a in acts] == [RESERVOIR, MOVE, MOVE, BLOCK, MOVE, MOVE]
    assert [a.offset for a in acts] == list(range(6))
    assert acts[3] == (3, BLOCK, (0, 1), (0, 2))
    assert positions(s) == [GROUND, GROUND, (0, 0), (0, 1), (0, 1), (0, 0), GROUND]


def test_remove_step_and_root_step_timeline():
    s = step(0, 2, 'remove', (0, 1), (0, 0))
    assert [a.kind for a in actions(s)] == [MOVE, BLOCK, MOVE, RESERVOIR]
    assert positions(s) == [GROUND, (0, 0), (0, 0), GROUND, GROUND]
    root = step(1, 1, 'add', (0, 0))
    assert [(a.kind, a.src, a.dst) for a in actions(root)] == [
        (RESERVOIR, GROUND, GROUND), (BLOCK, GROUND, (0, 0))]


def test_sequential_replay_matches_the_simulator():
    for plan in (RAMP, COMB):
        assert simulate(plan).ok
        result = replay(plan, sequential(plan), 1)
        assert result.ok, result.error
        assert result.makespan == sum(duration(s) for s in plan.steps)
        assert result.heights.tolist() == plan.target


# --- the referee rejects what breaks physics or collides -------------------------------------

def test_replay_rejects_a_step_started_before_its_ramp_is_built():
    # Step 2 drops on (0, 1) from the ramp (0, 0); started early, the ramp is not there yet.
    timed = sequential(RAMP)
    timed[2] = Timed(2, 1, timed[1].start - 2)
    result = replay(RAMP, timed, 2, collisions=False)
    assert not result.ok and result.step_id == 2
    assert 'cannot drop on a cell of height 1' in result.error


def test_replay_rejects_two_robots_on_one_cell_and_ignores_it_without_collisions():
    # Two one-block trips into different branches, both on the root at time 2.
    plan = comb_plan([[0, 1], [1, 0]])
    timed = [Timed(0, 0, 0), Timed(1, 1, 0)]
    result = replay(plan, timed, 2)
    assert not result.ok and 'two robots' in result.error and result.time == 2
    assert replay(plan, timed, 2, collisions=False).ok
    assert replay(plan, [Timed(0, 0, 0), Timed(1, 1, 3)], 2).ok


def test_replay_rejects_a_swap_between_ground_and_entry():
    plan = Plan([[0, 1, 1]], 0, [[0, 1, 1]], [(0, 0)], [(0, 1, 0, 0), (0, 2, 0, 1)], [
        step(0, 1, 'add', (0, 2), (0, 0), (0, 1)), step(1, 1, 'add', (0, 1), (0, 0))])
    # Robot 0 leaves the entry for the ground in unit 5, when robot 1 enters it.
    result = replay(plan, [Timed(0, 0, 0), Timed(1, 1, 4)], 2)
    assert not result.ok and 'swap' in result.error and result.time == 5
    assert replay(plan, [Timed(0, 0, 0), Timed(1, 1, 5)], 2).ok


def test_replay_rejects_a_drop_on_an_occupied_cell():
    # Step 1 adds the root block while the robot of step 0 is standing on the root.
    plan = Plan([[1, 1]], 0, [[1, 1]], [(0, 0)], [(0, 1, 0, 0)], [
        step(0, 1, 'add', (0, 1), (0, 0)), step(1, 1, 'add', (0, 0))])
    result = replay(plan, [Timed(0, 0, 0), Timed(1, 1, 2)], 2)
    assert not result.ok and result.step_id == 1 and 'is on [0, 0]' in result.error


def test_replay_rejects_bad_schedule_shapes():
    timed = sequential(COMB)
    assert 'exactly once' in replay(COMB, timed[:-1], 1).error
    assert 'exactly once' in replay(COMB, timed + timed[-1:], 1).error
    bad_robot = timed[:1] + [timed[1]._replace(robot=3)] + timed[2:]
    assert 'robot 3' in replay(COMB, bad_robot, 2).error
    overlap = timed[:1] + [timed[1]._replace(start=1)] + timed[2:]
    result = replay(COMB, overlap, 1, collisions=False)
    assert not result.ok and 'before step 0 ends' in result.error


def test_replay_reports_a_missed_target():
    plan = dataclasses.replace(RAMP, steps=RAMP.steps[:3])
    result = replay(plan, sequential(plan), 1)
    assert not result.ok and 'miss their target' in result.error


# --- paper rules -----------------------------------------------------------------------------

def test_plan_index_ancestor_or_self():
    index = plan_index(COMB)
    ids = {COMB.steps[i].cell: i for i in range(len(COMB.steps))}
    assert index.depends(ids[(0, 1)], ids[(1, 1)])       # ancestor before descendant
    assert index.depends(ids[(1, 1)], ids[(1, 1)])       # a node is its own ancestor
    assert not index.depends(ids[(1, 1)], ids[(0, 1)])   # descendant before ancestor
    assert not index.depends(ids[(1, 0)], ids[(1, 1)])   # different branches


def test_two_entries_make_two_independent_trees():
    # [[1, 1]] entered from both ends: (0, 0) and (0, 1) are both entry cells, no parent rows.
    plan = Plan([[1, 1]], 0, [[1, 1]], [(0, 0), (0, 1)], [], [
        step(0, 1, 'add', (0, 0)), step(1, 1, 'add', (0, 1))])
    index = plan_index(plan)
    assert not index.depends(0, 1)
    assert paper_batches(plan, 2) == [[0, 1]]
    assert lower_bound(plan, 2)['entry'] == 0
    sched = make_schedule(plan, 2, 'dag')
    assert sched.makespan == 2 and replay(plan, sched.timed, 2).ok


def test_plan_index_rejects_parent_rows_that_are_no_tree():
    cyclic = dataclasses.replace(RAMP, parent=[(0, 1, 0, 1)])
    with pytest.raises(TermesInputError, match='do not form trees'):
        plan_index(cyclic)
    with pytest.raises(TermesInputError, match='neither an entry'):
        plan_index(dataclasses.replace(RAMP, parent=[]))
    with pytest.raises(TermesInputError, match='entry'):
        plan_index(dataclasses.replace(RAMP, parent=[(0, 1, 0, 0), (0, 0, 0, 1)]))


def test_paper_batch_end_applies_the_three_rules():
    index = plan_index(RAMP)
    # Step 1 adds the root, an ancestor of nothing earlier; step 2 is on (0, 1), a descendant
    # of step 1's root: rule (c). Step 3 is in wave 2: rule (a).
    assert paper_batch_end(index, 0, 8) == 2
    assert paper_batch_end(index, 1, 8) == 2
    assert paper_batch_end(index, 2, 8) == 3
    assert paper_batch_end(index, 0, 1) == 1             # rule (b)
    comb = plan_index(COMB)
    assert paper_batch_end(comb, 0, 3) == 3
    with pytest.raises(TermesInputError):
        paper_batch_end(comb, len(COMB.steps), 3)
    with pytest.raises(TermesInputError):
        paper_batch_end(comb, 0, 0)


def test_two_steps_on_one_node_never_share_a_batch():
    second = dataclasses.replace(RAMP.steps[2], id=1)
    plan = dataclasses.replace(RAMP, steps=[RAMP.steps[0], second])
    assert paper_batches(plan, 4) == [[0], [1]]


@pytest.mark.parametrize('robots', [1, 2, 3, 5])
def test_paper_batches_partition_the_plan_in_order(robots):
    plan = make_plan(load_structure('stepped_pyramid'))
    batches = paper_batches(plan, robots)
    assert [i for b in batches for i in b] == list(range(len(plan.steps)))
    index = plan_index(plan)
    for b in batches:
        assert len(b) <= robots
        assert len({plan.steps[i].wave for i in b}) == 1
        assert not any(index.depends(a, c) for a in b for c in b if a < c)
    assert len(batches) == len(plan.steps) or robots > 1


def test_paper_timing_longest_first_staggered_with_a_barrier():
    plan = COMB
    batches = [[0, 1, 2], [3]]
    timed = paper_timing(plan, batches, [[] for _ in plan.steps])
    order = sorted(batches[0], key=lambda i: (-duration(plan.steps[i]), i))
    assert [timed[i].robot for i in order] == [0, 1, 2]
    assert [timed[i].start for i in order] == [0, 1, 2]
    barrier = max(r + duration(plan.steps[i]) for r, i in enumerate(order))
    assert timed[3] == Timed(3, 0, barrier)


def test_paper_timing_waits_for_predecessors_in_the_batch():
    plan = COMB
    preds = dag_predecessors(plan)
    timed = paper_timing(plan, [[0, 1, 2], [3]])
    order = sorted([0, 1, 2], key=lambda i: (-duration(plan.steps[i]), i))
    for rank, i in enumerate(order):
        ends = [timed[p].start + duration(plan.steps[p]) for p in preds[i] if p < 3]
        assert timed[i] == Timed(i, rank, max([rank] + ends))
    assert any(p < 3 for i in (1, 2) for p in preds[i]), 'COMB has a wait inside the batch'


def test_the_paper_rules_miss_a_wait_that_the_schedule_adds():
    assert simulate(PAPER_TRAP).ok
    sched = make_schedule(PAPER_TRAP, 2, 'paper')
    assert sched.batches == [[0, 1], [2, 3], [4]]
    assert replay(PAPER_TRAP, sched.timed, 2, collisions=False).ok
    bare = paper_timing(PAPER_TRAP, sched.batches, [[] for _ in PAPER_TRAP.steps])
    result = replay(PAPER_TRAP, bare, 2, collisions=False)
    assert not result.ok and result.step_id == 2
    assert 'cannot move to [0, 1] at height 2' in result.error
    dag = make_schedule(PAPER_TRAP, 2, 'dag')
    assert replay(PAPER_TRAP, dag.timed, 2).ok


def test_schedule_exits_1_when_the_referee_rejects_the_schedule(tmp_path, capsys, monkeypatch):
    path = tmp_path / 'trap.json'
    write_plan(PAPER_TRAP, path)
    out = tmp_path / 'trap_paper.json'
    assert main(['schedule', str(path), '--robots', '2', '-o', str(out)]) == 0
    assert capsys.readouterr().out.startswith('valid (robots pass through each other)')

    def without_waits(plan, robots, rules, collisions=None):
        sched = make_schedule(plan, robots, rules, collisions)
        sched.timed = paper_timing(plan, sched.batches, [[] for _ in plan.steps])
        return sched
    monkeypatch.setattr(schedule_cli, 'make_schedule', without_waits)
    assert main(['schedule', str(path), '--robots', '2', '-o', str(out)]) == 1
    assert capsys.readouterr().out.startswith('invalid (robots pass through each other)')
    assert out.exists()


# --- DAG rules -------------------------------------------------------------------------------

def test_free_robot_or_the_soonest_start_at_which_one_may_be():
    busy = [[(0, 10), (12, 20)], [(5, 30)]]
    assert _free_robot(busy, 10, 12) == (0, 10)
    assert _free_robot([[(0, 50)], [(5, 30)]], 30, 40) == (1, 30)
    # robot 0 is busy until 20 (its gap 10..12 is too short), robot 1 until 30
    assert _free_robot(busy, 8, 14) == (None, 10)
    assert _free_robot(busy, 10, 14) == (None, 20)
    # a robot whose next span starts right at the window's end is free
    assert _free_robot([[(14, 20)]], 10, 14) == (0, 10)


def test_first_clear_bit():
    assert _first_clear(0, 0) == 0 and _first_clear(0, 7) == 7
    assert _first_clear(0b1011, 0) == 2 and _first_clear(0b1011, 3) == 4
    assert _first_clear(0b111, 1) == 3


def brute_conflicts(plan: Plan, booked: list[tuple[int, int]], collisions: bool):
    """The collision rules and the one-operation-per-unit rule, by definition: a function of
    (step, start) that says whether the step collides with the booked ones."""
    cells, writes, moves = set(), set(), set()
    for j, t in booked:
        cells.update((c, t + k) for k, c in _on_grid(plan.steps[j]))
        for a in actions(plan.steps[j]):
            if a.kind == BLOCK:
                writes.add((a.dst, t + a.offset))
            elif a.kind == MOVE:
                moves.add((a.src, a.dst, t + a.offset))

    def conflict(i: int, start: int) -> bool:
        acts = actions(plan.steps[i])
        block = next(a for a in acts if a.kind == BLOCK)
        slot = start + block.offset
        if (block.dst, slot) in writes:
            return True
        return collisions and (
            any((c, start + k) in cells or (c, start + k) in writes
                or (c, start + k - 1) in writes for k, c in _on_grid(plan.steps[i]))
            or any((a.dst, a.src, start + a.offset) in moves for a in acts if a.kind == MOVE)
            or (block.dst, slot) in cells or (block.dst, slot + 1) in cells)
    return conflict


@pytest.mark.parametrize('collisions', [True, False])
@pytest.mark.parametrize('shift', [0, CHUNK - 150])  # the second straddles two mask chunks
def test_conflict_masks_match_the_rules_pair_by_pair(collisions, shift):
    plan = make_plan(load_structure('castle'), tree='rbr')
    timed = make_schedule(plan, 3, 'dag').timed
    half = len(timed) // 2
    booked = [(t.step, t.start + shift) for t in timed[:half]]
    timeline = _Timeline(plan, collisions)
    for j, t in booked:
        timeline.book(j, t, _on_grid(plan.steps[j]), actions(plan.steps[j]))
    conflict = brute_conflicts(plan, booked, collisions)
    seen = 0
    for i in range(half, len(timed), 3):
        for t0 in (shift, shift + 37):
            mask = timeline.conflicts(_on_grid(plan.steps[i]), actions(plan.steps[i]), t0)
            for start in range(t0, t0 + 300):
                expect = conflict(i, start)
                assert bool(mask >> (start - t0) & 1) == expect, (i, start)
                seen += expect
    assert seen


def test_masks_read_the_bits_one_big_int_would_hold():
    rng = random.Random(0)
    masks, whole = _Masks(), 0
    for _ in range(300):
        at, bits = rng.randrange(4 * CHUNK), rng.getrandbits(rng.choice([1, 2, 40, CHUNK + 50]))
        masks.add('key', at, bits)
        whole |= bits << at
    for at in [0, 1, CHUNK - 1, CHUNK, CHUNK + 1] + [rng.randrange(6 * CHUNK) for _ in range(60)]:
        assert masks.window('key', at) == (whole >> at) & ((1 << CHUNK) - 1), at
    assert masks.window('other', 5) == 0


def test_scheduled_heights_sum_the_block_operations_before_and_undo_takes_one_back():
    timeline = _Timeline(make_plan(load_structure('castle')), True)
    rng = random.Random(1)
    ops: dict[int, int] = {}
    for _ in range(60):
        slot = rng.randrange(100)
        if slot in ops:
            timeline._write((3, 3), slot, ops.pop(slot), undo=True)
        else:
            ops[slot] = rng.choice([1, -1])
            timeline._write((3, 3), slot, ops[slot])
        for t in range(0, 103, 3):
            assert timeline.height((3, 3), t) == sum(d for s, d in ops.items() if s < t)
    assert timeline.height((4, 4), 50) == 0


def test_a_move_is_judged_by_the_heights_at_its_slot_also_between_unbuilt_cells():
    plan = make_plan(load_structure('castle'), tree='rbr')
    timed = make_schedule(plan, 3, 'dag').timed
    timeline = _Timeline(plan, True)
    for t in timed[:len(timed) // 2]:
        timeline.book(t.step, t.start, _on_grid(plan.steps[t.step]), actions(plan.steps[t.step]))
    entries = set(plan.entries)
    checked = set()
    for i in range(0, len(plan.steps), 5):
        for act in actions(plan.steps[i]):
            if act.kind != MOVE:
                continue
            for slot in range(0, 400, 13):
                expect = move_error(_HeightsAt(timeline, slot), act.src, act.dst, entries) is None
                assert timeline.legal(i, act, slot) == expect, (i, act, slot)
                checked.add(act.src in timeline.writes or act.dst in timeline.writes)
    assert checked == {True, False}  # both the flat and the built case were met


def test_dag_predecessors_of_the_ramp_plan():
    # 1 writes the cell 0 reads; 2 reads what 1 wrote and writes what 0 wrote; 3 writes (0, 0),
    # which 2 read.
    assert dag_predecessors(RAMP) == [[], [0], [0, 1], [1, 2]]


def test_block_predecessors_of_the_ramp_plan_leave_out_the_walkers():
    # as above, without the steps that only walked over the cell: 0 for 1, 2 for 3
    assert block_predecessors(RAMP) == [[], [], [0, 1], [1]]


@pytest.mark.parametrize('robots', [3, 8])
def test_dag_schedules_keep_every_block_predecessor_first(robots):
    # what the observer checks live from the world's record holds offline by construction
    plan = make_plan(load_structure('giza_pyramid'), tree='rays')
    sched = make_schedule(plan, robots, 'dag')
    op_time = {t.step: t.start + next(a.offset for a in actions(plan.steps[t.step])
                                      if a.kind == BLOCK) for t in sched.timed}
    pairs = [(p, s) for s, ps in enumerate(block_predecessors(plan)) for p in ps]
    assert pairs and all(op_time[p] < op_time[s] for p, s in pairs)


def test_dag_predecessors_capture_every_conflicting_pair():
    plan = make_plan(load_structure('castle'))
    preds = dag_predecessors(plan)
    closure: list[set[int]] = []
    for ps in preds:
        mine = set(ps)
        for p in ps:
            mine |= closure[p]
        closure.append(mine)
    for i, a in enumerate(plan.steps):
        for j in range(i):
            b = plan.steps[j]
            conflict = (b.cell == a.cell or b.cell in a.path or a.cell in b.path)
            assert not conflict or j in closure[i], (j, i)


@pytest.mark.parametrize('name', ['castle', 'stepped_pyramid', 'cube', 'giza_pyramid'])
@pytest.mark.parametrize('robots', [1, 2, 3, 8])
@pytest.mark.parametrize('tree', ['rbr', 'rays'])
def test_dag_schedules_pass_the_referee(name, robots, tree):
    plan = make_plan(load_structure(name), tree=tree)
    sched = make_schedule(plan, robots, 'dag')
    result = replay(plan, sched.timed, robots, collisions=True)
    assert result.ok, result.error
    assert sched.makespan == result.makespan >= lower_bound(plan, robots)['bound']
    if robots == 1:
        assert sched.makespan == sum(duration(s) for s in plan.steps)


@pytest.mark.parametrize('robots', [2, 8])
def test_ghost_dag_schedules_pass_the_referee_without_collisions_only(robots):
    plan = make_plan(load_structure('stepped_pyramid'), tree='rbr')
    ghosts = make_schedule(plan, robots, 'dag', collisions=False)
    assert not ghosts.collisions
    assert replay(plan, ghosts.timed, robots, collisions=False).ok
    solid = make_schedule(plan, robots, 'dag')
    assert ghosts.makespan <= solid.makespan
    assert not replay(plan, ghosts.timed, robots, collisions=True).ok


def test_a_tampered_dag_schedule_is_rejected():
    plan = make_plan(load_structure('stepped_pyramid'), tree='rbr')
    sched = make_schedule(plan, 3, 'dag')
    assert replay(plan, sched.timed, 3).ok
    # Move the last step to the very start: it adds a top block before the ramp below it.
    tampered = sched.timed[:-1] + [sched.timed[-1]._replace(start=0, robot=3)]
    result = replay(plan, tampered, 4)
    assert not result.ok and result.time is not None


@settings(max_examples=15, deadline=None)
@given(st.integers(2, 5), st.integers(2, 5), st.integers(1, 4), st.integers(0, 2**16),
       st.sampled_from(['mst', 'rbr', 'bfs', 'rays']), st.integers(2, 6))
def test_dag_schedules_of_random_structures_pass_the_referee(rows, cols, top, seed, tree,
                                                             robots):
    rng = np.random.default_rng(seed)
    heights = np.where(rng.random((rows, cols)) < 0.4, 0, rng.integers(1, top + 1, (rows, cols)))
    plan = make_plan(heights, tree=tree, seed=seed)
    sched = make_schedule(plan, robots, 'dag')
    result = replay(plan, sched.timed, robots)
    assert result.ok, result.error


# --- schedule file ---------------------------------------------------------------------------

@pytest.mark.parametrize('rules', ['paper', 'dag'])
def test_schedule_round_trips_through_the_plan_file(rules):
    plan = make_plan(load_structure('cross'))
    sched = make_schedule(plan, 3, rules)
    data = plan_to_dict(schedule_to_plan(plan, sched))
    assert data['robots'] == 3 and data['rules'] == rules
    assert data['stats']['makespan'] == sched.makespan
    assert data['stats']['steps'] == len(plan.steps)
    assert ('batches' in data) == (rules == 'paper')
    assert all({'robot', 'start', 'end'} <= set(s) for s in data['steps'])
    assert data['collisions'] == (rules == 'dag')
    back = schedule_from_plan(plan_from_dict(data))
    assert back.timed == sched.timed and back.makespan == sched.makespan
    assert back.collisions == sched.collisions
    assert back.batches == sched.batches


def test_schedule_from_a_plain_plan_is_an_input_error():
    with pytest.raises(TermesInputError, match='no schedule'):
        schedule_from_plan(RAMP)
    data = plan_to_dict(schedule_to_plan(RAMP, make_schedule(RAMP, 2)))
    for bad in ([[0, 9]], [0, 1], [['0']]):
        with pytest.raises(TermesInputError, match='batches'):
            schedule_from_plan(plan_from_dict(dict(data, batches=bad)))
    with pytest.raises(TermesInputError, match='collisions'):
        schedule_from_plan(plan_from_dict(dict(data, collisions='yes')))


def test_make_schedule_rejects_bad_arguments():
    with pytest.raises(TermesInputError):
        make_schedule(RAMP, 0)
    with pytest.raises(TermesInputError):
        make_schedule(RAMP, 2, 'fast')
    with pytest.raises(TermesInputError, match='ignore collisions'):
        make_schedule(RAMP, 2, 'paper', collisions=True)
    with pytest.raises(TermesInputError, match='step ids'):
        make_schedule(dataclasses.replace(RAMP, steps=RAMP.steps[1:2] + RAMP.steps[:1]), 2)
    early = dataclasses.replace(RAMP.steps[2], id=1)   # a second block before the ramp
    with pytest.raises(TermesInputError, match='not physically valid'):
        make_schedule(dataclasses.replace(RAMP, steps=[RAMP.steps[0], early]), 2)
