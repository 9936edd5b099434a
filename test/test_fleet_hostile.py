"""Hostile and broken requests against the ROS-free Coordinator and World.

A hypothesis state machine runs a real build with well-behaved robots (register, claim, execute
the step on the world, report; some die mid-step and lose their lease) and, interleaved, fires
requests that are wrong by construction: unknown robots, wrong or stale sessions, reused request
ids, reports for steps the robot does not own, duplicate and late reports, reports for another
plan, a different plan mid-build, cells outside the grid, illegal moves and block actions. Every
bad request must be refused with a reason and leave the state exactly as it was (a white-box
snapshot of the coordinator, its journal and the world); accepted bad requests must be zero.
Good requests must be accepted, so the state the bad ones hit keeps growing.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
import tempfile
from typing import Optional

from hypothesis import HealthCheck, settings, strategies as st
from hypothesis.stateful import (initialize, invariant, precondition, rule,
                                 RuleBasedStateMachine)
import numpy as np

from termes_ros.fleet.coordinator import Coordinator
from termes_ros.fleet.driver import driver_calls, local_world_link, perform_step, StepOutcome
from termes_ros.fleet.journal import Journal
from termes_ros.fleet.status import ClaimStatus, StepState
from termes_ros.fleet.world import World
from termes_ros.planning.plan import ADD, plan_id, REMOVE, Step
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import DAG, PAPER, paper_batch_end, plan_index

PLAN = make_plan([[2, 1], [0, 3]])
OTHER_PLAN = make_plan([[1]])
ROWS, COLS = PLAN.shape
LEASE = 5.0
ROBOT_IDS = ('r0', 'r1', 'r2')
GHOST_IDS = ('ghost', 'r9', 'R0', 'r0 ')

outside_cells = st.one_of(
    st.tuples(st.integers(-3, -1), st.integers(-3, COLS + 2)),
    st.tuples(st.integers(ROWS, ROWS + 3), st.integers(-3, COLS + 2)),
    st.tuples(st.integers(0, ROWS - 1), st.sampled_from([-2, -1, COLS, COLS + 1])))
inside_cells = st.tuples(st.integers(0, ROWS - 1), st.integers(0, COLS - 1))
sessions = st.text(alphabet='0123456789abcdef', min_size=0, max_size=16)


@dataclass
class Client:
    """What a well-behaved robot knows about itself."""

    session: str
    last_request: int = 0
    step: Optional[Step] = None

    def next_request(self) -> int:
        self.last_request += 1
        return self.last_request


def perform(world: World, rid: str, step: Step, upto_action: bool = False) -> None:
    """Execute ``step`` for ``rid`` call by call as a driver does; every call must be accepted.

    With ``upto_action`` stop right after the block moved (the robot dies on the structure).
    """
    calls, block = driver_calls(step)
    act = local_world_link(world, rid)
    for name, kwargs in calls[:block + 1] if upto_action else calls:
        out = act(name, **kwargs)
        assert out.accepted, f'{rid} step {step.id}: {out.reason}'


def coordinator_snapshot(coord: Coordinator, journal: Journal) -> object:
    """Everything the coordinator remembers, except the refusal note it shows on progress."""
    build = coord._build
    build_state = None if build is None else {
        k: v for k, v in vars(build).items()
        if k not in ('_plan', '_ready', '_index', '_clock', '_fleet')}
    if build is not None:
        build_state['_ready'] = sorted(build._ready)
    return copy.deepcopy((
        {rid: vars(r) for rid, r in coord._robots.items()}, build_state,
        journal.plan_id(), journal.finished(), journal.done_steps(), journal.claimed_steps()))


def world_snapshot(world: World) -> object:
    """Heights, robot bodies and block counters (not the refusal counters)."""
    return (world.heights.tolist(), {rid: (b.cell, b.carrying) for rid, b in world.robots.items()},
            world.dropped, world.picked_up)


class HostileFleet(RuleBasedStateMachine):
    """A build under fire; see the module docstring."""

    def __init__(self) -> None:
        super().__init__()
        self.dir = tempfile.TemporaryDirectory()
        self.now = 0.0
        self.journal = Journal(Path(self.dir.name) / 'journal.sqlite')
        self.coord = Coordinator(LEASE, clock=lambda: self.now, journal=self.journal)
        self.world = World(ROWS, COLS, PLAN.entries)
        self.clients: dict[str, Client] = {}
        self.zombies: list[tuple[str, Client]] = []
        self.dead: dict[str, Client] = {}
        self.bad_accepted = 0

    def teardown(self) -> None:
        self.journal.close()
        self.dir.cleanup()

    @initialize(rules=st.sampled_from([PAPER, DAG]), robots=st.integers(1, 3))
    def load(self, rules: str, robots: int) -> None:
        self.rules_robots = (rules, robots)
        assert self.coord.load_plan(PLAN, robots, rules).accepted

    # -- checking a bad request -----------------------------------------------------------

    def refused(self, request) -> None:
        """Send ``request()``; it must be refused with a reason and change nothing."""
        before = (coordinator_snapshot(self.coord, self.journal), world_snapshot(self.world))
        answer = request()
        after = (coordinator_snapshot(self.coord, self.journal), world_snapshot(self.world))
        if answer.accepted:
            self.bad_accepted += 1
        assert not answer.accepted, f'bad request accepted: {answer}'
        assert answer.reason, f'refusal without a reason: {answer}'
        assert after == before, f'refused request changed the state ({answer.reason})'

    # -- good robots --------------------------------------------------------------------

    @precondition(lambda self: len(self.clients) < len(ROBOT_IDS))
    @rule(data=st.data())
    def register(self, data) -> None:
        rid = data.draw(st.sampled_from([r for r in ROBOT_IDS if r not in self.clients]))
        if rid in self.dead:
            self.world.retire(rid)
            del self.dead[rid]
        reg = self.coord.register(rid, plan_id(PLAN))
        assert reg.accepted, reg.reason
        self.clients[rid] = Client(reg.session)

    @precondition(lambda self: any(c.step is None for c in self.clients.values()))
    @rule(data=st.data())
    def claim(self, data) -> None:
        rid = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items()
                                               if c.step is None)))
        client = self.clients[rid]
        answer = self.coord.claim(rid, client.session, client.next_request())
        assert answer.accepted, answer.reason
        if answer.status == ClaimStatus.ASSIGNED:
            client.step = answer.step

    def way_clear(self) -> bool:
        """No dead robot's body is on the grid: a body left on the structure blocks the ways
        through its cell until its lease lapses and the world takes it off (a driver then waits,
        which this model does not)."""
        return all(self.world.robots[rid].cell is None
                   for rid in self.dead if rid in self.world.robots)

    @precondition(lambda self: any(c.step is not None for c in self.clients.values())
                  and self.way_clear())
    @rule(data=st.data())
    def execute_and_report(self, data) -> None:
        rid = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items() if c.step)))
        client = self.clients[rid]
        perform(self.world, rid, client.step)
        ack = self.coord.report(rid, client.session, client.next_request(), client.step.id,
                                True, plan_id(PLAN))
        assert ack.accepted, ack.reason
        self.zombies.append((rid, copy.copy(client)))
        client.step = None

    @precondition(lambda self: any(c.step is not None for c in self.clients.values())
                  and self.way_clear())
    @rule(data=st.data(), block_moved=st.booleans())
    def die_mid_step(self, data, block_moved: bool) -> None:
        """The robot stops for good, before or right after moving its block."""
        rid = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items() if c.step)))
        client = self.clients.pop(rid)
        if block_moved:
            perform(self.world, rid, client.step, upto_action=True)
        self.dead[rid] = client
        self.zombies.append((rid, copy.copy(client)))

    @rule(seconds=st.floats(0.1, 2 * LEASE))
    def time_passes(self, seconds: float) -> None:
        """Time passes; live robots keep their leases, dead ones lose them (a lease lapses once
        more than its time has passed since it was renewed)."""
        self.now += seconds
        for rid, client in self.clients.items():
            if seconds <= LEASE:
                assert self.coord.heartbeat(rid, client.session).accepted
        for rid in self.coord.expire_leases(lambda: self.world.heights.tolist()):
            self.clients.pop(rid, None)
            self.dead.pop(rid, None)
            self.world.retire(rid)

    @precondition(lambda self: self.way_clear())
    @rule()
    def coordinator_restarts(self) -> None:
        """A new coordinator on the same journal; the planner sends the same plan again.

        Live robots finish the step in hand (their reports go nowhere) and must register
        again; every session of the old coordinator is now stale.
        """
        for rid, client in self.clients.items():
            if client.step is not None:
                perform(self.world, rid, client.step)
            self.zombies.append((rid, copy.copy(client)))
        self.clients = {}
        self.coord = Coordinator(LEASE, clock=lambda: self.now, journal=self.journal)
        rules, robots = self.rules_robots
        assert self.coord.load_plan(PLAN, robots, rules).accepted
        assert self.coord.load_plan(PLAN, robots, rules).reason == 'same plan, already loaded'

    # Good requests are drawn as often as two bad ones each, so builds get somewhere.
    claim_again = claim
    execute_and_report_again = execute_and_report
    register_again = register

    # -- bad requests to the coordinator --------------------------------------------------

    @rule(rid=st.sampled_from(GHOST_IDS), session=sessions, request=st.integers(0, 2 ** 40))
    def claim_by_unknown_robot(self, rid: str, session: str, request: int) -> None:
        self.refused(lambda: self.coord.claim(rid, session, request))

    @rule(rid=st.sampled_from(GHOST_IDS), session=sessions, step=st.integers(-3, 15),
          done=st.booleans())
    def report_by_unknown_robot(self, rid: str, session: str, step: int, done: bool) -> None:
        self.refused(lambda: self.coord.report(rid, session, 1, step, done))

    @rule(rid=st.sampled_from(GHOST_IDS + ROBOT_IDS), session=sessions)
    def heartbeat_with_wrong_session(self, rid: str, session: str) -> None:
        client = self.clients.get(rid)
        if client is None or session != client.session:
            self.refused(lambda: self.coord.heartbeat(rid, session))

    @precondition(lambda self: self.clients)
    @rule(data=st.data(), session=sessions)
    def claim_with_wrong_session(self, data, session: str) -> None:
        rid = data.draw(st.sampled_from(sorted(self.clients)))
        if session != self.clients[rid].session:
            self.refused(lambda: self.coord.claim(rid, session, 10 ** 9))

    @precondition(lambda self: any(c.last_request for c in self.clients.values()))
    @rule(data=st.data())
    def reused_request_id(self, data) -> None:
        rid = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items()
                                               if c.last_request)))
        client = self.clients[rid]
        old = data.draw(st.integers(0, client.last_request))
        self.refused(lambda: self.coord.claim(rid, client.session, old))
        if client.step is not None:
            self.refused(lambda: self.coord.report(rid, client.session, old, client.step.id,
                                                   True))

    @precondition(lambda self: self.clients)
    @rule(data=st.data(), step=st.integers(-3, len(PLAN.steps) + 3), done=st.booleans())
    def report_step_not_owned(self, data, step: int, done: bool) -> None:
        rid = data.draw(st.sampled_from(sorted(self.clients)))
        client = self.clients[rid]
        if client.step is not None and client.step.id == step:
            return
        self.refused(lambda: self.coord.report(rid, client.session, client.last_request + 1,
                                               step, done))

    @precondition(lambda self: len(self.clients) > 1
                  and any(c.step is not None for c in self.clients.values()))
    @rule(data=st.data(), done=st.booleans())
    def report_step_of_another_robot(self, data, done: bool) -> None:
        owner = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items() if c.step)))
        rid = data.draw(st.sampled_from(sorted(r for r in self.clients if r != owner)))
        client = self.clients[rid]
        self.refused(lambda: self.coord.report(rid, client.session, client.last_request + 1,
                                               self.clients[owner].step.id, done))

    @precondition(lambda self: any(c.step is not None for c in self.clients.values()))
    @rule(data=st.data(), hint=st.sampled_from(['0' * 16, plan_id(OTHER_PLAN), 'x']))
    def report_for_other_plan(self, data, hint: str) -> None:
        rid = data.draw(st.sampled_from(sorted(r for r, c in self.clients.items() if c.step)))
        client = self.clients[rid]
        self.refused(lambda: self.coord.report(rid, client.session, client.last_request + 1,
                                               client.step.id, True, hint))

    @precondition(lambda self: self.zombies)
    @rule(data=st.data(), done=st.booleans())
    def late_or_duplicate_report(self, data, done: bool) -> None:
        """A report from a robot's past: its step done since, or its session replaced."""
        rid, past = data.draw(st.sampled_from(self.zombies))
        now = self.clients.get(rid) or self.dead.get(rid)
        if past.step is None or (now is not None and now.step is not None
                                 and now.step.id == past.step.id and now.session == past.session):
            return
        self.refused(lambda: self.coord.report(rid, past.session, past.last_request + 1,
                                               past.step.id, done))

    @precondition(lambda self: not self.coord.finished)
    @rule(reset=st.just(False))
    def different_plan_mid_build(self, reset: bool) -> None:
        self.refused(lambda: self.coord.load_plan(OTHER_PLAN, 2, PAPER, reset=reset))

    @rule(robots=st.integers(-2, 0), rules=st.sampled_from(['paper', 'dag', 'PAPER', '', 'x']))
    def malformed_plan_request(self, robots: int, rules: str) -> None:
        self.refused(lambda: self.coord.load_plan(PLAN, robots, rules))

    @rule(hint=st.sampled_from(['0' * 16, plan_id(OTHER_PLAN)]))
    def register_for_other_plan(self, hint: str) -> None:
        self.refused(lambda: self.coord.register('r0', hint))

    @rule()
    def register_without_id(self) -> None:
        self.refused(lambda: self.coord.register(''))

    # -- bad requests to the world ------------------------------------------------------

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), cell=outside_cells)
    def move_outside_the_grid(self, rid: str, cell) -> None:
        self.refused(lambda: self.world.move(rid, cell))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), cell=outside_cells, drop=st.booleans())
    def block_action_outside_the_grid(self, rid: str, cell, drop: bool) -> None:
        self.refused(lambda: (self.world.drop if drop else self.world.pick_up)(rid, cell))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), b=inside_cells)
    def move_not_adjacent(self, rid: str, b) -> None:
        body = self.world.robots.get(rid)
        a = body.cell if body is not None else None
        if a is not None and abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
            self.refused(lambda: self.world.move(rid, b))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), cell=inside_cells)
    def enter_off_an_entry(self, rid: str, cell) -> None:
        if self.world.robots.get(rid) is None or self.world.robots[rid].cell is None:
            if cell not in PLAN.entries:
                self.refused(lambda: self.world.move(rid, cell))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), cell=st.one_of(inside_cells,
                                                                     st.none()),
          reservoir=st.booleans())
    def drop_without_a_block(self, rid: str, cell, reservoir: bool) -> None:
        body = self.world.robots.get(rid)
        if body is None or not body.carrying:
            self.refused(lambda: self.world.drop(rid, cell or (0, 0), reservoir))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS))
    def leave_off_the_grid(self, rid: str) -> None:
        body = self.world.robots.get(rid)
        if body is None or body.cell is None:
            self.refused(lambda: self.world.leave(rid))

    @precondition(lambda self: any(b.cell is not None for b in self.world.robots.values()))
    @rule(data=st.data())
    def reservoir_from_the_grid(self, data) -> None:
        rid = data.draw(st.sampled_from(sorted(r for r, b in self.world.robots.items()
                                               if b.cell is not None)))
        body = self.world.robots[rid]
        act = self.world.drop if body.carrying else self.world.pick_up
        self.refused(lambda: act(rid, None, reservoir=True))

    @rule(rid=st.sampled_from(ROBOT_IDS + GHOST_IDS), op=st.sampled_from([ADD, REMOVE]),
          flaw=st.sampled_from(['outside', 'jump', 'no entry', 'own path']), data=st.data())
    def execute_broken_step(self, rid: str, op: str, flaw: str, data) -> None:
        """A whole step for the world to run (ExecuteStep) that cannot run to its end."""
        entry = PLAN.entries[0]
        walk = [entry, (entry[0] + 1, entry[1]), (entry[0] + 2, entry[1])]
        cell = (entry[0] + 2, entry[1] + 1)
        if flaw == 'outside':
            cell = data.draw(outside_cells)
        elif flaw == 'jump':
            walk.append((entry[0] + 4, entry[1]))
        elif flaw == 'no entry':
            walk = walk[1:]
        else:
            cell = walk[-1]
        step = Step(0, 1 if op == ADD else 2, op, cell, tuple(walk))
        self.refused(lambda: _Refusal(perform_step(self.world, rid, step)))

    # -- invariants -----------------------------------------------------------------------

    @invariant()
    def no_bad_request_accepted(self) -> None:
        assert self.bad_accepted == 0

    @invariant()
    def heights_follow_done_steps(self) -> None:
        """Every cell without a step in flight holds exactly what the done steps put there."""
        build = self.coord._build
        if build is None:
            return
        in_flight = {build.step(s).cell for s in range(build.steps_total)
                     if build.state(s) == StepState.CLAIMED}
        for (r, c), h in np.ndenumerate(self.world.heights):
            if (r, c) not in in_flight:
                assert h == build.height_after_done((r, c)), (r, c)

    @invariant()
    def blocks_are_accounted_for(self) -> None:
        """Taken from the reservoir - returned = on the grid + carried (alive or retired)."""
        w = self.world
        carried = sum(b.carrying for b in w.robots.values())
        assert (w.taken_from_reservoir - w.returned_to_reservoir
                == int(w.heights.sum()) + carried + w.held_by_retired)


@dataclass(frozen=True)
class _Refusal:
    """A step outcome seen as an answer: accepted when the step ran to its end."""

    outcome: StepOutcome

    @property
    def accepted(self) -> bool:
        return self.outcome.error is None

    @property
    def reason(self) -> str:
        return self.outcome.error or ''


TestHostileFleet = HostileFleet.TestCase
TestHostileFleet.settings = settings(max_examples=40, stateful_step_count=50, deadline=None,
                                     suppress_health_check=[HealthCheck.too_slow])


def test_good_robots_alone_finish_the_build() -> None:
    """The machine's good requests really build: two robots alone reach the target."""
    world = World(ROWS, COLS, PLAN.entries)
    coord = Coordinator(LEASE, clock=lambda: 0.0)
    assert coord.load_plan(PLAN, 2, PAPER).accepted
    clients = {rid: Client(coord.register(rid).session) for rid in ROBOT_IDS[:2]}
    for _ in range(len(PLAN.steps)):
        for rid, client in clients.items():
            answer = coord.claim(rid, client.session, client.next_request())
            client.step = answer.step if answer.status == ClaimStatus.ASSIGNED else None
        for rid, client in clients.items():
            if client.step is not None:
                perform(world, rid, client.step)
                assert coord.report(rid, client.session, client.next_request(),
                                    client.step.id, True).accepted
    assert coord.finished
    assert world.heights.tolist() == PLAN.target


def test_paper_batches_follow_the_live_fleet() -> None:
    """Planned for one robot: batch 1 opens with three leases live, batch 2 with one."""
    now = [0.0]
    coord = Coordinator(LEASE, clock=lambda: now[0])
    assert coord.load_plan(PLAN, 1, PAPER).accepted
    world = World(ROWS, COLS, PLAN.entries)
    clients = {rid: Client(coord.register(rid).session) for rid in ROBOT_IDS}
    index = plan_index(PLAN)

    def run(expected: int) -> None:
        client = clients['r0']
        step = coord.claim('r0', client.session, client.next_request()).step
        assert step.id == expected
        perform(world, 'r0', step)
        assert coord.report('r0', client.session, client.next_request(), step.id, True).accepted

    run(0)
    assert coord._build._batches[1] == list(range(1, paper_batch_end(index, 1, 3))) == [1, 2, 3]
    run(1)
    run(2)
    now[0] += LEASE + 0.1
    assert coord.heartbeat('r0', clients['r0'].session).accepted is False
    clients['r0'] = Client(coord.register('r0').session)
    assert coord.expire_leases(lambda: world.heights.tolist()) == ['r1', 'r2']
    run(3)
    assert coord._build._batches[2] == list(range(4, paper_batch_end(index, 4, 1))) == [4]
