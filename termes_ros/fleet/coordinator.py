"""The coordinator: who may execute which step, and when (ROS-free).

:class:`Coordinator` serves the robots' requests for one build at a time; the coordinator node
and the tests drive it the same way. It knows nothing about ROS: time comes from an injected
clock, the world's heights (needed to reconcile a step whose robot vanished) from the caller,
durability from an optional :class:`~termes_ros.fleet.journal.Journal`. Which step may run next
is the business of its :class:`~termes_ros.fleet.build.Build` (the rules are described there).

Model (in the style of Open-RMF's free_fleet):

- every step is ``pending``, ``claimed`` (by one robot) or ``done``;
- a robot registers and gets a session token; claims, reports and heartbeats must carry it;
- every request carries ids and gets an :class:`Ack` (accepted, reason); a refused request
  leaves the state unchanged;
- a robot holds a lease renewed by any accepted request; when it lapses the robot is dropped and
  its claimed step is *orphaned*; a robot that registers again also orphans the step it held
  (its new session starts clean), and so does a coordinator restarted from its journal. An
  orphaned step is reconciled with the world: the block moved -> ``done``, not moved ->
  ``pending`` again;
- the plan is identified by :func:`~termes_ros.planning.plan.plan_id`; the same plan again is a
  no-op, a different plan while a build is unfinished is refused unless reset is requested;
- under dag rules no steps are claimed: the robots run the revisions of a
  :class:`~termes_ros.fleet.graph_run.GraphRun` (joins and leases lapsing start a drain; the
  caller cuts each revision off its thread, :meth:`Coordinator.revision_job`), and steps count
  as done when the world's record shows them;
- the world is the ground truth (when the coordinator is given its record, ``world``): a step
  counts as done only once the world records its block moved by the reporting robot; a report
  the world does not confirm is refused (``unconfirmed`` when the world may only be late), and
  the books are kept in line with the world (:meth:`Coordinator.sync_with_world`): a step the
  world shows done is done, whatever any robot said, and books that claim more than the world
  shows are rebuilt from the world.
"""

from __future__ import annotations

from dataclasses import dataclass
import secrets
import time
from typing import Callable, Mapping, Optional

from termes_ros.fleet.build import Build
from termes_ros.fleet.graph_run import GraphRun, Phase, Revision
from termes_ros.fleet.journal import Journal
from termes_ros.fleet.status import BuildState, ClaimStatus, StepState
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan, plan_id, Step
from termes_ros.planning.reschedule import RobotParts
from termes_ros.planning.schedule import DAG, PAPER, RULES

HeightsFn = Callable[[], Optional[list[list[int]]]]
ROBOT_ID_MAX = 64
"""Longest robot id accepted (ids are kept for the whole build)."""
ROBOTS_MAX = 1024
"""Most distinct robot ids a coordinator registers."""
REQUEST_GAP_MAX = 1 << 20
"""Largest step between a robot's consecutive request ids: a request id far ahead (a thief's
2**62, or 2**64 - 1) is refused instead of locking the real robot out of its session."""


@dataclass(frozen=True)
class WorldRecord:
    """What the world records of a build: its plan and, by step id, the robot that moved each
    step's block; with its heights, the robots on the grid or carrying a block (``busy``) and
    its count of accepted actions, when known (what cutting a revision needs)."""

    plan_id: str
    done_by: Mapping[int, str]
    heights: Optional[list[list[int]]] = None
    busy: frozenset[str] = frozenset()
    actions: int = 0

    @property
    def in_use(self) -> bool:
        """Whether the world has begun its plan: a step done, a block on the grid or a robot
        busy (it then follows no other plan)."""
        return bool(self.done_by or self.busy or any(map(any, self.heights or [])))

    def in_use_by(self, pid: str) -> bool:
        """Whether the world has begun plan ``pid`` (its build is under way there)."""
        return self.plan_id == pid and self.in_use


@dataclass(frozen=True)
class RevisionJob:
    """The inputs of the next revision (dag rules): the plan, the steps done and the heights
    the world shows, and the robots to share the steps left (slot order) with their nominal
    speed factors."""

    plan: Plan
    done: frozenset[int]
    heights: list[list[int]]
    robots: tuple[str, ...]
    speeds: tuple[float, ...]


WorldFn = Callable[[], Optional[WorldRecord]]
"""Returns the world's latest record (None: not known yet)."""


@dataclass(frozen=True)
class Ack:
    """Answer to a request: accepted or not, and why not.

    ``unconfirmed``: a done report refused only because the world does not show the step done
    (yet); asking again once the world's record is fresher may succeed.
    """

    accepted: bool
    reason: str = ''
    unconfirmed: bool = False


@dataclass(frozen=True)
class Registration:
    """Answer to a registration: the session token to carry in later requests."""

    accepted: bool
    reason: str
    session: str = ''
    plan_id: str = ''
    lease_seconds: float = 0.0


@dataclass(frozen=True)
class Assignment:
    """Answer to a claim: a step to execute (status ``assigned``) or why there is none now.

    ``plan_id`` is the plan being built ('' before the first); ``batch`` is the step's batch,
    numbered from 0.
    """

    accepted: bool
    reason: str
    status: ClaimStatus
    plan_id: str = ''
    step: Optional[Step] = None
    batch: int = 0


@dataclass
class Progress:
    """Figures for people: what the coordinator publishes on the progress topic.

    ``rules`` is '' before a plan; ``bodies`` whether robots have bodies (dag rules; under paper
    rules they pass through each other, as in the paper); ``current_batch`` is numbered from 0
    (0 when there are no batches); ``revisions`` counts the schedule revisions cut (dag rules);
    ``eta_seconds`` is -1 when unknown.
    """

    state: BuildState
    detail: str
    plan_id: str
    rules: str
    current_batch: int
    batches_total: int
    steps_done: int
    steps_in_progress: int
    steps_total: int
    blocks_placed: int
    blocks_removed: int
    robots_active: int
    steps_reclaimed: int
    elapsed_seconds: float
    eta_seconds: float
    bodies: bool = False
    revisions: int = 0

    @property
    def percent_done(self) -> float:
        """Share of steps done, in percent (100 for an empty plan)."""
        return 100.0 * self.steps_done / self.steps_total if self.steps_total else 100.0


@dataclass
class _Robot:
    session: str
    expires: float
    last_request: int = -1
    step_id: Optional[int] = None
    speed: float = 1.0
    heard: bool = False
    """Whether a request came after the registration (so the robot got its session)."""


class Coordinator:
    """Serves one build at a time to the robots; see the module docstring."""

    def __init__(self, lease_seconds: float = 3.0, clock: Callable[[], float] = time.monotonic,
                 journal: Optional[Journal] = None, world: Optional[WorldFn] = None,
                 gather_seconds: float = 5.0) -> None:
        if not lease_seconds > 0:
            raise TermesInputError(f'lease time must be positive, got {lease_seconds}')
        self.lease_seconds = float(lease_seconds)
        self.gather_seconds = gather_seconds
        self.epoch = secrets.token_hex(4)
        self._graph: Optional[GraphRun] = None
        self._clock = clock
        self._journal = journal
        self._robots: dict[str, _Robot] = {}
        self._known: set[str] = set()
        self._build: Optional[Build] = None
        self._refusal = ''
        self._world = world

    # -- plan -----------------------------------------------------------------------------

    @property
    def plan_id(self) -> str:
        """Id of the plan being built ('' before the first plan)."""
        return self._build.plan_id if self._build else ''

    @property
    def build(self) -> Optional[Build]:
        """The build in progress (None before the first plan and after a reset)."""
        return self._build

    @property
    def finished(self) -> bool:
        """True when a plan is loaded and every step is done."""
        return self._build is not None and self._build.finished

    @property
    def graph(self) -> Optional[GraphRun]:
        """The revisions of the build under dag rules (None under paper rules)."""
        return self._graph

    def load_plan(self, plan: Plan, robots: int, rules: str = PAPER, reset: bool = False) -> Ack:
        """Adopt ``plan``, batched for ``robots`` robots, under ``rules``.

        The same plan again is accepted and changes nothing. A different plan while a build is
        unfinished (in memory or in the journal) is refused unless ``reset``, or unless the world
        is in use by that plan and no step of the build in memory is done: the world never took
        that build up (a coordinator that lost its journal took a second planner's plan), and
        the coordinator follows the world. A different plan after a finished build is refused
        while the world still holds blocks or robots (the world builds a plan only from an
        empty grid). Steps the journal records as done for this plan are restored as done (a
        restarted coordinator resumes).
        """
        if rules not in RULES:
            return self._refuse_plan(f'unknown rules {rules!r} (use paper or dag)')
        if robots < 1:
            return self._refuse_plan(f'robot count must be at least 1, got {robots}')
        if [s.id for s in plan.steps] != list(range(len(plan.steps))):
            return self._refuse_plan('step ids must be 0, 1, 2, ... in plan order')
        pid = plan_id(plan)
        if self._build is not None and self._build.plan_id == pid and not reset:
            return Ack(True, 'same plan, already loaded')
        world = self._world_now()
        record = world if self._build is not None else None
        dropped = ''
        if self._build is not None and not self.finished and not reset:
            if not self._world_builds_instead(record, pid):
                return self._refuse_plan(f'build of plan {self._build.plan_id} is unfinished; '
                                         f'refusing plan {pid} (request a reset to switch)')
            dropped = (f'; the world builds it, so plan {self._build.plan_id}, of which no '
                       f'step was done, is dropped')
            reset = True
        if record is not None and not reset and record.plan_id != pid and record.in_use:
            return self._refuse_plan(f'the world is in use by plan {record.plan_id}; '
                                     f'refusing plan {pid} until the world is cleared')
        done_ids: set[int] = set()
        claims: dict[int, str] = {}
        if self._journal is not None:
            journaled = self._journal.plan_id()
            if journaled not in ('', pid) and not reset and not self._journal.finished():
                return self._refuse_plan(f'journal holds unfinished plan {journaled}; refusing '
                                         f'plan {pid} (request a reset to switch)')
            if journaled == pid and not reset:
                done_ids = self._journal.done_steps()
                claims = self._journal.claimed_steps()
            else:
                self._journal.start(pid, len(plan.steps), plan, robots, rules)
        self._build = Build(plan, robots, rules, self._clock, self._fleet)
        # Robots are at work on a build with steps done or claimed, or one the world is in
        # use by (also when an unstarted build was dropped for it): they register again
        # within about a heartbeat.
        under_way = (not reset or bool(dropped)) and bool(
            done_ids or claims or world is not None and world.in_use_by(pid))
        gather = min(self.gather_seconds, self.lease_seconds) if under_way else self.gather_seconds
        self._graph = (GraphRun(plan, pid, robots, self.epoch, self._clock, gather)
                       if rules == DAG else None)
        for robot in self._robots.values():
            robot.step_id = None
        if self._graph is not None and self._robots:
            self._graph.robot_seen()
        for sid in sorted(done_ids):
            self._build.mark_done(sid)
        if done_ids and self._build.finished and self._journal is not None:
            self._journal.mark_finished()
        # A journaled claim's session died with the old coordinator, so the step is an orphan,
        # reconciled with the world like that of a robot that lost its lease. The robot may
        # still be executing it (only the coordinator crashed), so the orphan is dated one
        # lease ahead: it is reconciled once the robot had a lease's time to finish.
        for sid in claims:
            self._build.restore_claim(sid, self._clock() + self.lease_seconds)
        self._refusal = ''
        if done_ids or claims:
            return Ack(True, f'resumed: {len(done_ids)} steps done, {len(claims)} claimed')
        return Ack(True, 'loaded' + dropped)

    def _world_builds_instead(self, record: Optional[WorldRecord], pid: str) -> bool:
        """Whether the world is in use by plan ``pid``, not by the build in memory, of which no
        step is done."""
        return (record is not None and record.in_use_by(pid) and pid != self._build.plan_id
                and self._build.counts().done == 0)

    def resume(self) -> Optional[Ack]:
        """Resume the unfinished build the journal keeps, plan and all (None when there is
        none): a restarted coordinator needs no planner to finish it."""
        kept = self._journal.plan() if self._journal is not None else None
        if kept is None or self._journal.finished():
            return None
        plan, robots, rules = kept
        return self.load_plan(plan, robots, rules)

    def reset(self) -> Ack:
        """Forget the build (and the journal's record of it); robots keep their sessions."""
        self._build = None
        self._graph = None
        self._refusal = ''
        for robot in self._robots.values():
            robot.step_id = None
        if self._journal is not None:
            self._journal.start('', 0)
        return Ack(True, 'reset')

    def _refuse_plan(self, reason: str) -> Ack:
        self._refusal = reason
        return Ack(False, reason)

    def _fleet(self) -> tuple[int, int]:
        """(robots holding a lease, robots ever registered): the build re-cuts batches by it."""
        return self.robots_active(), len(self._known)

    # -- robots ---------------------------------------------------------------------------

    def register(self, robot_id: str, plan_id_hint: str = '', resuming: bool = False,
                 speed: float = 1.0) -> Registration:
        """Give ``robot_id`` a fresh session; a re-registering robot ends its old one.

        The step the old session held (the robot restarted, or its report was refused) is
        orphaned and reconciled with the world, never handed back blindly: the robot may or may
        not have moved its block. Under dag rules a robot that joins, or a member of the
        running revision that comes back not ``resuming`` (a new process), starts a drain.
        ``speed``: the robot's nominal speed factor (a finite number > 0), for the schedules.
        """
        if not (0 < speed < float('inf')):
            return Registration(False, f'speed factor must be a finite number > 0, got {speed}')
        if not robot_id or len(robot_id) > ROBOT_ID_MAX or not robot_id.isprintable():
            return Registration(False, f'robot id must be 1..{ROBOT_ID_MAX} printable '
                                       'characters')
        if robot_id not in self._known and len(self._known) >= ROBOTS_MAX:
            return Registration(False, f'too many robots (at most {ROBOTS_MAX})')
        if plan_id_hint and self._build is not None and plan_id_hint != self._build.plan_id:
            return Registration(False, f'robot expects plan {plan_id_hint}, coordinator runs '
                                       f'{self._build.plan_id}')
        old = self._robots.get(robot_id)
        if old is not None and old.step_id is not None and self._build is not None:
            self._build.orphan(old.step_id, self._clock())
        self._robots[robot_id] = _Robot(secrets.token_hex(8), self._clock() + self.lease_seconds,
                                        speed=float(speed))
        self._known.add(robot_id)
        if self._graph is not None:
            self._graph.joined(robot_id, resuming)
        return Registration(True, '', self._robots[robot_id].session, self.plan_id,
                            self.lease_seconds)

    def _robot(self, robot_id: str, session: str, request_id: Optional[int] = None):
        """The robot's record, or an Ack saying why the request is refused."""
        robot = self._robots.get(robot_id)
        if robot is None:
            return Ack(False, f'unknown robot {robot_id!r} (register first)')
        if not robot.session or session != robot.session:
            return Ack(False, f'wrong session for robot {robot_id!r} (register again)')
        if robot.expires < self._clock():
            return Ack(False, f'lease of robot {robot_id!r} expired (register again)')
        if request_id is not None and request_id <= robot.last_request:
            return Ack(False, f'request {request_id} is a duplicate or out of order '
                              f'(last was {robot.last_request})')
        if request_id is not None and request_id > robot.last_request + REQUEST_GAP_MAX:
            return Ack(False, f'request {request_id} is too far ahead of the last '
                              f'({robot.last_request})')
        return robot

    def _renew(self, robot: _Robot, request_id: Optional[int] = None) -> None:
        robot.expires = self._clock() + self.lease_seconds
        robot.heard = True
        if request_id is not None:
            robot.last_request = request_id

    def heartbeat(self, robot_id: str, session: str) -> Ack:
        """Renew the robot's lease."""
        robot = self._robot(robot_id, session)
        if isinstance(robot, Ack):
            return robot
        self._renew(robot)
        return Ack(True)

    def extend_leases(self, seconds: float) -> None:
        """Push every lease ``seconds`` later: the coordinator could not hear robots that long."""
        for robot in self._robots.values():
            robot.expires += seconds

    def robots_registered(self) -> int:
        """Distinct robot ids ever registered."""
        return len(self._known)

    def robots_active(self) -> int:
        """Robots whose lease has not lapsed."""
        now = self._clock()
        return sum(1 for r in self._robots.values() if r.expires >= now)

    # -- steps ----------------------------------------------------------------------------

    def must_wait(self, robot_id: str) -> bool:
        """True when a claim by this robot would now be answered ``wait`` (nothing ready).

        Lets a caller hold a claim until a report changes that, without spending its id.
        """
        robot = self._robots.get(robot_id)
        build = self._build
        return (robot is not None and robot.step_id is None and build is not None
                and not build.finished and not build.has_ready)

    def claim(self, robot_id: str, session: str, request_id: int) -> Assignment:
        """Hand the robot its next step if the rules allow one now.

        A robot that already holds a step gets the same step again (its previous answer may
        have been lost). Status ``wait`` means: ask again after the next report.
        """
        robot = self._robot(robot_id, session, request_id)
        if isinstance(robot, Ack):
            return Assignment(False, robot.reason, ClaimStatus.WAIT, self.plan_id)
        build = self._build
        self._renew(robot, request_id)
        if build is None:
            return Assignment(True, self._refusal or 'no plan yet', ClaimStatus.NO_PLAN)
        if robot.step_id is not None:
            return self._assigned(robot.step_id, 'already holds this step')
        if build.finished:
            return Assignment(True, 'every step is done', ClaimStatus.FINISHED, build.plan_id)
        if self._graph is not None:
            return Assignment(True, 'dag rules: robots run their part of the schedule '
                                    'revision, nothing is claimed', ClaimStatus.WAIT,
                              build.plan_id)
        sid = build.claim(robot_id)
        if sid is None:
            return Assignment(True, build.wait_reason(), ClaimStatus.WAIT, build.plan_id)
        robot.step_id = sid
        if self._journal is not None:
            self._journal.record_claim(sid, robot_id)
        return self._assigned(sid, '')

    def _assigned(self, sid: int, reason: str) -> Assignment:
        build = self._build
        return Assignment(True, reason, ClaimStatus.ASSIGNED, build.plan_id, build.step(sid),
                          build.batch_of(sid))

    def report(self, robot_id: str, session: str, request_id: int, step_id: int, done: bool,
               plan_id_hint: str = '', final: bool = True) -> Ack:
        """Record the outcome of the robot's claimed step: done, or failed (back to the pool).

        With a world record, the world decides (:meth:`_world_verdict`). A done report the world
        does not confirm is refused; when ``final`` the robot also loses the step, which is
        orphaned and settled by the world's record (a robot cannot hold a step by claiming it
        did it); a caller that may wait for a fresher record asks first with ``final`` false.
        """
        robot = self._robot(robot_id, session, request_id)
        if isinstance(robot, Ack):
            return robot
        build = self._build
        if build is None:
            return Ack(False, 'no plan loaded')
        if plan_id_hint and plan_id_hint != build.plan_id:
            return Ack(False, f'report is for plan {plan_id_hint}, coordinator runs '
                              f'{build.plan_id}')
        if not build.has_step(step_id):
            return Ack(False, f'step {step_id} is not in the plan (0..{build.steps_total - 1})')
        if build.state(step_id) == StepState.DONE:
            return Ack(False, f'step {step_id} is already done (duplicate or late report)')
        if robot.step_id != step_id:
            if build.is_orphan(step_id):
                return Ack(False, f'step {step_id} lost its robot and awaits reconciliation')
            owner = build.owner(step_id)
            who = f'robot {owner!r}' if owner else 'nobody'
            return Ack(False, f'step {step_id} is claimed by {who}, not by {robot_id!r}')
        if self._world is not None:
            verdict = self._world_verdict(robot_id, step_id, done)
            if isinstance(verdict, Ack):
                if final:
                    self._renew(robot, request_id)
                    robot.step_id = None
                    build.orphan(step_id, self._clock())
                return verdict
            done = verdict
        self._renew(robot, request_id)
        robot.step_id = None
        if done:
            build.mark_done(step_id)
            self._record_done(step_id)
        else:
            self._record_release(step_id)
            build.release(step_id)
        return Ack(True)

    def _record_done(self, sid: int) -> None:
        """Journal a step done, and the build finished when it is."""
        if self._journal is not None:
            self._journal.record_done(sid)
            if self._build.finished:
                self._journal.mark_finished()
        if self._graph is not None and self._build.finished:
            self._graph.finished()

    def _record_release(self, sid: int) -> None:
        if self._journal is not None:
            self._journal.record_release(sid)

    # -- the world's record ---------------------------------------------------------------

    def _world_now(self) -> Optional[WorldRecord]:
        """The world's record now (None: no world source given, or it knows nothing yet)."""
        return self._world() if self._world is not None else None

    def _world_verdict(self, robot_id: str, step_id: int, done: bool) -> Ack | bool:
        """Whether the world shows the step done (True / False), or an Ack refusing the report:
        a done report the world does not show (yet), or whose block another robot moved."""
        record = self._world()
        if record is None or record.plan_id != self._build.plan_id:
            if not done:
                return False
            return Ack(False, f'the world does not hold plan {self._build.plan_id} (yet): '
                              f'step {step_id} unconfirmed', unconfirmed=True)
        mover = record.done_by.get(step_id)
        if mover is None:
            if not done:
                return False
            return Ack(False, f'the world has no record of step {step_id} done', unconfirmed=True)
        if done and mover != robot_id:
            return Ack(False, f'the world records step {step_id} done by {mover!r}, '
                              f'not by {robot_id!r}')
        return True

    def sync_with_world(self) -> list[str]:
        """Bring the books in line with the world's record; what was repaired, for the log.

        A step the world shows done but the books do not (its report was lost or refused, the
        journal lost it, nobody holds it) becomes done, unless a live robot holds it (its report
        is on the way). A step the books count done that the world does not show (the world
        lost it) means the books cannot be trusted: the build is rebuilt from the world's
        record. O(steps).
        """
        build = self._build
        record = self._world_now() if build is not None else None
        if record is None or record.plan_id != build.plan_id:
            return []
        done = {sid for sid in record.done_by if build.has_step(sid)}
        lost = [sid for sid in range(build.steps_total)
                if build.state(sid) == StepState.DONE and sid not in done]
        if lost:
            self._rebuild(done)
            return [f'the world does not show steps {lost[:5]}{"..." if len(lost) > 5 else ""} '
                    f'done: books rebuilt from the world ({len(done)} steps done)']
        held = {r.step_id for r in self._robots.values() if r.step_id is not None}
        found = sorted(sid for sid in done
                       if build.state(sid) != StepState.DONE and sid not in held)
        for sid in found:
            build.settle(sid, True)
            self._record_done(sid)
        if self._graph is not None:  # the way steps get done under dag rules: nothing to say
            return []
        return [f'the world shows step {sid} done by {record.done_by[sid]!r}: counted done'
                for sid in found]

    def _rebuild(self, done: set[int]) -> None:
        """A fresh build of the same plan with exactly ``done`` done; robots hold nothing."""
        old = self._build
        self._build = Build(old.plan, old.planned_robots, old.rules, self._clock, self._fleet)
        for robot in self._robots.values():
            robot.step_id = None
        for sid in sorted(done):
            self._build.mark_done(sid)
        if self._journal is not None:
            self._journal.start(old.plan_id, old.steps_total)
            for sid in sorted(done):
                self._journal.record_done(sid)
            if self._build.finished:
                self._journal.mark_finished()
        if self._graph is not None and self._build.finished:
            self._graph.finished()

    # -- revisions (dag rules) ------------------------------------------------------------

    def live_robots(self) -> tuple[str, ...]:
        """Robots holding a lease that were heard from since they registered (a robot whose
        registration answer was lost has no session and would hold up its revision), sorted:
        the slot order of a new revision."""
        now = self._clock()
        return tuple(sorted(rid for rid, r in self._robots.items()
                            if r.expires >= now and r.heard))

    def strays(self) -> list[str]:
        """Robots the world shows on the grid (or carrying) that hold no lease: bodies left by
        robots that are gone, which the caller takes off the world before a revision is cut.

        None before the robots had a lease's time to register, counted from the first that
        did: a restarted coordinator knows none of the robots still at work, and taking their
        bodies off would refuse the rest of the step each is in."""
        record = self._world_now()
        if (record is None or self._graph is None or self._graph.phase == Phase.RUNNING
                or self._graph.gathered_for() < self.lease_seconds):
            return []
        now = self._clock()
        leased = {rid for rid, r in self._robots.items() if r.expires >= now}
        return sorted(record.busy - leased)

    def revision_job(self) -> Optional[RevisionJob]:
        """The inputs of the next revision when one is due (:meth:`GraphRun.cut_due`) and the
        world's record is settled: of this plan, at least as fresh as every robot's last
        counted action, with no robot on the grid or carrying a block. The caller schedules it
        (:func:`~termes_ros.planning.reschedule.schedule_rest`, off its thread) and hands the
        result to :meth:`adopt_revision` or :meth:`revision_stuck`."""
        graph, build = self._graph, self._build
        if graph is None or build is None or build.finished:
            return None
        live = self.live_robots()
        if not graph.cut_due(live):
            return None
        record = self._world_now()
        if (record is None or record.plan_id != build.plan_id or record.heights is None
                or record.actions < graph.world_mark or record.busy):
            return None
        graph.cutting()
        done = frozenset(sid for sid in record.done_by if build.has_step(sid))
        return RevisionJob(build.plan, done, record.heights, live,
                           tuple(self._robots[rid].speed for rid in live))

    def adopt_revision(self, robots: tuple[str, ...], parts: RobotParts) -> Revision:
        """The next revision, as :meth:`revision_job` asked: ``robots[slot]`` runs
        ``parts.parts[slot]``."""
        self._build.begin()
        return self._graph.adopt(robots, parts)

    def revision_stuck(self, reason: str) -> Revision:
        """No revision could be cut (``reason``, one line)."""
        return self._graph.stuck(reason)

    def counted(self, robot_id: str, epoch: str, number: int, stopped: bool, stranded: bool,
                world_actions: int) -> bool:
        """A robot's published count (:meth:`GraphRun.counted`); whether it is newly stranded
        on the grid (the caller takes its body off the world)."""
        if self._graph is None:
            return False
        return self._graph.counted(robot_id, epoch, number, stopped, stranded, world_actions)

    # -- leases ---------------------------------------------------------------------------

    def expire_leases(self, heights: HeightsFn, heights_as_of: Optional[float] = None
                      ) -> list[str]:
        """Drop robots whose lease lapsed and reconcile every orphaned step with the world.

        ``heights()`` returns the world's current padded height matrix, or None when unknown.
        ``heights_as_of`` (on this object's clock) is when those heights were true; a step
        orphaned later than that is kept for a later call, so a block moved just before the
        orphaning is not missed (None: the heights are current); an orphan dated in the future
        waits until then. Returns the dropped robots.
        """
        now = self._clock()
        dropped = sorted(rid for rid, r in self._robots.items() if r.expires < now)
        build = self._build
        for rid in dropped:
            robot = self._robots.pop(rid)
            if robot.step_id is not None and build is not None:
                build.orphan(robot.step_id, robot.expires)
            if self._graph is not None:
                self._graph.gone(rid)
        if build is not None:
            due = build.orphans_due(now if heights_as_of is None else heights_as_of)
            settle = self._settler(heights) if due else None
            if settle is not None:
                for sid in due:
                    if settle(sid) == StepState.DONE:
                        self._record_done(sid)
                    else:
                        self._record_release(sid)
        return dropped

    def _settler(self, heights: HeightsFn) -> Optional[Callable[[int], StepState]]:
        """How to settle an orphan now: by the world's record of steps when the coordinator
        has it, else by the world's heights; None when neither is known."""
        build = self._build
        if self._world is not None:
            record = self._world()
            if record is None or record.plan_id != build.plan_id:
                return None
            return lambda sid: build.settle(sid, sid in record.done_by)
        world = heights()
        return None if world is None else (lambda sid: build.reconcile(sid, world))

    # -- progress -------------------------------------------------------------------------

    def progress(self) -> Progress:
        """Current figures; ETA from the mean rate since the first claim (-1 when unknown)."""
        build = self._build
        active = self.robots_active()
        if build is None:
            state = BuildState.REFUSED_PLAN if self._refusal else BuildState.WAITING_FOR_PLAN
            return Progress(state, self._refusal, '', '', 0, 0, 0, 0, 0, 0, 0, active, 0,
                            0.0, -1.0)
        counts = build.counts()
        elapsed = counts.elapsed_seconds
        if counts.done == counts.total:
            eta = 0.0
        elif counts.done and elapsed > 0:
            eta = (counts.total - counts.done) * elapsed / counts.done
        else:
            eta = -1.0
        if build.finished:
            state = BuildState.FINISHED
        else:
            state = BuildState.REFUSED_PLAN if self._refusal else BuildState.BUILDING
        graph = self._graph
        detail = self._refusal or (graph.detail if graph is not None else '')
        return Progress(state, detail, build.plan_id, build.rules, counts.current_batch,
                        counts.batches_total, counts.done, counts.in_progress, counts.total,
                        counts.placed, counts.removed, active, counts.reclaimed, elapsed, eta,
                        bodies=build.rules == DAG,
                        revisions=graph.number + 1 if graph is not None else 0)
