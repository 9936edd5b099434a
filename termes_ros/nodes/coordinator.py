"""The ``coordinator`` node: a thin rclpy shell over :class:`fleet.coordinator.Coordinator`.

Services (under ``/termes/coordinator/``): ``register`` (RegisterRobot), ``heartbeat``
(Heartbeat), ``claim`` (ClaimStep), ``report`` (ReportStep), ``reset`` (ResetBuild).
Subscribes to ``/termes/plan`` (latched) and ``/termes/world/state``: the world's record of
which robot moved which step's block is the ground truth; a done report is accepted only once
the world shows it (the report is held up to ``confirm_wait`` seconds for a fresh world state),
and the books are kept in line with that record (steps the world shows done are done). With a
``journal`` the coordinator keeps the plan too: restarted, it resumes that build without a
planner, and publishes the plan itself (latched) for a world that lost it. ``reset`` needs the
admin token (``admin_token_file``, else the ``TERMES_ADMIN_TOKEN`` environment variable; with
neither, resets are refused). Publishes ``/termes/progress`` (PlanProgress) on change (at
most ``progress_max_rate`` Hz) and at ``progress_rate`` Hz, and ``/termes/batches``
(BatchPlan: every batch it enforces in one message, latched) when a plan is loaded, on every
re-cut for the live fleet and after a reset. Under dag rules robots claim nothing: the
coordinator publishes ``/termes/schedule`` (ScheduleRevision, latched) on every change, hears
the robots' ``/termes/action_counts`` (ActionCount) and cuts each new revision (after
``gather_seconds`` or a full team, a join, a lapsed lease) in a worker thread from the world's
state (:mod:`termes_ros.fleet.graph_run`). Publishes ``/diagnostics`` (DiagnosticArray) at
``diagnostics_rate`` Hz: leases, refused requests, executor lag, journal
(:mod:`termes_ros.fleet.health` says what each level means).

Concurrency: one SingleThreadedExecutor, every callback in one Reentrant group. A claim that
finds nothing ready is a coroutine that waits (up to ``max_claim_wait`` seconds) for a report to
change that, so robots do not poll; since all callbacks run on one thread and interleave only at
that await, the Coordinator needs no lock, and no callback waits on another that cannot run.
"""

from __future__ import annotations

from concurrent.futures import Future as ThreadFuture, ThreadPoolExecutor
import os
from pathlib import Path
import secrets
import time
from typing import Any, NoReturn, Optional

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from diagnostic_msgs.msg import DiagnosticArray
from termes_msgs.msg import (ActionCount, BatchPlan, Plan as PlanMsg, PlanProgress,
                             ScheduleRevision, WorldState)
from termes_msgs.srv import (ClaimStep, Heartbeat, RegisterRobot, ReportStep, ResetBuild,
                             WorldAction)

from termes_ros.fleet.build import Build
from termes_ros.fleet.coordinator import Assignment, Coordinator, RevisionJob, WorldRecord
from termes_ros.fleet.graph_run import Phase
from termes_ros.fleet.hearing import DEAF_EXIT, Hearing
from termes_ros.fleet.health import (journal_health, Lag, lag_health, lease_health,
                                     refusal_health, Tally)
from termes_ros.fleet.journal import Journal
from termes_ros.fleet.status import BuildState, ClaimStatus
from termes_ros.nodes import common
from termes_ros.nodes.convert import (assignment_msg, batch_plan_msg,
                                      diagnostics_msg, duration_msg, matrix_of, plan_msg,
                                      progress_msg, revision_msg, rules_of, seconds_of,
                                      verified_plan_of)
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan
from termes_ros.planning.reschedule import RobotParts, schedule_rest
from termes_ros.planning.schedule import paper_batches

ADMIN_TOKEN_ENV = 'TERMES_ADMIN_TOKEN'
PLANS_HEARD = 8
"""Depth of the plan subscription: each planner's latched plan arrives, so a second one shows."""
WORLD_WAIT_SECONDS = 3.0
"""How long a coordinator with no build waits for the world's state before it takes up a plan
(it takes up the plan the world holds, when the world holds one)."""
STATE_SILENCE_SECONDS = 1.0
"""How long a world node found without a state message is taken to hold no plan."""
TICK_SECONDS = 0.1
"""Period of the housekeeping timer (leases, world sync); its lateness is the executor lag."""
REPUBLISH_SECONDS = 5.0
"""Period at which the revision in force is published again (dag rules): a revision is a large
message, and an agent that missed it under load picks it up from the next copy."""
UNHEARD_REPUBLISH_SECONDS = 0.5
"""The same period while a member of the running revision has not counted in it yet (the
message may be lost on a lossy link, and the robots cannot start without it)."""
HEARING_SECONDS = 0.5
"""Period at which the coordinator checks that it hears the world node it sees."""
WORLD_NODE = '/world'
"""The world node's fully qualified name, its diagnostics' hardware id."""


class CoordinatorNode(Node):
    """Serves a :class:`~termes_ros.fleet.coordinator.Coordinator` over ROS."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('coordinator', **kwargs)
        tunables = common.Tunables(self)
        lease = tunables.declare('lease_seconds', 3.0,
                                 'seconds a robot lease lasts without heartbeat, claim or report '
                                 '(a change applies from each lease renewal on)',
                                 self._set_lease)
        journal = common.declare(self, 'journal', '',
                                 'SQLite journal file for resuming after a restart ("": none)')
        rate = tunables.declare('progress_rate', 2.0, 'steady progress publishing rate, Hz',
                                lambda rate: common.set_rate(self._progress_timer, rate))
        self._max_rate = tunables.declare('progress_max_rate', 20.0,
                                          'highest progress publishing rate on change, Hz',
                                          lambda rate: setattr(self, '_max_rate', rate))
        self._max_wait = tunables.declare('max_claim_wait', 1.0,
                                          'longest time a claim is held waiting for a step, s',
                                          lambda wait: setattr(self, '_max_wait', wait))
        self._auto_reset = tunables.declare('reset_on_new_plan', False,
                                            'accept a different plan mid-build (drops progress)',
                                            lambda reset: setattr(self, '_auto_reset', reset))
        self._confirm_wait = tunables.declare('confirm_wait', 2.0,
                                              'longest time a done report waits for the world '
                                              'to show the step done, s',
                                              lambda wait: setattr(self, '_confirm_wait', wait))
        diagnostics_rate = tunables.declare(
            'diagnostics_rate', 1.0, '/diagnostics publishing rate, Hz',
            lambda rate: common.set_rate(self._diagnostics_timer, rate))
        token_file = common.declare(self, 'admin_token_file', '',
                                    'file holding the admin token for reset '
                                    f'(else ${ADMIN_TOKEN_ENV})')
        self._admin_token = admin_token(token_file)
        gather = common.declare(self, 'gather_seconds', 5.0,
                                'dag rules: longest wait for the planned team before the first '
                                'schedule revision, s (at most lease_seconds for a build under '
                                'way)')
        deaf = common.declare(self, 'deaf_seconds', 10.0,
                              'exit (code 3) when the world node is seen this long and none of '
                              'its /diagnostics is heard: this node is deaf, or the world '
                              'hung; a supervisor starts it again, s (0: never)')
        self._hearing = Hearing(deaf, max_gap=1.0) if deaf > 0 else None
        self._world_record: Optional[WorldRecord] = None
        self._held_plans: dict[str, tuple[PlanMsg, Plan, str]] = {}
        self._world_wait_until = time.monotonic() + WORLD_WAIT_SECONDS
        self._awaited_plan = ''
        self._world_found: Optional[float] = None
        self._world_waiters: list[Future] = []
        self.coordinator = Coordinator(lease, journal=Journal(journal) if journal else None,
                                       world=lambda: self._world_record, gather_seconds=gather)
        self._cutter = ThreadPoolExecutor(max_workers=1, thread_name_prefix='revision')
        self._cut: Optional[tuple[RevisionJob, ThreadFuture]] = None
        self._revision_key: Optional[tuple] = None
        self._revision_sent = 0.0
        self._heights: Optional[list[list[int]]] = None
        self._world_plan = ''
        self._heights_as_of = 0.0
        self._lag = Lag(TICK_SECONDS, time.monotonic())
        self._tally = Tally()
        self._expired_total = self._expired_recent = 0
        self._journal_path = journal
        self._waiters: list[Future] = []
        self._refused_plans: dict[str, tuple[PlanMsg, Plan, str]] = {}
        """Valid plans refused since the last one taken, oldest first (at most
        :data:`PLANS_HEARD`): what a reset switches to, or the world turns out to build."""
        self._last_progress = 0.0
        self._dirty = True
        group = ReentrantCallbackGroup()
        self.create_service(RegisterRobot, common.REGISTER_SERVICE, self._on_register,
                            callback_group=group)
        self.create_service(Heartbeat, common.HEARTBEAT_SERVICE, self._on_heartbeat,
                            qos_profile=common.heartbeats(), callback_group=group)
        self.create_service(ClaimStep, common.CLAIM_SERVICE, self._on_claim, callback_group=group)
        self.create_service(ReportStep, common.REPORT_SERVICE, self._on_report,
                            callback_group=group)
        self.create_service(ResetBuild, common.RESET_SERVICE, self._on_reset,
                            callback_group=group)
        self.create_subscription(PlanMsg, common.PLAN_TOPIC, self._on_plan,
                                 common.latched(PLANS_HEARD), callback_group=group)
        self.create_subscription(WorldState, common.WORLD_STATE_TOPIC, self._on_world,
                                 common.latched(1), callback_group=group)
        self.create_subscription(ActionCount, common.ACTION_COUNTS_TOPIC, self._on_count,
                                 common.latched(common.COUNTS_DEPTH), callback_group=group)
        self._schedule_pub = self.create_publisher(ScheduleRevision, common.SCHEDULE_TOPIC,
                                                   common.latched(1))
        self._progress_pub = self.create_publisher(PlanProgress, common.PROGRESS_TOPIC,
                                                   common.reliable(10))
        self._batches_pub = self.create_publisher(BatchPlan, common.BATCHES_TOPIC,
                                                  common.latched(1))
        self._batches_cut: tuple[Optional[Build], int] = (None, 0)
        self._progress_timer = self.create_timer(1.0 / rate, self._publish_progress,
                                                 callback_group=group)
        self.create_timer(TICK_SECONDS, self._tick, callback_group=group)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, common.DIAGNOSTICS_TOPIC,
                                                      common.reliable(10))
        self._diagnostics_timer = self.create_timer(1.0 / diagnostics_rate,
                                                    self._publish_diagnostics,
                                                    callback_group=group)
        self._world_action = self.create_client(WorldAction, common.WORLD_ACTION_SERVICE,
                                                callback_group=group)
        if self._hearing is not None:
            self.create_subscription(DiagnosticArray, common.DIAGNOSTICS_TOPIC,
                                     self._on_diagnostics, common.reliable(10),
                                     callback_group=group)
            self.create_timer(HEARING_SECONDS, self._check_hearing, callback_group=group)
        self._plan_pub = None
        self._resume()

    def _set_lease(self, seconds: float) -> None:
        """A new lease time: every lease renewed from now on lasts ``seconds``."""
        self.coordinator.lease_seconds = seconds

    def _resume(self) -> None:
        """Resume the journal's unfinished build and publish its plan (latched) for a world
        or observer that has not got it."""
        ack = self.coordinator.resume()
        if ack is None:
            return
        build = self.coordinator.build
        plan, robots, rules = build.plan, build.planned_robots, build.rules
        self.get_logger().info(f'plan {build.plan_id} from the journal: {ack.reason}')
        self._plan_pub = self.create_publisher(PlanMsg, common.PLAN_TOPIC, common.latched(1))
        self._plan_pub.publish(plan_msg(plan, build.plan_id, 'journal', robots, rules,
                                        len(paper_batches(plan, robots)),
                                        self.get_clock().now().to_msg()))

    # -- plan and world ---------------------------------------------------------------

    def _on_plan(self, msg: PlanMsg) -> None:
        try:
            plan = verified_plan_of(msg)
            rules = rules_of(msg)
        except TermesInputError as exc:
            self.get_logger().error(f'plan {msg.plan_id} refused: {exc}')
            return
        self._heard(msg, plan, rules)

    def _heard(self, msg: PlanMsg, plan: Plan, rules: str) -> None:
        """A valid plan heard, or one refused before offered again: loaded when a build is
        under way (which may refuse it), else held until the world's first state."""
        if self.coordinator.plan_id:
            self._load(msg, plan, rules)
            return
        if len(self._held_plans) < PLANS_HEARD:
            self._held_plans[msg.plan_id] = (msg, plan, rules)
        self._choose_plan()

    def _choose_plan(self) -> None:
        """With no build yet (no journal, or a journal lost), take up the plan the world
        holds when it holds one in use: two planners may publish, and the world only follows
        a plan it can build. Plans heard wait for the world's first state
        (:meth:`_no_world_state`); then the first plan heard is taken, unless the world holds
        another plan in use, which is waited for (its planner republishes it)."""
        if self.coordinator.plan_id or not self._held_plans:
            return
        world = self._world_record
        if world is None and not self._no_world_state():
            return
        held = self._held_plans.get(world.plan_id) if world is not None else None
        if held is None and world is not None and world.plan_id and world.in_use:
            if self._awaited_plan != world.plan_id:
                self._awaited_plan = world.plan_id
                self.get_logger().warn(f'waiting for plan {world.plan_id}, which the world '
                                       f'holds; not taking {", ".join(self._held_plans)}')
            return
        chosen = held or next(iter(self._held_plans.values()))
        others = [h for pid, h in self._held_plans.items() if pid != chosen[0].plan_id]
        self._held_plans.clear()
        for heard in [chosen] + others:  # the others are refused as competing plans
            self._load(*heard)

    def _no_world_state(self) -> bool:
        """Whether to stop waiting for the world's first state: a world node is there and has
        published none for :data:`STATE_SILENCE_SECONDS` (it holds no plan: it publishes
        every half second while it holds one), or none was found within
        :data:`WORLD_WAIT_SECONDS` of this node's start."""
        now = time.monotonic()
        if not self._world_action.service_is_ready():
            self._world_found = None
            return now >= self._world_wait_until
        if self._world_found is None:
            self._world_found = now
        return now - self._world_found >= STATE_SILENCE_SECONDS

    def _load(self, msg: PlanMsg, plan: Plan, rules: str) -> None:
        ack = self.coordinator.load_plan(plan, msg.robots, rules, reset=self._auto_reset)
        if ack.accepted:
            self._refused_plans.clear()
            self.get_logger().info(f'plan {msg.plan_id} ({len(plan.steps)} steps, {rules} '
                                   f'rules): {ack.reason}')
        else:
            self._refused_plans.pop(msg.plan_id, None)
            self._refused_plans[msg.plan_id] = (msg, plan, rules)
            while len(self._refused_plans) > PLANS_HEARD:
                del self._refused_plans[next(iter(self._refused_plans))]
            self.get_logger().error(f'competing plan {msg.plan_id} refused (another planner?): '
                                    f'{ack.reason}')
        self._changed()

    def _on_world(self, msg: WorldState) -> None:
        try:
            self._heights = matrix_of(msg.heights)
            if len(msg.done_steps) != len(msg.done_by):
                raise TermesInputError(f'{len(msg.done_steps)} done steps but '
                                       f'{len(msg.done_by)} robots that did them')
        except TermesInputError as exc:
            self.get_logger().warn(f'world state ignored: {exc}')
            return
        busy = frozenset(r.robot_id for r in msg.robots if r.on_grid or r.carrying_block)
        self._world_record = WorldRecord(msg.plan_id, dict(zip(msg.done_steps, msg.done_by)),
                                         self._heights, busy, msg.actions_accepted)
        waiters, self._world_waiters = self._world_waiters, []
        for waiter in waiters:
            if not waiter.done():
                waiter.set_result(True)
        # When the world took this snapshot, on the monotonic clock the Coordinator runs on.
        age = self.get_clock().now().nanoseconds * 1e-9 - seconds_of(msg.header.stamp)
        self._heights_as_of = time.monotonic() - max(0.0, age)
        if msg.plan_id != self._world_plan:
            self._world_plan = msg.plan_id
            refused = self._refused_plans.get(msg.plan_id)
            if refused is not None and msg.plan_id != self.coordinator.plan_id:
                self._heard(*refused)  # taken if the world is in use by it (load_plan)
            self._changed()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if any(status.hardware_id == WORLD_NODE for status in msg.status):
            self._hearing.heard(time.monotonic())

    def _check_hearing(self) -> None:
        """Exit (code 3) once the world node has been in the graph for ``deaf_seconds`` and
        none of its diagnostics heard (:class:`~termes_ros.fleet.hearing.Hearing`)."""
        seen = any(f'{info.node_namespace.rstrip("/")}/{info.node_name}' == WORLD_NODE
                   for info in self.get_publishers_info_by_topic(common.DIAGNOSTICS_TOPIC))
        hearing = self._hearing
        now = time.monotonic()
        if hearing.observe(now, seen):
            raise common.NodeExit(DEAF_EXIT, 'coordinator hears nothing from the world node: '
                                  f'seen for {hearing.silent_for(now):.0f} s, none of its '
                                  'diagnostics heard (this node is deaf, or the world hung)')

    def _world_ready(self) -> bool:
        """Whether the world has the grid of the plan being built (steps wait until it has)."""
        return bool(self.coordinator.plan_id) and self._world_plan == self.coordinator.plan_id

    def _world_heights(self) -> Optional[list[list[int]]]:
        return self._heights if self._world_ready() else None

    @common.guarded
    def _on_reset(self, request: ResetBuild.Request, response: ResetBuild.Response):
        if not self._admin_token or not secrets.compare_digest(
                request.admin_token.encode(), self._admin_token.encode()):
            response.accepted = False
            response.reason = ('reset refused: wrong admin token' if self._admin_token
                               else 'reset refused: the coordinator has no admin token')
            self._tally.refused('reset', response.reason)
            self.get_logger().warn(response.reason)
            return response
        refused = list(self._refused_plans.values())
        pending = (self._refused_plans.get(request.plan_id) if request.plan_id
                   else refused[-1] if refused else None)
        if request.plan_id and pending is None:
            response.accepted = False
            response.reason = f'no refused plan {request.plan_id} to switch to'
            return response
        self.coordinator.reset()
        if pending is not None:
            self._heard(*pending)
        self._changed()
        now = f', now building {self.coordinator.plan_id}' if self.coordinator.plan_id else ''
        response.accepted, response.reason = True, 'reset' + now
        return response

    # -- robots -------------------------------------------------------------------------

    def _on_register(self, request: RegisterRobot.Request, response: RegisterRobot.Response):
        registration = self.coordinator.register(request.robot_id, request.plan_id,
                                                 request.resuming, request.speed_factor or 1.0)
        response.accepted, response.reason = registration.accepted, registration.reason
        response.session, response.plan_id = registration.session, registration.plan_id
        response.lease = duration_msg(registration.lease_seconds)
        if registration.accepted:
            self.get_logger().info(f'robot {request.robot_id} registered')
        else:
            self._tally.refused('register', registration.reason)
        self._changed()
        return response

    def _on_heartbeat(self, request: Heartbeat.Request, response: Heartbeat.Response):
        ack = self.coordinator.heartbeat(request.robot_id, request.session)
        response.accepted, response.reason = ack.accepted, ack.reason
        response.lease = duration_msg(self.coordinator.lease_seconds)
        if not ack.accepted:
            self._tally.refused('heartbeat', ack.reason)
        return response

    async def _claim(self, robot_id: str, session: str, request_id: int,
                     max_wait: float) -> Assignment:
        """A claim, held up to ``max_wait`` seconds (at most ``max_claim_wait``) while nothing
        is ready for the robot or the world has not loaded the plan yet."""
        deadline = time.monotonic() + min(max(max_wait, 0.0), self._max_wait)
        while ((self.coordinator.must_wait(robot_id) or not self._world_ready())
               and time.monotonic() < deadline):
            self.coordinator.heartbeat(robot_id, session)
            waiter = Future()
            self._waiters.append(waiter)
            await waiter
        if self.coordinator.plan_id and not self._world_ready():
            ack = self.coordinator.heartbeat(robot_id, session)
            return Assignment(ack.accepted,
                              ack.reason or 'waiting for the world to load the plan',
                              ClaimStatus.WAIT, self.coordinator.plan_id)
        assignment = self.coordinator.claim(robot_id, session, request_id)
        if assignment.step is not None:
            self._changed()
        return assignment

    async def _on_claim(self, request: ClaimStep.Request, response: ClaimStep.Response):
        assignment = await self._claim(request.robot_id, request.session, request.request_id,
                                       seconds_of(request.max_wait))
        response.request_id = request.request_id
        response.assignment = assignment_msg(assignment)
        if not assignment.accepted:
            self._tally.refused('claim', assignment.reason)
        return response

    async def _report(self, request: ReportStep.Request, done: bool):
        """The report's Ack, held up to ``confirm_wait`` seconds for the world to show a done
        step (its state may be a moment behind the robot's answer from the world)."""
        deadline = time.monotonic() + self._confirm_wait
        while True:
            final = time.monotonic() >= deadline
            ack = self.coordinator.report(request.robot_id, request.session, request.request_id,
                                          request.step_id, done, request.plan_id, final=final)
            if ack.accepted or not ack.unconfirmed or final:
                return ack
            waiter = Future()
            self._world_waiters.append(waiter)
            self._waiters.append(waiter)
            await waiter

    @common.guarded
    async def _on_report(self, request: ReportStep.Request, response: ReportStep.Response):
        if request.outcome not in (ReportStep.Request.OUTCOME_DONE,
                                   ReportStep.Request.OUTCOME_FAILED):
            raise TermesInputError(f'unknown outcome {request.outcome}')
        done = request.outcome == ReportStep.Request.OUTCOME_DONE
        ack = await self._report(request, done)
        response.accepted, response.reason = ack.accepted, ack.reason
        response.request_id = request.request_id
        if not ack.accepted:
            self._tally.refused('report', ack.reason)
            self.get_logger().warn(f'report of step {request.step_id} by {request.robot_id} '
                                   f'refused: {ack.reason}')
        elif not done:
            self.get_logger().warn(f'step {request.step_id} failed on {request.robot_id}: '
                                   f'{request.detail}')
        self._changed()
        if ack.accepted and request.claim_next:
            assignment = await self._claim(request.robot_id, request.session,
                                           request.claim_request_id,
                                           seconds_of(request.max_wait))
            response.next_assignment = assignment_msg(assignment)
        return response

    # -- schedule revisions (dag rules) -------------------------------------------------

    def _on_count(self, msg: ActionCount) -> None:
        """A robot's count of completed actions; a robot stranded on the grid is taken off the
        world (a real fleet needs a person to take it away)."""
        if self.coordinator.counted(msg.robot_id, msg.epoch, msg.number, msg.stopped,
                                    msg.stranded, msg.world_actions):
            self.get_logger().warn(f'robot {msg.robot_id} is stranded on the grid: taken off')
            self._retire(msg.robot_id)

    def _revise(self) -> None:
        """Cut a revision when one is due (in the worker thread), adopt a finished cut, and
        publish the revision whenever it changed."""
        graph = self.coordinator.graph
        if graph is None:
            self._revision_key = None
            return
        for robot_id in self.coordinator.strays():
            self.get_logger().warn(f'robot {robot_id} holds no lease but is on the grid in the '
                                   'world: taken off')
            self._retire(robot_id)
        if self._cut is None:
            job = self.coordinator.revision_job()
            if job is not None:
                self._cut = (job, self._cutter.submit(schedule_rest, job.plan, job.done,
                                                      job.heights, len(job.robots),
                                                      job.speeds))
        elif self._cut[1].done():
            job, future = self._cut
            self._cut = None
            try:
                parts: RobotParts = future.result()
            except TermesInputError as exc:
                self.coordinator.revision_stuck(str(exc))
                self.get_logger().error(f'no schedule for the steps left: {exc}')
            else:
                revision = self.coordinator.adopt_revision(job.robots, parts)
                self.get_logger().info(
                    f'schedule revision {revision.number}: {parts.steps} steps left over '
                    f'{len(job.robots)} robots, makespan {parts.makespan} units')
        revision = graph.revision
        key = (revision.plan_id, revision.epoch, revision.number, revision.phase, revision.gone)
        now = time.monotonic()
        period = (UNHEARD_REPUBLISH_SECONDS if revision.phase == Phase.RUNNING
                  and not graph.heard_by_all() else REPUBLISH_SECONDS)
        if key != self._revision_key or now - self._revision_sent >= period:
            if key != self._revision_key:
                self._changed()
            self._revision_key, self._revision_sent = key, now
            self._schedule_pub.publish(revision_msg(revision, self.get_clock().now().to_msg()))

    # -- housekeeping -------------------------------------------------------------------

    def _changed(self) -> None:
        """State changed: wake held claims, publish progress unless that was just done."""
        waiters, self._waiters = self._waiters, []
        for waiter in waiters:
            if not waiter.done():
                waiter.set_result(True)
        self._dirty = True
        self._publish_batches()
        if time.monotonic() - self._last_progress >= 1.0 / self._max_rate:
            self._publish_progress()

    def _publish_batches(self) -> None:
        """Publish the batches in force when they changed (a plan loaded, a re-cut for the live
        fleet, a rebuild from the world, a reset): all in one latched message, so a late
        subscriber gets exactly the cut the claims follow. O(1) when nothing changed."""
        build = self.coordinator.build
        revision, robots = build.cut if build is not None else (0, 0)
        if (build, revision) == self._batches_cut:
            return
        self._batches_cut = (build, revision)
        stamp = self.get_clock().now().to_msg()
        if build is None:
            self._batches_pub.publish(batch_plan_msg(None, '', '', [], 0, 0, 0, stamp))
            return
        batches, current = build.batches, build.counts().current_batch
        self._batches_pub.publish(batch_plan_msg(build.plan, build.plan_id, build.rules,
                                                 batches, revision, robots, current, stamp))
        if revision:
            self.get_logger().info(f'batches from batch {current} on re-cut for {robots} '
                                   f'robots: {len(batches)} batches (revision {revision})')

    def _tick(self) -> None:
        self._choose_plan()
        stalled = self._lag.tick(time.monotonic())
        if stalled > self.coordinator.lease_seconds / 2:
            # This node was not listening (starved of CPU, or a long callback): robots could
            # not renew their leases meanwhile, so they must not lose them for it.
            self.coordinator.extend_leases(stalled)
            self.get_logger().warn(f'coordinator stalled {stalled:.1f} s; leases extended')
        dropped = self.coordinator.expire_leases(self._world_heights, self._heights_as_of)
        repairs = self.coordinator.sync_with_world()
        for note in repairs:
            self.get_logger().warn(note)
        if repairs:
            self._changed()
        self._expired_total += len(dropped)
        self._expired_recent += len(dropped)
        for robot_id in dropped:
            self.get_logger().warn(f'robot {robot_id} lost its lease')
            self._retire(robot_id)
        if dropped or self._waiters:
            self._changed()
        elif self._dirty:
            self._publish_progress()
        self._publish_batches()
        self._revise()

    def _retire(self, robot_id: str) -> None:
        """Ask the world to take a robot that lost its lease off the grid (fire and forget:
        the world answers at once; a robot that was only slow then starts afresh)."""
        if not self._world_action.service_is_ready():
            self.get_logger().warn(f'world not reachable: robot {robot_id} stays on the grid')
            return
        self._world_action.call_async(WorldAction.Request(
            robot_id=robot_id, action=WorldAction.Request.ACTION_RETIRE))

    def _publish_diagnostics(self) -> None:
        """Leases, refused requests, executor lag and the journal on /diagnostics (the levels:
        :mod:`termes_ros.fleet.health`)."""
        progress = self.coordinator.progress()
        building = progress.state == BuildState.BUILDING
        lease = self.coordinator.lease_seconds
        recent, self._expired_recent = self._expired_recent, 0
        healths = [
            lease_health('coordinator', building, progress.robots_active,
                         self.coordinator.robots_registered(), self._expired_total, recent),
            refusal_health('coordinator', self._tally),
            lag_health('coordinator', self._lag, lease / 4, lease / 2),
            journal_health('coordinator', self._journal_path, progress.plan_id,
                           f'{progress.steps_done}/{progress.steps_total} steps done'
                           if progress.plan_id else 'no build')]
        self._diagnostics_pub.publish(diagnostics_msg(healths, self.get_fully_qualified_name(),
                                                      self.get_clock().now().to_msg()))

    def destroy_node(self) -> None:
        """Let a revision being cut finish in its thread, then go."""
        self._cutter.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()

    def _publish_progress(self) -> None:
        self._progress_pub.publish(progress_msg(self.coordinator.progress(),
                                                self.get_clock().now().to_msg()))
        self._last_progress = time.monotonic()
        self._dirty = False


def admin_token(path: str) -> str:
    """The admin token: the first line of the file at ``path``, else the environment's
    TERMES_ADMIN_TOKEN, else '' (no admin: resets refused); TermesInputError for an unreadable
    file."""
    if not path:
        return os.environ.get(ADMIN_TOKEN_ENV, '').strip()
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise TermesInputError(f'cannot read admin token file {path}: {exc}') from None
    return lines[0].strip() if lines else ''


def main(args: Optional[list[str]] = None) -> NoReturn:
    """Console entry point ``coordinator``."""
    common.run(CoordinatorNode, args)


if __name__ == '__main__':
    main()
