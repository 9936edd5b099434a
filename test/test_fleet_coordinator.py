"""The coordinator's rules (ROS-free): handing out steps, refusals, leases, journal, plan ids."""

from __future__ import annotations

import numpy as np
import pytest

from termes_ros.fleet.coordinator import Coordinator
from termes_ros.fleet.driver import perform_step
from termes_ros.fleet.journal import Journal
from termes_ros.fleet.status import ClaimStatus
from termes_ros.fleet.world import World
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import PAPER, paper_batches
from termes_ros.planning.structure import load_structure

CASTLE = make_plan(load_structure('castle'))
SMALL = make_plan([[2, 1], [0, 3]])


class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Robot:
    """A well-behaved client of the coordinator."""

    def __init__(self, coord: Coordinator, rid: str) -> None:
        self.coord, self.rid = coord, rid
        self.session = coord.register(rid).session
        self.request = 0

    def claim(self):
        self.request += 1
        return self.coord.claim(self.rid, self.session, self.request)

    def report(self, step_id: int, done: bool = True, final: bool = True):
        self.request += 1
        return self.coord.report(self.rid, self.session, self.request, step_id, done,
                                 final=final)


def _coordinator(plan=CASTLE, robots=3, rules=PAPER, **kwargs):
    coord = Coordinator(**kwargs)
    assert coord.load_plan(plan, robots, rules).accepted
    return coord


def _claim_for_idle(robots: dict[str, Robot], held: dict[str, int]) -> list[int]:
    """Every robot holding no step claims one; the step ids handed out (recorded in ``held``)."""
    claimed = []
    for rid, robot in robots.items():
        if rid not in held:
            claim = robot.claim()
            if claim.status == ClaimStatus.ASSIGNED:
                held[rid] = claim.step.id
                claimed.append(claim.step.id)
    return claimed


def test_one_robot_gets_the_plan_in_order():
    coord = _coordinator()
    robot = Robot(coord, 'r1')
    order = []
    while True:
        claim = robot.claim()
        if claim.status == ClaimStatus.FINISHED:
            break
        assert claim.status == ClaimStatus.ASSIGNED
        order.append(claim.step.id)
        assert robot.report(claim.step.id).accepted
    assert order == [s.id for s in CASTLE.steps]
    assert coord.progress().state == 'finished'


def test_paper_rules_hand_out_only_the_current_batch():
    batches = paper_batches(CASTLE, 3)
    batch_of = {sid: b for b, ids in enumerate(batches) for sid in ids}
    coord = _coordinator()
    robots = {f'r{i}': Robot(coord, f'r{i}') for i in range(3)}
    held = {}
    while not coord.finished:
        _claim_for_idle(robots, held)
        in_flight = {batch_of[s] for s in held.values()}
        assert len(in_flight) == 1
        assert in_flight == {coord.progress().current_batch}
        rid = sorted(held)[0]
        assert robots[rid].report(held.pop(rid)).accepted


def test_claim_before_any_plan_says_so():
    coord = Coordinator()
    robot = Robot(coord, 'r1')
    assert robot.claim().status == ClaimStatus.NO_PLAN


def test_bad_requests_are_refused_and_change_nothing():
    coord = _coordinator(robots=1, clock=Clock())
    robot = Robot(coord, 'r1')
    other = Robot(coord, 'r2')
    claim = robot.claim()
    before = coord.progress()
    refusals = [
        coord.claim('ghost', robot.session, 99),
        coord.claim('r1', 'not-the-session', 99),
        coord.claim('r1', robot.session, robot.request),
        coord.report('r1', robot.session, robot.request, claim.step.id, True),
        coord.report('r2', other.session, 50, claim.step.id, True),
        coord.report('r1', robot.session, 60, len(CASTLE.steps) + 5, True),
        coord.report('r1', robot.session, 61, -1, True),
        coord.report('r1', robot.session, 62, claim.step.id, True, plan_id_hint='0' * 16),
        coord.heartbeat('r1', 'not-the-session'),
    ]
    for answer in refusals:
        assert not answer.accepted and answer.reason
    assert coord.progress() == before
    assert robot.report(claim.step.id).accepted
    duplicate = coord.report('r1', robot.session, robot.request + 1, claim.step.id, True)
    assert not duplicate.accepted and 'already done' in duplicate.reason


def test_same_robot_claiming_again_gets_its_step_back():
    coord = _coordinator()
    robot = Robot(coord, 'r1')
    first = robot.claim()
    assert robot.claim().step == first.step


def test_a_failed_step_goes_back_to_the_pool():
    coord = _coordinator(robots=1)
    robot = Robot(coord, 'r1')
    claim = robot.claim()
    assert robot.report(claim.step.id, done=False).accepted
    assert robot.claim().step.id == claim.step.id


@pytest.mark.parametrize('block_moved', [False, True])
def test_lost_lease_is_reconciled_with_the_world(block_moved):
    clock = Clock()
    coord = _coordinator(SMALL, robots=1, lease_seconds=2.0, clock=clock)
    world = World(*SMALL.shape, SMALL.entries)
    robot = Robot(coord, 'r1')
    claim = robot.claim()
    if block_moved:
        assert perform_step(world, 'r1', claim.step).error is None
    clock.now += 1.0
    assert coord.expire_leases(lambda: world.heights.tolist()) == []
    clock.now += 1.5
    assert coord.expire_leases(lambda: world.heights.tolist()) == ['r1']
    assert coord.progress().steps_reclaimed == 1
    assert coord.progress().steps_done == (1 if block_moved else 0)
    late = robot.report(claim.step.id)
    assert not late.accepted
    fresh = Robot(coord, 'r1')
    assert fresh.claim().step.id == claim.step.id + (1 if block_moved else 0)


def test_reconciliation_waits_for_fresh_heights():
    clock = Clock()
    coord = _coordinator(SMALL, robots=1, lease_seconds=1.0, clock=clock)
    robot = Robot(coord, 'r1')
    robot.claim()
    clock.now += 5.0
    assert coord.expire_leases(lambda: None) == ['r1']
    assert coord.progress().steps_in_progress == 1
    assert coord.expire_leases(lambda: [[0] * SMALL.shape[1]] * SMALL.shape[0],
                               heights_as_of=clock.now - 10) == []
    assert coord.progress().steps_in_progress == 1
    coord.expire_leases(lambda: [[0] * SMALL.shape[1]] * SMALL.shape[0])
    assert coord.progress().steps_in_progress == 0


def test_re_registering_orphans_the_held_step():
    coord = _coordinator(SMALL, robots=1)
    robot = Robot(coord, 'r1')
    claim = robot.claim()
    again = Robot(coord, 'r1')
    assert not robot.report(claim.step.id).accepted
    assert not again.report(claim.step.id).accepted
    assert again.claim().status == ClaimStatus.WAIT
    coord.expire_leases(lambda: [[0] * SMALL.shape[1]] * SMALL.shape[0])
    assert again.claim().step.id == claim.step.id


def test_same_plan_is_a_no_op_and_a_different_one_needs_a_reset():
    coord = _coordinator(SMALL, robots=1)
    robot = Robot(coord, 'r1')
    robot.report(robot.claim().step.id)
    assert coord.load_plan(SMALL, 1, PAPER).accepted
    assert coord.progress().steps_done == 1
    refused = coord.load_plan(CASTLE, 1, PAPER)
    assert not refused.accepted and plan_id(SMALL) in refused.reason
    assert coord.plan_id == plan_id(SMALL)
    assert coord.load_plan(CASTLE, 1, PAPER, reset=True).accepted
    assert coord.plan_id == plan_id(CASTLE) and coord.progress().steps_done == 0


@pytest.mark.parametrize('robots, rules', [(0, PAPER), (1, 'fastest')])
def test_malformed_plan_requests_are_refused(robots, rules):
    assert not Coordinator().load_plan(SMALL, robots, rules).accepted


def test_a_restarted_coordinator_resumes_from_its_journal(tmp_path):
    path = tmp_path / 'journal.sqlite'
    clock = Clock()
    coord = _coordinator(CASTLE, robots=1, clock=clock, journal=Journal(path))
    world = World(*CASTLE.shape, CASTLE.entries)
    robot = Robot(coord, 'r1')
    for _ in range(5):
        claim = robot.claim()
        assert perform_step(world, 'r1', claim.step).error is None
        assert robot.report(claim.step.id).accepted
    claim = robot.claim()
    assert perform_step(world, 'r1', claim.step).error is None
    restarted = Coordinator(clock=clock, journal=Journal(path))
    ack = restarted.load_plan(CASTLE, 1, PAPER)
    assert ack.accepted and '5 steps done' in ack.reason and '1 claimed' in ack.reason
    assert not Coordinator(journal=Journal(path)).load_plan(SMALL, 1, PAPER).accepted
    clock.now += 10 * restarted.lease_seconds
    restarted.expire_leases(lambda: world.heights.tolist())
    assert restarted.progress().steps_done == 6
    again = Robot(restarted, 'r1')
    assert again.claim().step.id == 6


def test_progress_counts_blocks_and_eta():
    clock = Clock()
    coord = _coordinator(SMALL, robots=1, clock=clock)
    robot = Robot(coord, 'r1')
    assert coord.progress().eta_seconds == -1.0
    claim = robot.claim()
    clock.now += 2.0
    robot.report(claim.step.id)
    p = coord.progress()
    total = len(SMALL.steps)
    assert p.steps_done == 1 and p.blocks_placed == 1 and p.blocks_removed == 0
    assert p.eta_seconds == pytest.approx(2.0 * (total - 1))
    assert p.percent_done == pytest.approx(100.0 / total)
    assert np.isclose(p.elapsed_seconds, 2.0)


def test_extended_leases_survive_a_coordinator_stall():
    clock = Clock()
    coord = _coordinator(SMALL, robots=1, lease_seconds=2.0, clock=clock)
    Robot(coord, 'r1').claim()
    clock.now += 5.0
    coord.extend_leases(5.0)
    assert coord.expire_leases(lambda: None) == []
    clock.now += 2.5
    assert coord.expire_leases(lambda: None) == ['r1']
