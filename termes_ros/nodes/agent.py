"""The ``agent`` node: one robot, in its own namespace, working the build (fleet.agent.Agent).

Parameters: ``robot_id`` (default: the namespace without '/', else ``robot1``), ``driver``
(``simulated``; see docs/nodes.md for real hardware), ``move_seconds`` / ``pickup_seconds`` /
``drop_seconds`` (simulated driver, zero allowed; divided by ``speed_factor``),
``pause_probability`` / ``pause_seconds`` / ``pace_seed`` (random pauses before actions),
``claim_wait``, ``service_timeout``, ``state_rate``. Publishes ``<namespace>/state``
(RobotState; on every change and at ``state_rate`` Hz; RELIABLE + TRANSIENT_LOCAL, deep history,
so observers miss nothing). Under dag rules it follows ``/termes/schedule`` (ScheduleRevision)
and ``/termes/action_counts`` (ActionCount, which it publishes after every action), with the
plans of ``/termes/plan`` and the world's heights and robots of ``/termes/world/state``
(:mod:`termes_ros.fleet.graph_robot`).
While the coordinator's services cannot be found it says so in its log every 5 s; it logs each
service it starts to wait for (and finding it after that), and each new reason the coordinator
gives it to wait for a step.

Concurrency: the work loop runs in a worker thread and calls the coordinator's and the world's
services, blocking until the answer comes; it is no executor callback, so it cannot block one.
Every wait of the worker (for a service, an answer, a pause) ends within 0.1 s of shutdown
(destroy_node, or a signal that shut the context down), and the loop ends quietly. The
executor (one thread) serves the clients' responses, the state timer and the heartbeat timer;
the heartbeat is a coroutine awaiting its own client in its own callback group, so it never
waits on a group it holds.
"""

from __future__ import annotations

from collections import deque
import os
import secrets
import threading
import time
from typing import Any, Callable, NoReturn, Optional

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from termes_msgs.msg import (ActionCount, Plan as PlanMsg, RobotState, ScheduleRevision,
                             WorldState)
from termes_msgs.srv import (ClaimStep, ExecuteStep, Heartbeat, RegisterRobot, ReportStep,
                             WorldAction)

from termes_ros.fleet.agent import Agent, AgentState, GraphLink
from termes_ros.fleet.coordinator import Ack, Assignment, Registration
from termes_ros.fleet.deployment import UNREACHABLE_LOG_SECONDS, unreachable_message
from termes_ros.fleet.driver import (LEAVE, MOVE, NO_ANSWER, Pace, PICK_UP, RobotDriver,
                                     SimulatedDriver, StepOutcome)
from termes_ros.fleet.graph_robot import Board, Count, WorldView
from termes_ros.fleet.status import RobotMode
from termes_ros.fleet.world import Outcome
from termes_ros.nodes import common
from termes_ros.nodes.convert import (assignment_of, cell_msg, cell_of, count_msg, count_of,
                                      duration_msg, matrix_of, revision_of, robot_state_msg,
                                      seconds_of, step_msg, verified_plan_of)
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Cell, Plan, Step

_ACTIONS = {MOVE: WorldAction.Request.ACTION_MOVE, LEAVE: WorldAction.Request.ACTION_LEAVE,
            PICK_UP: WorldAction.Request.ACTION_PICK_UP}


REGISTER_TIMEOUT_SECONDS = 1.0
"""How long a registration waits for its answer before it is sent again: an answer lost on a
lossy link is repaired only seconds later, and a robot that registers late joins the build late
(asking again is harmless: the newest session counts)."""
BEATS_IN_FLIGHT = 5
"""Heartbeats an agent keeps waiting for an answer at once (one is sent per second)."""
STOP_POLL_SECONDS = 0.1
"""How often a wait of the worker thread looks whether the node is stopping."""
WORLD_ATTEMPTS = 3
"""How often one world request is sent before the robot takes it as unanswered."""


def first_request_id() -> int:
    """Where this process's world request ids start: random, so that a restarted agent never
    repeats a request of its previous life that the world still keeps an answer to."""
    return secrets.randbits(48)


class _Stopping(Exception):
    """The node is shutting down: the work loop ends where it is."""


class _StopFlag:
    """Set by :meth:`set` (the node is destroyed) or by the end of ``context`` (a signal shut
    it down); the worker's waits end within :data:`STOP_POLL_SECONDS` of either."""

    def __init__(self, context: Any) -> None:
        self._event = threading.Event()
        self._context = context

    def set(self) -> None:
        """Stop the worker."""
        self._event.set()

    def is_set(self) -> bool:
        """Whether the worker must stop."""
        return self._event.is_set() or not self._context.ok()

    def wait(self, seconds: float, done: Optional[threading.Event] = None) -> bool:
        """Wait ``seconds`` or until ``done`` is set; whether it is. _Stopping as soon as the
        flag is set."""
        deadline = time.monotonic() + seconds
        while not (done is not None and done.is_set()):
            if self.is_set():
                raise _Stopping()
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            (done or self._event).wait(min(left, STOP_POLL_SECONDS))
        return True

    def sleep(self, seconds: float) -> None:
        """time.sleep that ends with _Stopping when the flag is set."""
        self.wait(seconds)


class _Services:
    """Service calls from the worker thread: None when no answer in time, _Stopping when the
    node stops meanwhile. A wait for a service is logged once, when it begins."""

    def __init__(self, node: Node, timeout: float, stop: _StopFlag) -> None:
        group = MutuallyExclusiveCallbackGroup()
        self._timeout = timeout
        self._stop = stop
        self._logger = node.get_logger()
        self._waiting_for = ''
        self._waiting: Optional[tuple[Any, threading.Event]] = None
        """The client the worker waits on for an answer, and the event that ends the wait."""
        self.register = node.create_client(RegisterRobot, common.REGISTER_SERVICE,
                                           callback_group=group)
        self.claim = node.create_client(ClaimStep, common.CLAIM_SERVICE, callback_group=group)
        self.report = node.create_client(ReportStep, common.REPORT_SERVICE, callback_group=group)
        self.world_step = node.create_client(ExecuteStep, common.WORLD_STEP_SERVICE,
                                             callback_group=group)
        self.world = node.create_client(WorldAction, common.WORLD_ACTION_SERVICE,
                                        callback_group=group)

    def _wait_for_service(self, client) -> bool:
        """Whether ``client``'s service is found within the timeout (found again, after a wait
        was logged: logged too)."""
        deadline = time.monotonic() + self._timeout
        while not client.service_is_ready():
            if self._waiting_for != client.srv_name:
                self._waiting_for = client.srv_name
                self._logger.info(f'waiting for the service {client.srv_name}')
            if time.monotonic() >= deadline:
                return False
            self._stop.sleep(STOP_POLL_SECONDS)
        if self._waiting_for == client.srv_name:
            self._waiting_for = ''
            self._logger.info(f'found the service {client.srv_name}')
        return True

    def call_world(self, client, request):
        """The world's answer to ``request``, asked up to :data:`WORLD_ATTEMPTS` times (the
        world answers a repeat from its record of answers, so nothing is done twice), else
        None: an overloaded world or a lost answer does not end the robot's part at once."""
        for _ in range(WORLD_ATTEMPTS):
            answer = self.call(client, request)
            if answer is not None:
                return answer
        return None

    def call(self, client, request, extra_wait: float = 0.0, timeout: Optional[float] = None):
        """The answer to ``request`` within the service timeout (or ``timeout``) plus
        ``extra_wait`` seconds, else None (at once when :meth:`abandon` gave it up)."""
        if not self._wait_for_service(client):
            return None
        answered = threading.Event()
        self._waiting = (client, answered)
        future = client.call_async(request)
        future.add_done_callback(lambda _: answered.set())
        try:
            self._stop.wait((self._timeout if timeout is None else timeout) + extra_wait,
                            answered)
        finally:
            self._waiting = None
            if not future.done():
                client.remove_pending_request(future)
        return future.result()

    def abandon(self, *clients) -> None:
        """Give up the worker's call if it waits on one of ``clients`` (from any thread): the
        server that would answer it is gone, so waiting out the service timeout only holds the
        robot back from the one that is there now."""
        waiting = self._waiting
        if waiting is not None and waiting[0] in clients:
            waiting[1].set()


class RosCoordinatorLink:
    """CoordinatorLink over the coordinator node's services."""

    def __init__(self, services: _Services, robot_id: str) -> None:
        self._services = services
        self._robot_id = robot_id

    def register(self, plan_id: str, resuming: bool, speed: float) -> Optional[Registration]:
        """Join through the RegisterRobot service."""
        services = self._services
        answer = services.call(services.register, RegisterRobot.Request(
            robot_id=self._robot_id, plan_id=plan_id, resuming=resuming, speed_factor=speed),
            timeout=REGISTER_TIMEOUT_SECONDS)
        if answer is None:
            return None
        return Registration(answer.accepted, answer.reason, answer.session, answer.plan_id,
                            seconds_of(answer.lease))

    def claim(self, session: str, request_id: int, wait_seconds: float
              ) -> Optional[Assignment]:
        """Ask the ClaimStep service for the next step."""
        services = self._services
        answer = services.call(services.claim, ClaimStep.Request(
            robot_id=self._robot_id, session=session, request_id=request_id,
            max_wait=duration_msg(wait_seconds)), extra_wait=wait_seconds)
        return None if answer is None else assignment_of(answer.assignment)

    def report(self, session: str, request_id: int, plan_id: str, step_id: int, done: bool,
               detail: str) -> Optional[Ack]:
        """Report the outcome through the ReportStep service."""
        outcome = ReportStep.Request.OUTCOME_DONE if done else ReportStep.Request.OUTCOME_FAILED
        services = self._services
        answer = services.call(services.report, ReportStep.Request(
            robot_id=self._robot_id, session=session, request_id=request_id, plan_id=plan_id,
            step_id=step_id, outcome=outcome, detail=detail))
        return None if answer is None else Ack(answer.accepted, answer.reason)

    def report_and_claim(self, session: str, request_id: int, plan_id: str, step_id: int,
                         claim_request_id: int, wait_seconds: float
                         ) -> Optional[tuple[Ack, Optional[Assignment]]]:
        """Report the step done and claim the next one in one ReportStep call."""
        services = self._services
        answer = services.call(services.report, ReportStep.Request(
            robot_id=self._robot_id, session=session, request_id=request_id, plan_id=plan_id,
            step_id=step_id, outcome=ReportStep.Request.OUTCOME_DONE, claim_next=True,
            claim_request_id=claim_request_id, max_wait=duration_msg(wait_seconds)),
            extra_wait=wait_seconds)
        if answer is None:
            return None
        assignment = assignment_of(answer.next_assignment) if answer.accepted else None
        return Ack(answer.accepted, answer.reason), assignment


def _outcome_of(answer) -> Outcome:
    """The robot's whereabouts in a WorldAction or ExecuteStep answer."""
    return Outcome(answer.accepted, answer.reason,
                   cell_of(answer.position) if answer.on_grid else None, answer.height,
                   answer.carrying_block, answer.world_actions)


class RosWorldLink:
    """WorldLink over the world node's action service; block actions name the plan
    ``plan_of()`` returns (the one the robot registered for) and their step."""

    def __init__(self, services: _Services, robot_id: str, plan_of: Callable[[], str]) -> None:
        self._services = services
        self._robot_id = robot_id
        self._plan_of = plan_of
        self._last_request = first_request_id()

    def __call__(self, action: str, cell: Optional[Cell] = None, reservoir: bool = False,
                 step_id: Optional[int] = None, seconds: float = 0.0) -> Outcome:
        self._last_request += 1
        request = WorldAction.Request(robot_id=self._robot_id, request_id=self._last_request,
                                      action=_ACTIONS.get(action,
                                                          WorldAction.Request.ACTION_DROP),
                                      reservoir=reservoir, duration=duration_msg(seconds),
                                      plan_id=self._plan_of(),
                                      step_id=(WorldAction.Request.NO_STEP if step_id is None
                                               else step_id))
        if cell is not None:
            request.cell = cell_msg(cell)
        answer = self._services.call_world(self._services.world, request)
        if answer is None:
            return Outcome(False, NO_ANSWER, None, 0, False)
        return _outcome_of(answer)


class RosWorldStep:
    """A whole zero-time step in one request to the world node (see ExecuteStep.srv)."""

    def __init__(self, services: _Services, robot_id: str, plan_of: Callable[[], str]) -> None:
        self._services = services
        self._robot_id = robot_id
        self._plan_of = plan_of
        self._last_request = first_request_id()

    def __call__(self, step: Step) -> StepOutcome:
        self._last_request += 1
        answer = self._services.call_world(self._services.world_step, ExecuteStep.Request(
            robot_id=self._robot_id, request_id=self._last_request, plan_id=self._plan_of(),
            step=step_msg(step)))
        if answer is None:
            return StepOutcome(NO_ANSWER, False, Outcome(False, NO_ANSWER, None, 0, False))
        return StepOutcome(answer.reason if not answer.accepted else None, answer.block_moved,
                           _outcome_of(answer))


def simulated_driver(node: Node, services: _Services) -> RobotDriver:
    """The default driver: actions take the configured time and the world node performs them
    (one request per action; TermesInputError for a bad pace parameter)."""
    pace = Pace(
        common.declare(node, 'move_seconds', 0.0, 'simulated time per move at speed 1, s'),
        common.declare(node, 'pickup_seconds', 0.0, 'simulated time per pickup at speed 1, s'),
        common.declare(node, 'drop_seconds', 0.0, 'simulated time per drop at speed 1, s'),
        common.declare(node, 'speed_factor', 1.0, "this robot's speed: times are divided by it"),
        common.declare(node, 'pause_probability', 0.0, 'chance of a pause before an action'),
        common.declare(node, 'pause_seconds', 0.0, 'length of a random pause, s'),
        common.declare(node, 'pace_seed', 0, 'seed of the random pauses'))
    robot_id = node.robot_id

    def plan_of() -> str:
        return node.agent.state.plan_id
    return SimulatedDriver(RosWorldLink(services, robot_id, plan_of), pace,
                           sleep=node.stopping.sleep,
                           world_step=RosWorldStep(services, robot_id, plan_of))


DRIVERS: dict[str, Callable[[Node, _Services], RobotDriver]] = {'simulated': simulated_driver}
"""Driver factories by ``driver`` parameter value; add yours here (docs/nodes.md)."""


class AgentNode(Node):
    """One robot's agent; the work loop starts in a worker thread once the node is up."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('agent', **kwargs)
        default_id = self.get_namespace().strip('/').replace('/', '_') or 'robot1'
        self.robot_id = common.declare(self, 'robot_id', default_id, 'id of this robot')
        driver = common.declare(self, 'driver', 'simulated',
                                f'robot driver: {", ".join(sorted(DRIVERS))}')
        claim_wait = common.declare(self, 'claim_wait', 1.0,
                                    'longest time the coordinator may hold a claim, s')
        timeout = common.declare(self, 'service_timeout', 5.0, 'service answer timeout, s')
        rate = common.Tunables(self).declare(
            'state_rate', 1.0, 'steady state publishing rate, Hz',
            lambda rate: common.set_rate(self._state_timer, rate))
        if driver not in DRIVERS:
            raise TermesInputError(f'unknown driver {driver!r} (available: '
                                   f'{", ".join(sorted(DRIVERS))})')
        self.stopping = _StopFlag(self.context)
        services = _Services(self, timeout, self.stopping)
        self._calls = services
        self._sim_services = services if driver == 'simulated' else None
        self._state_pub = self.create_publisher(RobotState, common.ROBOT_STATE_TOPIC,
                                                common.latched(common.ROBOT_STATE_DEPTH))
        self._lock = threading.Lock()
        self._board = Board()
        self._plans: dict[str, Plan] = {}
        self._early_revision: Optional[ScheduleRevision] = None
        self._world_msg: Optional[WorldState] = None
        self._world_sequence = 0
        self._viewed: tuple[Optional[WorldState], Optional[WorldView]] = (None, None)
        self._count_pub = self.create_publisher(ActionCount, common.ACTION_COUNTS_TOPIC,
                                                common.latched(1))
        graph = GraphLink(self.robot_id, self._board, self._publish_count, self._world_view,
                          self._plans.get)
        self.agent = Agent(RosCoordinatorLink(services, self.robot_id),
                           DRIVERS[driver](self, services), self._on_change,
                           claim_wait=claim_wait, sleep=self.stopping.sleep, graph=graph)
        self.create_subscription(PlanMsg, common.PLAN_TOPIC, self._on_plan, common.latched(8))
        self.create_subscription(ScheduleRevision, common.SCHEDULE_TOPIC, self._on_revision,
                                 common.latched(10))
        self.create_subscription(ActionCount, common.ACTION_COUNTS_TOPIC, self._on_count,
                                 common.latched(common.COUNTS_DEPTH))
        self.create_subscription(WorldState, common.WORLD_STATE_TOPIC, self._on_world,
                                 common.latched(1))
        self._wait_logged = ''
        self._heartbeat = self.create_client(Heartbeat, common.HEARTBEAT_SERVICE,
                                             qos_profile=common.heartbeats(),
                                             callback_group=MutuallyExclusiveCallbackGroup())
        self._state_timer = self.create_timer(1.0 / rate,
                                              lambda: self._publish(self.agent.state))
        self._beats: deque = deque()
        self.create_timer(1.0, self._beat, callback_group=MutuallyExclusiveCallbackGroup())
        self._worker = threading.Thread(target=self._work, name=f'{self.robot_id}-work',
                                        daemon=True)
        self._worker.start()
        self._coordinator_seen = time.monotonic()
        self.create_timer(UNREACHABLE_LOG_SECONDS, self._check_coordinator)

    # -- what the robot hears (dag rules) ----------------------------------------------

    def _on_plan(self, msg: PlanMsg) -> None:
        """Keep the plans heard (a revision names its plan by id); a bad one is ignored."""
        if msg.plan_id in self._plans:
            return
        try:
            plan = verified_plan_of(msg)
        except TermesInputError as exc:
            self.get_logger().warn(f'plan {msg.plan_id} ignored: {exc}')
            return
        self._plans[msg.plan_id] = plan
        waiting, self._early_revision = self._early_revision, None
        if waiting is not None:
            self._on_revision(waiting)

    def _on_revision(self, msg: ScheduleRevision) -> None:
        plan = self._plans.get(msg.plan_id)
        if plan is None and msg.parts:  # its plan has not arrived yet: read it then
            self._early_revision = msg
            return
        try:
            revision = revision_of(msg, len(plan.steps) if plan is not None else 0)
        except TermesInputError as exc:
            self.get_logger().warn(f'schedule revision ignored: {exc}')
            return
        self._board.heard_revision(revision)

    def _on_count(self, msg: ActionCount) -> None:
        self._board.heard_count(count_of(msg))

    def _on_world(self, msg: WorldState, info: dict[str, Any]) -> None:
        """Keep the latest world state of a known plan whose grid has that plan's shape; it is
        read only when the way home needs it (:meth:`_world_view`): a world state comes after
        every step done, and reading each would cost every robot CPU at every step.

        A state that starts a new publication sequence comes from a world that restarted: a
        world request still waiting for the old world's answer is sent again at once, as it
        would be after the service timeout."""
        plan = self._plans.get(msg.plan_id)
        shape = (msg.heights.rows, msg.heights.cols)
        if (plan is not None and shape == plan.shape
                and len(msg.heights.heights) == shape[0] * shape[1]):
            sequence = info.get('publication_sequence_number') or 0
            if sequence < self._world_sequence:
                self._calls.abandon(self._calls.world, self._calls.world_step)
            self._world_sequence = sequence
            self._world_msg = msg

    def _world_view(self) -> Optional[WorldView]:
        """Heights, entries and the other robots' cells by the latest world state kept (None:
        none yet); converted once per state."""
        msg = self._world_msg
        if msg is None or msg is self._viewed[0]:
            return self._viewed[1]
        plan = self._plans.get(msg.plan_id)
        try:
            heights = np.array(matrix_of(msg.heights), dtype=np.int64)
        except TermesInputError as exc:
            self.get_logger().warn(f'world state ignored: {exc}')
            return self._viewed[1]
        occupied = frozenset(cell_of(r.cell) for r in msg.robots
                             if r.on_grid and r.robot_id != self.robot_id)
        self._viewed = (msg, WorldView(heights, frozenset(plan.entries), occupied))
        return self._viewed[1]

    def _publish_count(self, count: Count) -> None:
        """Send this robot's count (from the worker thread); heard by this robot at once."""
        self._board.heard_count(count)
        msg = count_msg(count, self.get_clock().now().to_msg())
        with self._lock:
            self._count_pub.publish(msg)

    def _check_coordinator(self) -> None:
        """Warn while the coordinator's services cannot be found (until the work loop ends):
        an agent whose DDS discovery does not reach the coordinator's host would otherwise wait
        in silence."""
        if self._heartbeat.service_is_ready() or not self._worker.is_alive():
            self._coordinator_seen = time.monotonic()
            return
        waited = time.monotonic() - self._coordinator_seen
        self.get_logger().warn(f'{self.robot_id}: {unreachable_message(waited, os.environ)}')

    def _work(self) -> None:
        """The work loop; it ends when the build does, or quietly when the node stops (a call
        that rclpy refuses because the context was shut down under it included)."""
        try:
            if self._sim_services is not None:
                self._leave_old_body()
            mode = self.agent.run(self.stopping.is_set)
            if self.stopping.is_set():  # the loop saw the stop between two actions
                mode = 'shutting down'
        except _Stopping:
            mode = 'shutting down'
        except common.SHUTDOWN_RACE:
            if not self.stopping.is_set():
                raise
            mode = 'shutting down'
        self.get_logger().info(f'{self.robot_id} stopped: {mode}')

    def _leave_old_body(self) -> None:
        """A simulated robot that (re)starts begins at the reservoir: the body an earlier run
        of this robot id left in the world (maybe on the grid, with a block) is retired first,
        before this run acts; the world counts a block it held. No body: nothing to do."""
        services = self._sim_services
        services.call_world(services.world, WorldAction.Request(
            robot_id=self.robot_id, action=WorldAction.Request.ACTION_RETIRE))

    def _beat(self) -> None:
        """Renew the lease between requests (the coordinator renews it on every request too).

        A heartbeat stays in flight for :data:`BEATS_IN_FLIGHT` beats (a lossy link repairs a
        lost packet in seconds, and any heartbeat that arrives renews the lease); the oldest
        is then dropped, so a coordinator that died holding requests cannot pile them up.
        """
        while self._beats and (self._beats[0].done() or len(self._beats) >= BEATS_IN_FLIGHT):
            oldest = self._beats.popleft()
            if not oldest.done():
                self._heartbeat.remove_pending_request(oldest)
        session = self.agent.session
        if not session or not self._heartbeat.service_is_ready():
            return
        future = self._heartbeat.call_async(Heartbeat.Request(robot_id=self.robot_id,
                                                              session=session))
        future.add_done_callback(lambda done: self._beat_answered(done, session))
        self._beats.append(future)

    def _beat_answered(self, future, session: str) -> None:
        """A refused heartbeat means the coordinator lost the session (it restarted, or the
        lease lapsed): the robot gives up any call still waiting for the coordinator's answer
        and registers again at its next chance."""
        answer = future.result() if not future.cancelled() else None
        if answer is not None and not answer.accepted and self.agent.session == session:
            self.get_logger().warn(f'{self.robot_id}: heartbeat refused ({answer.reason}); '
                                   'registering again')
            self.agent.session_lost()
            calls = self._calls
            calls.abandon(calls.register, calls.claim, calls.report)

    def _on_change(self, state: AgentState) -> None:
        """Publish a new state; a new reason to wait is logged too."""
        if state.mode == RobotMode.WAITING and state.detail != self._wait_logged:
            self._wait_logged = state.detail
            self.get_logger().info(f'{self.robot_id} waiting: {state.detail}')
        self._publish(state)

    def _publish(self, state: AgentState) -> None:
        msg = robot_state_msg(self.robot_id, state, self.get_clock().now().to_msg())
        with self._lock:
            self._state_pub.publish(msg)

    def destroy_node(self) -> None:
        """Stop the work loop before the node goes (it leaves within STOP_POLL_SECONDS unless a
        driver's own wait holds it; after 2 s the node goes anyway)."""
        self.stopping.set()
        self._worker.join(timeout=2.0)
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> NoReturn:
    """Console entry point ``agent``."""
    common.run(AgentNode, args)


if __name__ == '__main__':
    main()
