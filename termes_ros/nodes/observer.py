"""A node that watches a team build from the outside: plan, batches, progress, world, robots.

Used by ``termes team`` and the end-to-end tests. It checks the bodies with
:class:`~termes_ros.fleet.observer.BodyObserver` from the world's motion stream alone, and the
rules with
:class:`~termes_ros.fleet.observer.RuleObserver` from the robots' own published states (each
RobotState names the robot's last finished step with its start and end times) and the world's
record of the order its blocks moved in (the latest WorldState), against the batches the
coordinator publishes (the cut it enforces, re-cut for the live fleet) and the plan's
dependencies; it asks the coordinator nothing. Progress is kept
as the coordinator's ROS-free :class:`~termes_ros.fleet.coordinator.Progress`.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

from rclpy.node import Node
from termes_msgs.msg import (BatchPlan, Plan as PlanMsg, PlanProgress, RobotMotion, RobotState,
                             WorldState)

from termes_ros.fleet.coordinator import Progress
from termes_ros.fleet.observer import BodyObserver, Execution, RuleObserver
from termes_ros.nodes import common
from termes_ros.nodes.convert import (batches_of, matrix_of, motion_of, plan_of, progress_of,
                                      rules_of, seconds_of, step_id_of)
from termes_ros.planning.dag import block_predecessors
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan


class TeamObserver(Node):
    """Subscribes to everything a team build publishes; see the module docstring."""

    def __init__(self, robot_ids: Sequence[str], **kwargs: Any) -> None:
        super().__init__('team_observer', **kwargs)
        self.plan_msg: Optional[PlanMsg] = None
        self.plan: Optional[Plan] = None
        self._heard: dict[str, tuple[PlanMsg, Plan, str]] = {}
        self.rules = ''
        self.progress: Optional[Progress] = None
        self.world: Optional[WorldState] = None
        self.robot_states: dict[str, RobotState] = {}
        self._batch_of: dict[int, int] = {}
        self.batch_plan: Optional[BatchPlan] = None
        self.batch_count: Optional[int] = None
        self._executions: list[Execution] = []
        self.bodies = BodyObserver()
        self.create_subscription(RobotMotion, common.MOTIONS_TOPIC, self._on_motion,
                                 common.latched(common.MOTION_DEPTH))
        self.create_subscription(PlanMsg, common.PLAN_TOPIC, self._on_plan, common.latched(1))
        self.create_subscription(BatchPlan, common.BATCHES_TOPIC, self._on_batches,
                                 common.latched(1))
        self.create_subscription(PlanProgress, common.PROGRESS_TOPIC, self._on_progress,
                                 common.reliable(10))
        self.create_subscription(WorldState, common.WORLD_STATE_TOPIC, self._on_world,
                                 common.latched(1))
        self._watched: set[str] = set()
        for rid in robot_ids:
            self.watch(rid)

    def watch(self, robot_namespace: str) -> None:
        """Also follow the robot publishing ``/<robot_namespace>/state`` (once per robot)."""
        if robot_namespace not in self._watched:
            self._watched.add(robot_namespace)
            self.create_subscription(RobotState,
                                     f'/{robot_namespace}/{common.ROBOT_STATE_TOPIC}',
                                     self._on_robot, common.latched(common.ROBOT_STATE_DEPTH))

    def _on_plan(self, msg: PlanMsg) -> None:
        """Keep every plan heard; the one followed is the coordinator's, once progress names
        it (a competing planner's plan is kept, not followed)."""
        try:
            plan, rules = plan_of(msg), rules_of(msg)
        except TermesInputError as exc:
            self.get_logger().warn(f'plan {msg.plan_id} ignored: {exc}')
            return
        self._heard[msg.plan_id] = (msg, plan, rules)
        if self.progress is None or self.progress.plan_id in ('', msg.plan_id):
            self.plan_msg, self.plan, self.rules = msg, plan, rules

    def _on_batches(self, msg: BatchPlan) -> None:
        """The coordinator's latest cut replaces the one before (a re-cut moves only batches
        nobody started)."""
        try:
            batches = batches_of(msg)
        except TermesInputError as exc:
            self.get_logger().warn(f'batches ignored: {exc}')
            return
        self.batch_plan, self.batch_count = msg, len(batches)
        self._batch_of = {sid: index for index, ids in enumerate(batches) for sid in ids}

    def _on_progress(self, msg: PlanProgress) -> None:
        try:
            self.progress = progress_of(msg)
        except TermesInputError as exc:
            self.get_logger().warn(f'progress ignored: {exc}')
            return
        heard = self._heard.get(msg.plan_id)
        if heard is not None and heard[0] is not self.plan_msg:
            self.plan_msg, self.plan, self.rules = heard

    def _on_motion(self, msg: RobotMotion) -> None:
        try:
            self.bodies.record(motion_of(msg))
        except TermesInputError as exc:
            self.get_logger().warn(f'motion ignored: {exc}')

    def _on_world(self, msg: WorldState) -> None:
        try:
            matrix_of(msg.heights)
        except TermesInputError as exc:
            self.get_logger().warn(f'world state ignored: {exc}')
            return
        self.world = msg

    def _on_robot(self, msg: RobotState) -> None:
        self.robot_states[msg.robot_id] = msg
        last_step = step_id_of(msg.last_step_id)
        if last_step is not None:
            self._executions.append(Execution(last_step, msg.robot_id,
                                              seconds_of(msg.last_step_started),
                                              seconds_of(msg.last_step_finished)))

    def heard_plan(self, pid: str) -> Optional[Plan]:
        """Plan ``pid`` if it was heard (any planner's), else None."""
        heard = self._heard.get(pid)
        return heard[1] if heard is not None else None

    @property
    def batches_complete(self) -> bool:
        """Whether the coordinator's batches of the plan heard have arrived."""
        return (self.batch_plan is not None and self.plan_msg is not None
                and self.batch_plan.plan_id == self.plan_msg.plan_id)

    def heights(self) -> Optional[list[list[int]]]:
        """The world's latest height matrix (None before the first world state)."""
        return matrix_of(self.world.heights) if self.world is not None else None

    def rule_observer(self) -> Optional[RuleObserver]:
        """The rule check over every execution seen so far (None before the plan arrives)."""
        if self.plan is None:
            return None
        n = len(self.plan.steps)
        observer = RuleObserver(self.rules, n,
                                [self._batch_of.get(i, -1) for i in range(n)],
                                block_predecessors(self.plan))
        for e in self._executions:
            observer.record(e)
        if self.world is not None and self.world.plan_id == self.plan_msg.plan_id:
            observer.record_world_order(self.world.done_steps)
        return observer
