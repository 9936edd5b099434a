"""Dag rules in one process: the coordinator's revisions and the robots' graph execution, with
robots in threads that move in real (short) time, die and join.

The transport is a shared in-process bus; the coordinator is ticked as its node ticks it (leases,
world sync, strays, revisions). What is checked is what the world did: the target heights, every
step's block moved exactly once, no collision in the world's motions, and each cell's block
operations in an order the plan's dependencies allow.
"""

from __future__ import annotations

import threading
import time
from typing import Optional

import numpy as np
import pytest

from termes_ros.fleet.agent import Agent, GraphLink, LocalCoordinatorLink
from termes_ros.fleet.coordinator import Coordinator, RevisionJob, WorldRecord
from termes_ros.fleet.driver import Pace, SimulatedDriver, local_world_link
from termes_ros.fleet.graph_robot import Board, Count, WorldView
from termes_ros.fleet.graph_run import Phase, Revision
from termes_ros.fleet.journal import Journal
from termes_ros.fleet.observer import BodyObserver, RuleObserver
from termes_ros.fleet.status import ClaimStatus, RobotMode
from termes_ros.fleet.world import World
from termes_ros.planning.dag import block_predecessors
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan
from termes_ros.planning.reschedule import schedule_rest
from termes_ros.planning.schedule import DAG
from termes_ros.planning.structure import load_structure

CASTLE = make_plan(load_structure('castle'), tree='rays')
PACE = Pace(move_seconds=0.003, pickup_seconds=0.003, drop_seconds=0.003)
DEADLINE = 60.0


class _Dead(BaseException):
    """Raised in a killed robot's thread: it stops where it is, its body stays."""


class _KillableLink:
    """A world link that serializes access to the shared world and dies on demand."""

    def __init__(self, team: 'Team', robot_id: str) -> None:
        self._team = team
        self._act = local_world_link(team.world, robot_id, team.plan_id)
        self.dead = False

    def __call__(self, *args, **kwargs):
        if self.dead:
            raise _Dead()
        with self._team.lock:
            return self._act(*args, **kwargs)


class Team:
    """A coordinator, a world with bodies and robots in threads, on an in-process bus."""

    def __init__(self, plan, robots: int, lease: float = 0.6) -> None:
        self.plan, self.plan_id = plan, plan_id(plan)
        self.lock = threading.RLock()
        self.world = World(*plan.shape, plan.entries)
        self.world.adopt_plan(self.plan_id, plan.steps)
        self.coordinator = Coordinator(lease_seconds=lease, world=self._record,
                                       gather_seconds=0.5)
        assert self.coordinator.load_plan(plan, robots, DAG).accepted
        self.boards: list[Board] = []
        self.agents: dict[str, Agent] = {}
        self.links: dict[str, _KillableLink] = {}
        self.threads: list[threading.Thread] = []
        self.revisions = []
        self._stop = False
        for i in range(robots):
            self.add_robot(f'robot{i + 1}')

    def _record(self) -> WorldRecord:
        w = self.world
        busy = frozenset(r for r, b in w.robots.items() if b.cell is not None or b.carrying)
        return WorldRecord(w.plan_id, dict(w.done_by), w.heights.tolist(), busy, w.accepted)

    def _view(self) -> WorldView:
        with self.lock:
            return WorldView(self.world.heights.copy(), frozenset(self.world.entries),
                             frozenset(b.cell for b in self.world.robots.values()
                                       if b.cell is not None))

    def _publish(self, count: Count) -> None:
        with self.lock:
            self.coordinator.counted(count.robot_id, count.epoch, count.number, count.stopped,
                                     count.stranded, count.world_actions)
        for board in self.boards:
            board.heard_count(count)

    def add_robot(self, robot_id: str) -> None:
        board = Board()
        self.boards.append(board)
        if self.revisions:
            board.heard_revision(self.revisions[-1])
        link = _KillableLink(self, robot_id)
        team = self

        class Link(LocalCoordinatorLink):
            def register(self, plan, resuming, speed):
                with team.lock:
                    return super().register(plan, resuming, speed)

            def claim(self, *args):
                with team.lock:
                    return super().claim(*args)

        agent = Agent(Link(self.coordinator, robot_id), SimulatedDriver(link, PACE),
                      lambda state: None, sleep=lambda s: time.sleep(min(s, 0.05)),
                      graph=GraphLink(robot_id, board, self._publish, self._view,
                                      {self.plan_id: self.plan}.get))
        self.agents[robot_id], self.links[robot_id] = agent, link
        thread = threading.Thread(target=self._run, args=(agent,), daemon=True)
        self.threads.append(thread)
        thread.start()

    def _run(self, agent: Agent) -> None:
        try:
            agent.run(lambda: self._stop)
        except _Dead:
            pass

    def kill(self, robot_id: str) -> None:
        self.links[robot_id].dead = True

    def tick(self) -> None:
        """What the coordinator node does every tick, with the revision cut inline."""
        c = self.coordinator
        with self.lock:
            for rid, agent in self.agents.items():
                if not self.links[rid].dead and agent.session:
                    c.heartbeat(rid, agent.session)
            for rid in c.expire_leases(lambda: None):
                self.world.retire(rid)
            c.sync_with_world()
            for rid in c.strays():
                self.world.retire(rid)
            job = c.revision_job()
        if job is not None:
            parts = schedule_rest(job.plan, job.done, job.heights, len(job.robots), job.speeds)
            with self.lock:
                c.adopt_revision(job.robots, parts)
        revision = c.graph.revision
        if not self.revisions or revision != self.revisions[-1]:
            self.revisions.append(revision)
            for board in self.boards:
                board.heard_revision(revision)

    def run_until(self, done, deadline: float = DEADLINE) -> None:
        end = time.monotonic() + deadline
        while not done() and time.monotonic() < end:
            self.tick()
            time.sleep(0.01)

    def finish(self) -> None:
        self.run_until(lambda: self.coordinator.finished)
        self.run_until(lambda: all(a.state.mode in (RobotMode.FINISHED, RobotMode.FAILED)
                                   or self.links[rid].dead
                                   for rid, a in self.agents.items()), 5.0)
        self._stop = True
        for thread in self.threads:
            thread.join(timeout=5)

    def check_world(self) -> None:
        """The world reached the target with every step done once, no collision seen and the
        dag order kept."""
        w = self.world
        assert self.coordinator.finished
        assert w.heights.tolist() == self.plan.target
        assert sorted(w.done_by) == list(range(len(self.plan.steps)))
        bodies = BodyObserver()
        rules = RuleObserver(DAG, len(self.plan.steps), [0] * len(self.plan.steps),
                             block_predecessors(self.plan))
        rules.record_world_order(list(w.done_by))
        for m in w.motions:
            bodies.record(m)
        assert bodies.report().total == 0, bodies.report()
        assert rules.rule_violations() == []


def test_a_team_runs_the_schedule_without_claims_or_refusals():
    team = Team(CASTLE, 3)
    team.finish()
    team.check_world()
    assert team.world.refused == 0
    running = [r for r in team.revisions if r.phase == Phase.RUNNING]
    assert len(running) == 1 and running[0].robots == ('robot1', 'robot2', 'robot3')
    assert all(a.state.mode == RobotMode.FINISHED for a in team.agents.values())
    assert team.coordinator.progress().bodies and team.coordinator.progress().revisions == 1


@pytest.mark.parametrize('robots', [3, 5])
def test_a_robot_that_dies_mid_build_has_its_steps_rescheduled(robots):
    team = Team(CASTLE, robots)
    team.run_until(lambda: len(team.world.done_by) >= 15)
    team.kill('robot2')
    team.finish()
    team.check_world()
    last = [r for r in team.revisions if r.phase == Phase.RUNNING][-1]
    assert 'robot2' not in last.robots and len(last.robots) == robots - 1
    assert any(r.phase == Phase.DRAINING and 'robot2' in r.gone for r in team.revisions)


def test_a_wait_on_a_dead_robot_ends_when_a_restarted_coordinator_is_heard():
    # the coordinator that cut the revision is gone before it saw robot2 die: only the new
    # coordinator's revision (another epoch, gathering) can tell robot1 to stop waiting (it
    # waited for the dead robot until the run timed out: dag-3 run 5 of the soak)
    plan = make_plan(load_structure('castle'))  # its first part waits for the second's
    team = Team(plan, 2, lease=60.0)
    team.run_until(lambda: bool(team.revisions) and team.revisions[-1].phase == Phase.RUNNING)
    team.kill('robot2')  # before its first action: robot1 soon waits for one
    robot1 = team.agents['robot1']
    end = time.monotonic() + 10.0
    while 'waiting for robot2' not in robot1.state.detail:  # told after WAIT_SAY_SECONDS
        assert time.monotonic() < end, robot1.state
        time.sleep(0.05)
    restarted = Revision(team.plan_id, 'restarted', -1, Phase.GATHERING, (), None)
    with team.lock:
        team.world.retire('robot2')  # a stray to the new coordinator: taken off the world
    for board in team.boards:
        board.heard_revision(restarted)
    end = time.monotonic() + 5.0
    while robot1.state.detail != 'the coordinator gathers robots for the first revision':
        assert time.monotonic() < end, robot1.state
        time.sleep(0.05)
    body = team.world.robots['robot1']
    assert body.cell is None and not body.carrying  # it went home by the world's heights
    team._stop = True


def test_a_robot_that_joins_gets_a_share_of_the_steps_left():
    team = Team(CASTLE, 2)
    team.run_until(lambda: len(team.world.done_by) >= 10)
    team.add_robot('robot9')
    team.finish()
    team.check_world()
    last = [r for r in team.revisions if r.phase == Phase.RUNNING][-1]
    assert 'robot9' in last.robots
    assert team.world.done_by and 'robot9' in set(team.world.done_by.values())


@pytest.mark.parametrize('under_way', ['no', 'journal', 'world', 'dropped'])
def test_a_build_under_way_gathers_robots_for_a_lease_at_most(under_way, tmp_path):
    """A restarted coordinator gathered for all of ``gather_seconds`` while the robots still at
    work registered again within about a heartbeat (the dag-5 soak lost 6.3 s a run to it).
    'dropped': it had taken another planner's plan first and dropped that unstarted build for
    the plan the world is in use by; it gathered for all of ``gather_seconds`` too."""
    now = [0.0]
    pid = plan_id(CASTLE)
    heights = [[0] * CASTLE.shape[1] for _ in range(CASTLE.shape[0])]
    heights[0][0] = int(under_way in ('world', 'dropped'))  # a block: the world is in use
    journal = Journal(tmp_path / 'coordinator.sqlite')
    if under_way == 'journal':
        journal.start(pid, len(CASTLE.steps), CASTLE, 2, DAG)
        journal.record_done(0)
    record = WorldRecord(pid, {}, heights)
    coordinator = Coordinator(lease_seconds=3.0, clock=lambda: now[0], journal=journal,
                              world=lambda: record, gather_seconds=5.0)
    if under_way == 'dropped':
        assert coordinator.load_plan(make_plan([[1, 2]]), 2, DAG).accepted
    ack = coordinator.load_plan(CASTLE, 2, DAG)
    assert ack.accepted and ('dropped' in ack.reason) == (under_way == 'dropped'), ack.reason
    session = coordinator.register('r1').session

    def job_at(seconds: float) -> Optional[RevisionJob]:
        now[0] = seconds
        assert coordinator.heartbeat('r1', session).accepted
        return coordinator.revision_job()

    assert job_at(0.0) is None and job_at(2.9) is None  # one robot of the two planned
    if under_way == 'no':
        assert job_at(3.0) is None and job_at(4.9) is None
    job = job_at(3.0 if under_way != 'no' else 5.0)
    assert job is not None and job.robots == ('r1',)


def test_a_restarted_coordinator_leaves_the_bodies_of_robots_at_work_for_a_lease():
    """A restarted coordinator took every body off the grid at once, since none held a lease
    with it yet: robots still at work had the rest of their step refused (dag-5 soak, run 8)."""
    now = [0.0]
    heights = [[0] * CASTLE.shape[1] for _ in range(CASTLE.shape[0])]
    record = WorldRecord(plan_id(CASTLE), {}, heights, frozenset({'r1', 'r2'}))
    coordinator = Coordinator(lease_seconds=3.0, clock=lambda: now[0], world=lambda: record)
    assert coordinator.load_plan(CASTLE, 2, DAG).accepted
    assert coordinator.strays() == []
    now[0] = 1.0
    session = coordinator.register('r1').session
    for seconds, strays in ((1.0, []), (3.9, []), (4.0, ['r2'])):
        now[0] = seconds
        assert coordinator.heartbeat('r1', session).accepted
        assert coordinator.strays() == strays  # r2 is gone: it did not register within a lease


def test_no_revision_is_cut_from_a_world_older_than_the_robots_last_action():
    record = None
    coordinator = Coordinator(world=lambda: record, gather_seconds=0.0)
    coordinator.load_plan(CASTLE, 1, DAG)
    session = coordinator.register('r1').session
    assert coordinator.live_robots() == ()  # not heard from since it registered
    assert coordinator.heartbeat('r1', session).accepted
    record = WorldRecord(plan_id(CASTLE), {}, [[0] * CASTLE.shape[1]] * CASTLE.shape[0],
                         frozenset(), actions=5)
    coordinator.graph.world_mark = 6
    assert coordinator.revision_job() is None
    record = WorldRecord(record.plan_id, {}, record.heights, frozenset({'r1'}), actions=6)
    assert coordinator.revision_job() is None  # a robot is still on the grid
    record = WorldRecord(record.plan_id, {}, record.heights, frozenset(), actions=6)
    job = coordinator.revision_job()
    assert job is not None and job.robots == ('r1',) and job.done == frozenset()
    assert coordinator.revision_job() is None  # one cut at a time


def test_a_count_of_another_revision_or_robot_leaves_the_world_mark_alone():
    """A rogue's count (another epoch, or no member) once claimed 2^32 - 1 world actions and so
    held every later cut back for good: the build stalled at its first drain."""
    coordinator = Coordinator(world=lambda: None, gather_seconds=0.0)
    coordinator.load_plan(CASTLE, 1, DAG)
    session = coordinator.register('r1').session
    assert coordinator.heartbeat('r1', session).accepted
    graph = coordinator.graph
    graph.adopt(('r1',), schedule_rest(CASTLE, (), np.zeros(CASTLE.shape, int), 1))
    for epoch, number, robot in (('forged', graph.number, 'r1'),
                                 (graph.epoch, graph.number + 7, 'r1'),
                                 (graph.epoch, graph.number, 'ghost')):
        coordinator.counted(robot, epoch, number, False, False, 2 ** 32 - 1)
    assert graph.world_mark == 0
    coordinator.counted('r1', graph.epoch, graph.number, False, False, 12)
    assert graph.world_mark == 12


def test_a_count_of_another_revision_does_not_hide_a_robots_count():
    board = Board()
    real = Revision('p', 'e1', 3, Phase.RUNNING, ('r1',), None)
    board.heard_count(Count('r1', 'e1', 3, 9, True))
    board.heard_count(Count('r1', 'forged', 2 ** 31 - 1, 2 ** 32 - 1, False))
    board.heard_count(Count('r1', 'e1', 2, 1, False))  # a late copy of an older count
    assert board.count('r1', real) == Count('r1', 'e1', 3, 9, True)


def test_dag_rules_hand_out_no_steps():
    coordinator = Coordinator()
    coordinator.load_plan(CASTLE, 1, DAG)
    session = coordinator.register('r1').session
    claim = coordinator.claim('r1', session, 1)
    assert claim.status == ClaimStatus.WAIT and 'nothing is claimed' in claim.reason
