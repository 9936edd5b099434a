"""One robot's work loop: register, then claim and report steps (paper rules) or follow the
schedule's revisions (dag rules) (ROS-free).

The agent node runs :meth:`Agent.run` in a worker thread with links to the coordinator's
services; tests run whole teams in one process with links straight onto a
:class:`~termes_ros.fleet.coordinator.Coordinator` and a :class:`~termes_ros.fleet.world.World`.

Under dag rules (the coordinator publishes revisions, heard on the :class:`GraphLink`'s board)
the robot claims nothing: it runs its part of each revision it belongs to
(:class:`~termes_ros.fleet.graph_robot.Follower`) and its steps count as done when the world
shows their blocks moved.

A claimed step is executed as the paper describes it
(:func:`termes_ros.planning.actions.step_actions`), by the driver. If an action is refused the
step is reported failed (or done, when its block already moved) and the robot walks back to the
reservoir; a robot that cannot get back stops (mode ``failed``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import time
from typing import Callable, Optional, Protocol

from termes_ros.fleet.coordinator import Ack, Assignment, Coordinator, Registration
from termes_ros.fleet.driver import NO_ANSWER, RobotDriver
from termes_ros.fleet.graph_robot import Board, Count, Follower, WorldView
from termes_ros.fleet.graph_run import Phase, Revision
from termes_ros.fleet.status import ClaimStatus, RobotMode
from termes_ros.fleet.world import Outcome
from termes_ros.planning.plan import Cell, Plan, Step

REVISION_WAIT_SECONDS = 0.5
"""Longest wait for news on the board before the work loop looks around again."""


class CoordinatorLink(Protocol):
    """The coordinator's services as one robot sees them (None: no answer in time)."""

    def register(self, plan_id: str, resuming: bool, speed: float) -> Optional[Registration]:
        """Join and get a session; ``resuming``: this robot keeps its place in the schedule
        (only its session was lost); ``speed``: its nominal speed factor."""

    def claim(self, session: str, request_id: int, wait_seconds: float) -> Optional[Assignment]:
        """Ask for the next step, letting the coordinator hold the answer ``wait_seconds``."""

    def report(self, session: str, request_id: int, plan_id: str, step_id: int, done: bool,
               detail: str) -> Optional[Ack]:
        """Report the claimed step's outcome."""

    def report_and_claim(self, session: str, request_id: int, plan_id: str, step_id: int,
                         claim_request_id: int, wait_seconds: float
                         ) -> Optional[tuple[Ack, Optional[Assignment]]]:
        """Report the step done and, if that is accepted, claim the next one (one exchange)."""


@dataclass(frozen=True)
class GraphLink:
    """What a robot needs under dag rules: its id, the board it hears revisions and counts on,
    how to publish its own count, the world's latest view and the plans heard, by id."""

    robot_id: str
    board: Board
    publish: Callable[[Count], None]
    world_view: Callable[[], Optional[WorldView]]
    plan_of: Callable[[str], Optional[Plan]]


@dataclass(frozen=True)
class AgentState:
    """What the agent publishes about its robot (times in seconds since the epoch).

    ``step_id`` is the step being executed and ``batch`` its batch (numbered from 0);
    ``last_step_id`` the last step finished (None: none).
    """

    mode: RobotMode = RobotMode.STARTING
    detail: str = ''
    plan_id: str = ''
    cell: Optional[Cell] = None
    height: int = 0
    carrying: bool = False
    step_id: Optional[int] = None
    batch: int = 0
    step_started: float = 0.0
    last_step_id: Optional[int] = None
    last_step_started: float = 0.0
    last_step_finished: float = 0.0
    steps_done: int = 0


class Agent:
    """Drives one robot through the build; ``publish`` receives every new :class:`AgentState`."""

    def __init__(self, coordinator: CoordinatorLink, driver: RobotDriver,
                 publish: Callable[[AgentState], None], clock: Callable[[], float] = time.time,
                 claim_wait: float = 1.0, retry_seconds: float = 0.5,
                 sleep: Callable[[float], None] = time.sleep,
                 graph: Optional[GraphLink] = None) -> None:
        self._coordinator = coordinator
        self._driver = driver
        self._publish = publish
        self._clock = clock
        self._claim_wait_seconds = claim_wait
        self._retry_seconds = retry_seconds
        self._sleep = sleep
        self._session = ''
        self._last_request = 0
        self._next_assignment: Optional[Assignment] = None
        self._registered = False
        self._graph = graph
        self._last_run: Optional[tuple[str, int]] = None
        self._stop: Callable[[], bool] = lambda: False
        self._follower = None if graph is None else Follower(
            graph.robot_id, driver, graph.board, graph.publish, graph.world_view, self._track,
            lambda: (self.state.cell, self.state.carrying), lambda: self._stop(),
            sleep, self._step_event, self._graph_wait)
        self.state = AgentState()

    @property
    def session(self) -> str:
        """The current session token ('' when not registered)."""
        return self._session

    def session_lost(self) -> None:
        """The coordinator no longer knows this session (a refused heartbeat): register again
        at the next chance, keeping the robot's place in the schedule."""
        self._session = ''

    def _set(self, **changes) -> None:
        new = replace(self.state, **changes)
        if new != self.state:
            self.state = new
            self._publish(new)

    def _next_request(self) -> int:
        self._last_request += 1
        return self._last_request

    def run(self, should_stop: Callable[[], bool]) -> str:
        """Work until the build is finished, the robot fails, or ``should_stop()``; final mode."""
        self._stop = should_stop
        while (not should_stop()
               and self.state.mode not in (RobotMode.FINISHED, RobotMode.FAILED)):
            self.work_once()
        return self.state.mode

    def work_once(self) -> bool:
        """One round: (re)register if needed, claim, execute and report. True if a step ran."""
        if not self._session and not self._register():
            return False
        revision = self._graph.board.revision if self._graph is not None else None
        if revision is not None and revision.plan_id in ('', self.state.plan_id):
            return self._follow(revision)
        assignment, self._next_assignment = self._next_assignment, None
        if assignment is None:
            assignment = self._coordinator.claim(self._session, self._next_request(),
                                                 self._claim_wait_seconds)
        if assignment is None or not assignment.accepted:
            self._session = '' if assignment is not None else self._session
            self._set(mode=RobotMode.WAITING,
                      detail=assignment.reason if assignment else 'coordinator not answering')
            self._sleep(self._retry_seconds)
            return False
        self._follow_plan(assignment.plan_id)
        if assignment.status == ClaimStatus.FINISHED:
            self._set(mode=RobotMode.FINISHED, detail=assignment.reason)
            return False
        if assignment.status != ClaimStatus.ASSIGNED:
            self._set(mode=RobotMode.WAITING, detail=assignment.reason)
            return False
        self._execute(assignment.step, assignment.batch)
        return True

    def _follow_plan(self, plan_id: str) -> None:
        """Take up the plan the coordinator names in an answer (a robot that registered before
        the first plan, or across a reset, learns it here; it stays after the build ends)."""
        if plan_id and plan_id != self.state.plan_id:
            self._set(plan_id=plan_id)

    def _follow(self, revision: Revision) -> bool:
        """Dag rules: run this robot's part of a revision it has not run yet, or wait for news.
        True if a part ran."""
        graph = self._graph
        if revision.phase == Phase.FINISHED:
            self._set(mode=RobotMode.FINISHED, detail='every step is done')
            return False
        key = (revision.epoch, revision.number)
        plan = graph.plan_of(revision.plan_id)
        if (revision.phase == Phase.DRAINING and graph.robot_id in revision.robots
                and key != self._last_run):
            # drained before it began (the running revision was never heard): say so, or the
            # coordinator would wait for this member forever
            self._last_run = key
            graph.publish(Count(graph.robot_id, revision.epoch, revision.number, 0, True))
        if (revision.phase != Phase.RUNNING or graph.robot_id not in revision.robots
                or key == self._last_run or plan is None):
            why = {Phase.GATHERING: 'the coordinator gathers robots for the first revision',
                   Phase.DRAINING: 'robots finish their steps for a new revision',
                   Phase.STUCK: f'the build is stuck: {revision.detail}'}.get(revision.phase)
            if why is None:
                why = ('waiting for the plan' if plan is None
                       else f'not in revision {revision.number}' if key != self._last_run
                       else f'done with revision {revision.number}')
            self._set(mode=RobotMode.WAITING, detail=why)
            graph.board.wait(REVISION_WAIT_SECONDS)
            return False
        self._last_run = key
        self._set(mode=RobotMode.IDLE, detail='')
        ended = self._follower.run(plan, revision)
        if ended == 'failed':
            self._set(mode=RobotMode.FAILED, detail='could not get back to the reservoir')
        return True

    def _graph_wait(self, why: str) -> None:
        """The follower waits long for another robot (why), or the wait ended ('')."""
        self._set(mode=RobotMode.WAITING if why else RobotMode.WORKING, detail=why)

    def _step_event(self, step_id: int, started: bool) -> None:
        """The follower started or ended a step: publish it as the claim path does."""
        now = self._clock()
        if started:
            self._set(mode=RobotMode.WORKING, detail='', step_id=step_id, step_started=now)
            return
        self._set(mode=RobotMode.IDLE, step_id=None, last_step_id=step_id,
                  last_step_started=self.state.step_started, last_step_finished=now,
                  steps_done=self.state.steps_done + 1)

    def _register(self) -> bool:
        registration = self._coordinator.register(self.state.plan_id, self._registered,
                                                  self._driver.speed_factor)
        if registration is None or not registration.accepted:
            self._set(mode=RobotMode.WAITING, detail=registration.reason if registration
                      else 'coordinator not answering')
            self._sleep(self._retry_seconds)
            return False
        self._session = registration.session
        self._registered = True
        self._set(mode=RobotMode.IDLE, detail='',
                  plan_id=registration.plan_id or self.state.plan_id)
        return True

    def _execute(self, step: Step, batch: int) -> None:
        started = self._clock()
        self._set(mode=RobotMode.WORKING, detail='', step_id=step.id, batch=batch,
                  step_started=started)
        error, block_moved = self._perform(step)
        finished = self._clock()
        if error == NO_ANSWER:
            # Whether the block moved is unknown: give up the session instead of guessing, so
            # the coordinator reconciles the step with the world when this robot registers again.
            self._session = ''
            self._set(mode=RobotMode.WAITING, detail=f'step {step.id}: {error}', step_id=None)
            self._sleep(self._retry_seconds)
            return
        done = {'last_step_id': step.id, 'last_step_started': started,
                'last_step_finished': finished,
                'steps_done': self.state.steps_done + 1} if block_moved else {}
        self._set(mode=RobotMode.IDLE if not error else RobotMode.FAILED, detail=error or '',
                  step_id=None, **done)
        if error:
            self._report(step, block_moved, error)
            self._set(mode=RobotMode.IDLE if self._recover(step) else RobotMode.FAILED)
        else:
            self._report_and_claim(step)

    def _report(self, step: Step, done: bool, detail: str) -> None:
        """Report until the coordinator answers (a lost answer is retried with a new id)."""
        while True:
            ack = self._coordinator.report(self._session, self._next_request(),
                                           self.state.plan_id, step.id, done, detail)
            if ack is not None:
                if not ack.accepted:
                    self._session = ''
                    self._set(detail=f'report of step {step.id} refused: {ack.reason}')
                return
            self._sleep(self._retry_seconds)

    def _report_and_claim(self, step: Step) -> None:
        """Report a step done together with the next claim; its answer waits for work_once."""
        report_id = self._next_request()
        answer = self._coordinator.report_and_claim(self._session, report_id,
                                                    self.state.plan_id, step.id,
                                                    self._next_request(),
                                                    self._claim_wait_seconds)
        if answer is None:
            self._report(step, True, '')
            return
        ack, self._next_assignment = answer
        if not ack.accepted:
            self._session = ''
            self._set(detail=f'report of step {step.id} refused: {ack.reason}')

    def _track(self, outcome: Outcome) -> Optional[str]:
        self.state = replace(self.state, cell=outcome.cell, height=outcome.height,
                             carrying=outcome.carrying)
        return None if outcome.accepted else outcome.reason

    def _perform(self, step: Step) -> tuple[Optional[str], bool]:
        """Run the step on the driver; (first refusal or None, whether the block moved)."""
        out = self._driver.run_step(step)
        self._track(out.last)
        return out.error, out.block_moved

    def _recover(self, step: Step) -> bool:
        """After a refusal: walk back along the step's path, leave, return any block; when the
        robot is not where that walk starts (a restarted world put it elsewhere), go home by the
        world's heights instead. True if the robot is back at the reservoir, empty-handed."""
        if self._walk_back(step):
            return True
        return self._follower is not None and self._follower.go_home()

    def _walk_back(self, step: Step) -> bool:
        """Back along ``step``'s path, off the grid, any block returned; whether that worked."""
        driver = self._driver
        path = list(step.path)
        if self.state.cell is not None:
            if self.state.cell not in path:
                return False
            i = path.index(self.state.cell)
            back = path[i - 1::-1] if i else []
            if any(self._track(driver.move_to(cell)) for cell in back):
                return False
            if self._track(driver.leave()):
                return False
        return not (self.state.carrying and self._track(driver.drop(None, reservoir=True)))


class LocalCoordinatorLink:
    """A CoordinatorLink straight onto an in-process Coordinator (tests, offline runs)."""

    def __init__(self, coordinator: Coordinator, robot_id: str) -> None:
        self._coordinator = coordinator
        self._robot_id = robot_id

    def register(self, plan_id: str, resuming: bool, speed: float) -> Registration:
        """See :meth:`CoordinatorLink.register`."""
        return self._coordinator.register(self._robot_id, plan_id, resuming, speed)

    def claim(self, session: str, request_id: int, wait_seconds: float) -> Assignment:
        """See :meth:`CoordinatorLink.claim` (never holds: the caller is the only thread)."""
        return self._coordinator.claim(self._robot_id, session, request_id)

    def report(self, session: str, request_id: int, plan_id: str, step_id: int, done: bool,
               detail: str) -> Ack:
        """See :meth:`CoordinatorLink.report`."""
        return self._coordinator.report(self._robot_id, session, request_id, step_id, done,
                                        plan_id)

    def report_and_claim(self, session: str, request_id: int, plan_id: str, step_id: int,
                         claim_request_id: int, wait_seconds: float
                         ) -> tuple[Ack, Optional[Assignment]]:
        """See :meth:`CoordinatorLink.report_and_claim`."""
        ack = self.report(session, request_id, plan_id, step_id, True, '')
        if not ack.accepted:
            return ack, None
        return ack, self.claim(session, claim_request_id, wait_seconds)
