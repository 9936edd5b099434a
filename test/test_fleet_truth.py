"""The world is the ground truth (ROS-free): the world's record of which robot moved which step's
block, the coordinator counting only what the world shows, repairing its books from the world,
and journals that refuse to run on a damaged or unwritable file."""

from __future__ import annotations

import sqlite3

import pytest

from termes_ros.fleet.coordinator import Coordinator, WorldRecord
from termes_ros.fleet.driver import perform_step
from termes_ros.fleet.journal import Journal, JournalError, WorldJournal
from termes_ros.fleet.status import ClaimStatus, StepState
from termes_ros.fleet.world import World
from termes_ros.planning.dag import dag_predecessors
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import PAPER
from termes_ros.planning.structure import load_structure
from test_fleet_coordinator import Clock, Robot

CASTLE = make_plan(load_structure('castle'))
PID = plan_id(CASTLE)


def _world() -> World:
    world = World(*CASTLE.shape, CASTLE.entries)
    world.adopt_plan(PID, CASTLE.steps)
    return world


def _record(world: World):
    return lambda: WorldRecord(world.plan_id, dict(world.done_by))


def test_the_world_records_who_moved_which_step_and_refuses_a_second_time():
    world = _world()
    step = CASTLE.steps[0]
    assert perform_step(world, 'r1', step).error is None
    assert world.done_by == {0: 'r1'}
    again = perform_step(world, 'r2', step)
    assert again.error and 'already done by r1' in again.error
    assert world.heights.sum() == 1


def test_a_block_action_must_be_its_steps_operation_on_its_cell():
    world = _world()
    step = CASTLE.steps[0]
    assert world.pick_up('r1', None, reservoir=True).accepted
    for cell in step.path:
        assert world.move('r1', cell).accepted
    unnamed = world.drop('r1', step.cell)
    assert not unnamed.accepted and 'must name its plan step' in unnamed.reason
    other = next(s for s in CASTLE.steps if s.cell != step.cell)
    wrong = world.drop('r1', step.cell, step=(PID, other.id))
    assert not wrong.accepted and f'step {other.id} is' in wrong.reason
    foreign = world.drop('r1', step.cell, step=('0123abcd', step.id))
    assert not foreign.accepted and 'plan 0123abcd' in foreign.reason
    assert world.heights.sum() == 0 and world.done_by == {}


def test_a_world_snapshot_restores_heights_bodies_and_record():
    world = _world()
    for step in CASTLE.steps[:5]:
        assert perform_step(world, 'r1', step).error is None
    world.pick_up('r2', None, reservoir=True)
    back = World.from_snapshot(world.snapshot(), CASTLE.steps)
    assert back.heights.tolist() == world.heights.tolist()
    assert list(back.done_by.items()) == list(world.done_by.items()) and back.plan_id == PID
    assert back.robot('r2').carrying and back.taken_from_reservoir == world.taken_from_reservoir
    assert perform_step(back, 'r3', CASTLE.steps[0]).error


def test_the_world_keeps_the_order_its_blocks_moved_in_across_a_snapshot():
    world = _world()
    later = next(i for i, preds in enumerate(dag_predecessors(CASTLE)) if i and not preds)
    assert perform_step(world, 'r1', CASTLE.steps[later]).error is None
    assert perform_step(world, 'r2', CASTLE.steps[0]).error is None
    order = [(later, 'r1'), (0, 'r2')]
    assert list(World.from_snapshot(world.snapshot(), CASTLE.steps).done_by.items()) == order


def test_a_snapshot_of_another_shape_is_refused_with_one_line():
    world = _world()
    assert perform_step(world, 'r1', CASTLE.steps[0]).error is None
    older = dict(world.snapshot(), done_by={str(CASTLE.steps[0].id): 'r1'})
    with pytest.raises(TermesInputError, match='not a world snapshot of this version'):
        World.from_snapshot(older, CASTLE.steps)
    with pytest.raises(TermesInputError, match='KeyError'):
        World.from_snapshot({'heights': [[0]]}, CASTLE.steps)


def test_a_fake_done_report_is_refused_and_the_step_goes_back():
    clock = Clock()
    world = _world()
    coord = Coordinator(lease_seconds=2.0, clock=clock, world=_record(world))
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    liar = Robot(coord, 'liar')
    step = liar.claim().step
    waiting = liar.report(step.id, final=False)
    assert not waiting.accepted and waiting.unconfirmed
    refused = liar.report(step.id)
    assert not refused.accepted and 'no record' in refused.reason
    assert coord.progress().steps_done == 0
    coord.expire_leases(lambda: None)
    assert coord.build.state(step.id) == StepState.PENDING
    honest = Robot(coord, 'honest')
    claim = honest.claim()
    assert claim.step.id == step.id
    assert perform_step(world, 'honest', claim.step).error is None
    assert not Robot(coord, 'thief').report(step.id).accepted
    assert honest.report(step.id).accepted
    assert coord.progress().steps_done == 1


def _one_robot_holding_a_step():
    """A world, a coordinator trusting its record, a robot and the step it claimed."""
    world = _world()
    coord = Coordinator(world=_record(world))
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    robot = Robot(coord, 'r1')
    return world, coord, robot, robot.claim().step


def test_a_report_for_a_block_another_robot_moved_is_refused():
    world, coord, robot, step = _one_robot_holding_a_step()
    assert perform_step(world, 'r2', step).error is None
    refused = robot.report(step.id)
    assert not refused.accepted and "done by 'r2'" in refused.reason


def test_a_failure_report_for_a_step_the_world_shows_done_counts_it_done():
    world, coord, robot, step = _one_robot_holding_a_step()
    assert perform_step(world, 'r1', step).error is None
    assert robot.report(step.id, done=False).accepted
    assert coord.build.state(step.id) == StepState.DONE


def test_a_restarted_coordinator_counts_what_the_world_shows(tmp_path):
    """Finding: after a restart the report of a step whose block was down was refused, the
    step went back to pending, and every retry was refused by the world."""
    clock = Clock()
    world = _world()
    path = tmp_path / 'journal.sqlite'
    coord = Coordinator(clock=clock, journal=Journal(path), world=_record(world))
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    robot = Robot(coord, 'r1')
    for _ in range(3):
        step = robot.claim().step
        assert perform_step(world, 'r1', step).error is None
        assert robot.report(step.id).accepted
    step = robot.claim().step
    assert perform_step(world, 'r1', step).error is None
    restarted = Coordinator(clock=clock, journal=Journal(path), world=_record(world))
    assert restarted.resume().accepted
    assert not Robot(restarted, 'r1').report(step.id).accepted
    assert restarted.sync_with_world() == [f"the world shows step {step.id} done by 'r1': "
                                           'counted done']
    clock.now += 10 * restarted.lease_seconds
    restarted.expire_leases(lambda: None)
    assert restarted.progress().steps_done == 4
    fresh = Robot(restarted, 'r1')
    nxt = fresh.claim()
    assert nxt.status == ClaimStatus.ASSIGNED and nxt.step.id == 4


def test_books_that_claim_more_than_the_world_are_rebuilt_from_it(tmp_path):
    world = _world()
    coord = Coordinator(journal=Journal(tmp_path / 'j.sqlite'), world=_record(world))
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    robot = Robot(coord, 'r1')
    for _ in range(4):
        step = robot.claim().step
        assert perform_step(world, 'r1', step).error is None
        assert robot.report(step.id).accepted
    lost = _world()
    for step in CASTLE.steps[:2]:
        assert perform_step(lost, 'r1', step).error is None
    coord._world = _record(lost)
    notes = coord.sync_with_world()
    assert notes and 'rebuilt' in notes[0]
    assert coord.progress().steps_done == 2
    assert Journal(tmp_path / 'j.sqlite').done_steps() == {0, 1}
    assert Robot(coord, 'r1').claim().step.id == 2


def test_the_journal_keeps_the_plan_so_a_restart_needs_no_planner(tmp_path):
    path = tmp_path / 'journal.sqlite'
    coord = Coordinator(journal=Journal(path))
    assert coord.load_plan(CASTLE, 3, PAPER).accepted
    restarted = Coordinator(journal=Journal(path))
    assert restarted.resume().accepted and restarted.plan_id == PID
    assert Coordinator(journal=Journal(tmp_path / 'other.sqlite')).resume() is None


@pytest.mark.parametrize('keep', [0.3, 0.9])
def test_a_truncated_journal_stops_with_one_line(tmp_path, keep):
    path = tmp_path / 'journal.sqlite'
    journal = Journal(path)
    journal.start(PID, len(CASTLE.steps), CASTLE, 3, PAPER)
    for sid in range(40):
        journal.record_done(sid)
    journal.close()
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(JournalError) as err:
        Journal(path)
    assert 'truncated' in str(err.value) or 'damaged' in str(err.value)
    assert '\n' not in str(err.value)


def test_garbage_is_not_a_journal(tmp_path):
    path = tmp_path / 'journal.sqlite'
    path.write_bytes(b'not a database at all' * 20)
    with pytest.raises(JournalError, match='not an SQLite database'):
        WorldJournal(path)


def test_a_full_disk_is_one_journal_error(tmp_path, monkeypatch):
    """A full disk simulated: the write fails as SQLite fails it (SQLITE_FULL)."""
    journal = Journal(tmp_path / 'journal.sqlite')
    journal.start(PID, len(CASTLE.steps))

    class FullDisk:
        def __init__(self, db):
            self._db = db

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def execute(self, *args):
            raise sqlite3.OperationalError('database or disk is full')
    monkeypatch.setattr(journal, '_db', FullDisk(journal._db))
    with pytest.raises(JournalError, match='database or disk is full'):
        journal.record_done(1)


def test_after_a_finished_build_another_plan_waits_for_a_cleared_world():
    small = make_plan([[1]])
    world = World(*small.shape, small.entries)
    world.adopt_plan(plan_id(small), small.steps)
    coord = Coordinator(world=lambda: WorldRecord(world.plan_id, dict(world.done_by),
                                                  world.heights.tolist()))
    assert coord.load_plan(small, 1, PAPER).accepted
    robot = Robot(coord, 'r1')
    for step in small.steps:
        assert robot.claim().step.id == step.id
        assert perform_step(world, 'r1', step).error is None
        assert robot.report(step.id).accepted
    assert coord.finished
    refused = coord.load_plan(CASTLE, 1, PAPER)
    assert not refused.accepted and 'until the world is cleared' in refused.reason
    world = World(*CASTLE.shape, CASTLE.entries)  # a world node started afresh: empty
    assert coord.load_plan(CASTLE, 1, PAPER).accepted


@pytest.mark.parametrize('done_first', [False, True])
def test_a_build_the_world_never_took_up_gives_way_to_the_plan_the_world_builds(
        done_first, tmp_path):
    # a coordinator that lost its journal took a second planner's plan before it heard the
    # world, which is in use by the first planner's: the two agree on the world's plan
    world = _world()  # in use by CASTLE below
    small = make_plan([[1, 1]])  # two steps: one done leaves it unfinished
    world_is_empty = World(*small.shape, small.entries)
    world_is_empty.adopt_plan(plan_id(small), small.steps)
    view = {'world': world_is_empty}
    journal = Journal(tmp_path / 'coordinator.sqlite')
    coord = Coordinator(journal=journal, world=lambda: _record(view['world'])())
    assert coord.load_plan(small, 1, PAPER).accepted
    if done_first:  # a step of it done: the world did take it up, so it is not dropped
        robot = Robot(coord, 'r1')
        step = robot.claim().step
        assert perform_step(world_is_empty, 'r1', step).error is None
        assert robot.report(step.id).accepted
    assert not coord.load_plan(CASTLE, 3, PAPER).accepted  # the world does not build it yet
    assert perform_step(world, 'r2', CASTLE.steps[0]).error is None
    view['world'] = world  # the world in use by CASTLE is heard
    ack = coord.load_plan(CASTLE, 3, PAPER)
    if done_first:
        assert not ack.accepted and coord.plan_id == plan_id(small)
        return
    assert ack.accepted and f'plan {plan_id(small)}, of which no step was done' in ack.reason
    assert coord.plan_id == PID and journal.plan_id() == PID
