"""Broken and foreign input over real DDS: the coordinator and world nodes refuse it, unchanged.

Plans whose content does not hash to their id or whose cells leave the grid are refused; a
different plan mid-build is refused (progress says why) while the same plan from a restarted
planner is recognised; requests from unknown robots or with stale sessions are refused with a
reason. The ROS-free rules behind this are fuzzed in test_fleet_hostile.py; this checks that
the node shells pass every refusal through.
"""

from __future__ import annotations

import time
from typing import Callable

import needs_ros  # noqa: F401 - skips this module without rclpy and termes_msgs
import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from rclpy.node import Node
from rclpy.parameter import Parameter
from termes_msgs.msg import HeightMap, Plan as PlanMsg, PlanProgress, WorldState
from termes_msgs.srv import (ClaimStep, ExecuteStep, Heartbeat, RegisterRobot, ReportStep,
                             ResetBuild, WorldAction)

from spin_thread import SpinThread
from termes_ros.nodes import common
from termes_ros.nodes.agent import AgentNode
from termes_ros.nodes.convert import cell_msg, duration_msg, plan_msg
from termes_ros.nodes.coordinator import CoordinatorNode
from termes_ros.nodes.world import WorldNode
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan

PLAN = make_plan([[2, 1], [0, 3]])
OTHER = make_plan([[1, 1]])


def message(plan, pid: str = '') -> PlanMsg:
    """The plan as the planner publishes it (with its own id unless ``pid`` is given)."""
    return plan_msg(plan, pid or plan_id(plan), 'test', 2, 'paper', 1)


class Operator(Node):
    """Publishes plans like a planner, watches progress, calls services like a robot."""

    def __init__(self, context) -> None:
        super().__init__('operator', context=context)
        self.progress: PlanProgress | None = None
        self.create_subscription(PlanProgress, common.PROGRESS_TOPIC, self._on_progress,
                                 common.reliable(10))
        self.clients_ = {srv: self.create_client(srv, name) for srv, name in (
            (RegisterRobot, common.REGISTER_SERVICE), (ClaimStep, common.CLAIM_SERVICE),
            (ReportStep, common.REPORT_SERVICE), (WorldAction, common.WORLD_ACTION_SERVICE),
            (ExecuteStep, common.WORLD_STEP_SERVICE), (ResetBuild, common.RESET_SERVICE))}

    def _on_progress(self, msg: PlanProgress) -> None:
        self.progress = msg

    def call(self, srv, **fields):
        client = self.clients_[srv]
        assert client.wait_for_service(timeout_sec=10)
        answer = client.call(srv.Request(**fields), timeout_sec=10)
        assert answer is not None
        return answer


def wait_for(condition: Callable[[], bool], seconds: float = 15.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.05)


@pytest.fixture
def graph(ros_env):
    """Coordinator and world nodes (no planner) and an operator, spinning in a thread.

    One SingleThreadedExecutor, as the nodes run in production (the coordinator relies on it;
    docs/nodes.md, "Concurrency", says why not Jazzy's MultiThreadedExecutor).
    """
    spin = SpinThread(lambda c: [CoordinatorNode(context=c), WorldNode(context=c), Operator(c)])
    coordinator, world, operator = spin.nodes
    yield spin.context, coordinator, operator, world
    spin.stop()


def publish(context, msg: PlanMsg) -> Node:
    """A fresh planner-like node that publishes ``msg`` latched (a restarted planner)."""
    node = rclpy.create_node('fake_planner', context=context)
    node.create_publisher(PlanMsg, common.PLAN_TOPIC, common.latched(1)).publish(msg)
    return node


def test_broken_and_foreign_plans_and_requests_are_refused(graph) -> None:
    context, coordinator, op, _ = graph
    wait_for(lambda: op.progress is not None)
    assert op.progress.state == PlanProgress.STATE_WAITING_FOR_PLAN

    forged = publish(context, message(PLAN, pid='0123456789abcdef'))
    outside = message(PLAN)
    outside.steps[0].cell = cell_msg((99, 0))
    outside_pub = publish(context, outside)
    time.sleep(2.0)
    assert coordinator.coordinator.plan_id == ''
    assert op.progress.state == PlanProgress.STATE_WAITING_FOR_PLAN
    refused = op.call(WorldAction, robot_id='r1', action=WorldAction.Request.ACTION_MOVE,
                      cell=cell_msg((0, 0)))
    assert not refused.accepted and refused.reason
    for node in (forged, outside_pub):
        node.destroy_node()

    good = publish(context, message(PLAN))
    wait_for(lambda: op.progress.plan_id == plan_id(PLAN))
    good.destroy_node()
    again = publish(context, message(PLAN))
    foreign = publish(context, message(OTHER))
    wait_for(lambda: op.progress.state == PlanProgress.STATE_REFUSED_PLAN)
    assert op.progress.plan_id == plan_id(PLAN) and plan_id(OTHER) in op.progress.detail
    for node in (again, foreign):
        node.destroy_node()

    assert not op.call(RegisterRobot, robot_id='').accepted
    reg = op.call(RegisterRobot, robot_id='r1', plan_id=plan_id(OTHER))
    assert not reg.accepted and plan_id(OTHER) in reg.reason
    for answer in (op.call(ClaimStep, robot_id='ghost', session='x', request_id=1).assignment,
                   op.call(ReportStep, robot_id='ghost', session='x', request_id=1, step_id=0)):
        assert not answer.accepted and 'unknown robot' in answer.reason
    reg = op.call(RegisterRobot, robot_id='r1')
    assert reg.accepted
    stale = op.call(ClaimStep, robot_id='r1', session='0' * 16, request_id=1).assignment
    assert not stale.accepted and 'session' in stale.reason
    report = op.call(ReportStep, robot_id='r1', session=reg.session, request_id=2, step_id=3)
    assert not report.accepted and 'step 3' in report.reason
    outside_move = op.call(WorldAction, robot_id='r1', action=WorldAction.Request.ACTION_MOVE,
                           cell=cell_msg((-1, 0)))
    assert not outside_move.accepted and 'outside the grid' in outside_move.reason
    assert coordinator.coordinator.progress().steps_done == 0


def test_a_repeated_world_request_is_answered_again_not_performed_again(graph) -> None:
    """A robot whose answer was lost asks again with the same request: the world answers it
    from its record and acts once (a new request id is a new action, judged afresh)."""
    context, coordinator, op, world = graph
    planner = publish(context, message(PLAN))
    wait_for(lambda: world.world is not None and world._plan_id == plan_id(PLAN))
    entry = PLAN.steps[0].path[0]
    move = dict(robot_id='r1', request_id=7, action=WorldAction.Request.ACTION_MOVE,
                cell=cell_msg(entry))
    first = op.call(WorldAction, **move)
    assert first.accepted, first.reason
    actions = world.world.accepted
    again = op.call(WorldAction, **move)
    assert again == first and world.world.accepted == actions
    fresh = op.call(WorldAction, **dict(move, request_id=8))
    assert not fresh.accepted and world.world.accepted == actions
    planner.destroy_node()


def test_a_coordinator_that_took_a_plan_the_world_does_not_build_follows_the_world(
        ros_env, tmp_path) -> None:
    """A journal-less coordinator heard no world within its wait and took a second planner's
    plan; the world then comes back from its journal in use by the first planner's plan,
    which the coordinator had refused: it drops its build, of which nothing was done, for the
    world's (they deadlocked: paper-5 run 13 of the soak in docs/faults.md)."""
    journal = Parameter('journal', value=str(tmp_path / 'world.sqlite'))
    (world, op), stop = _spinning(lambda c: WorldNode(context=c, parameter_overrides=[journal]),
                                  Operator)
    planner, stop_planner = _spinning(lambda c: publish(c, message(PLAN)))
    _put_in_use(world, op)
    stop()
    stop_planner()
    stops = []
    try:
        _, stop_other = _spinning(lambda c: publish(c, message(OTHER)))
        stops.append(stop_other)
        (coordinator,), stop_coordinator = _spinning(lambda c: CoordinatorNode(context=c))
        stops.append(stop_coordinator)
        wait_for(lambda: coordinator.coordinator.plan_id == plan_id(OTHER))  # no world heard
        _, stop_planner = _spinning(lambda c: publish(c, message(PLAN)))
        stops.append(stop_planner)
        time.sleep(1.0)
        assert coordinator.coordinator.plan_id == plan_id(OTHER)  # refused: not yet the world's
        (again,), stop_again = _spinning(
            lambda c: WorldNode(context=c, parameter_overrides=[journal]))
        stops.append(stop_again)
        wait_for(lambda: coordinator.coordinator.plan_id == plan_id(PLAN))
        assert again._plan_id == plan_id(PLAN)
    finally:
        for stop_one in reversed(stops):
            stop_one()


def _put_in_use(world: WorldNode, op: Operator) -> None:
    """Once ``world`` holds PLAN, put robot r1 on its first entry: the world is in use by it
    and follows no other plan."""
    wait_for(lambda: world.world is not None and world._plan_id == plan_id(PLAN))
    entry = PLAN.steps[0].path[0]
    assert op.call(WorldAction, robot_id='r1', request_id=1,
                   action=WorldAction.Request.ACTION_MOVE, cell=cell_msg(entry)).accepted


def _spinning(*make_nodes):
    """A context of its own whose nodes (``make(context)`` each) spin in a thread; returns
    (nodes, stop)."""
    spin = SpinThread(lambda context: [make(context) for make in make_nodes])
    return spin.nodes, spin.stop


def test_a_coordinator_without_its_journal_takes_up_the_plan_the_world_holds(ros_env) -> None:
    """The coordinator's journal was lost and two planners publish: the restarted coordinator
    builds the plan the world holds in use, not the first plan it hears."""
    (world, op), stop = _spinning(lambda c: WorldNode(context=c), Operator)
    (first,), stop_first = _spinning(lambda c: CoordinatorNode(context=c))
    stop_second = None
    try:
        planner, stop_planner = _spinning(lambda c: publish(c, message(PLAN)))
        _put_in_use(world, op)
        stop_first()
        stop_planner()
        _, stop_other = _spinning(lambda c: publish(c, message(OTHER)))  # heard first
        (second,), stop_second = _spinning(lambda c: CoordinatorNode(context=c))
        time.sleep(1.5)
        _, stop_planner = _spinning(lambda c: publish(c, message(PLAN)))
        wait_for(lambda: second.coordinator.plan_id != '')
        time.sleep(1.0)
        assert second.coordinator.plan_id == plan_id(PLAN)
        assert world._plan_id == plan_id(PLAN)
        stop_other()
        stop_planner()
    finally:
        if stop_second is not None:
            stop_second()
        stop()


class StalledCoordinator(Node):
    """Registers robots, never answers a claim and refuses every heartbeat: what a robot sees
    when the coordinator died holding its call and a restarted one knows none of its
    sessions."""

    def __init__(self, context) -> None:
        super().__init__('coordinator', context=context)
        self.registrations: list[float] = []
        self._never = Future()
        group = ReentrantCallbackGroup()  # the claim that never ends holds no other callback
        self.create_service(RegisterRobot, common.REGISTER_SERVICE, self._on_register,
                            callback_group=group)
        self.create_service(ClaimStep, common.CLAIM_SERVICE, self._on_claim, callback_group=group)
        self.create_service(Heartbeat, common.HEARTBEAT_SERVICE, self._on_heartbeat,
                            qos_profile=common.heartbeats(), callback_group=group)

    def _on_register(self, request, response):
        self.registrations.append(time.monotonic())
        response.accepted, response.session = True, f'session{len(self.registrations)}'
        response.lease = duration_msg(3.0)
        return response

    async def _on_claim(self, request, response):
        await self._never
        return response

    def _on_heartbeat(self, request, response):
        response.reason = 'unknown session'
        return response


def test_a_refused_heartbeat_gives_up_the_call_the_dead_coordinator_holds(ros_env) -> None:
    """A robot waited out its whole service timeout (5 s) for the answer to a claim or report
    sent to a coordinator that had died, so it registered with the restarted coordinator 3 to
    5 s after it was up (paper-5 soak, run 7): it now gives the call up at the first refused
    heartbeat. The timeout here is 60 s, so only that can bring the second registration."""
    (coordinator, _, _), stop = _spinning(StalledCoordinator, lambda c: WorldNode(context=c),
                                          lambda c: AgentNode(context=c, parameter_overrides=[
                                              Parameter('service_timeout', value=60.0)]))
    try:
        wait_for(lambda: len(coordinator.registrations) >= 2, seconds=30.0)
    finally:
        stop()


class StalledWorld(Node):
    """Takes world actions and never answers them: a world that died holding a robot's
    request. ``restart()`` publishes a world state from a new publisher, as a restarted world
    does."""

    def __init__(self, context) -> None:
        super().__init__('world', context=context)
        self.requests: list[float] = []
        self._never = Future()
        self.create_service(WorldAction, common.WORLD_ACTION_SERVICE, self._on_action,
                            callback_group=ReentrantCallbackGroup())
        self._state = self.create_publisher(WorldState, common.WORLD_STATE_TOPIC,
                                            common.latched(1))

    async def _on_action(self, request, response):
        self.requests.append(time.monotonic())
        await self._never
        return response

    def state(self) -> WorldState:
        rows, cols = PLAN.shape
        return WorldState(plan_id=plan_id(PLAN), heights=HeightMap(
            rows=rows, cols=cols, heights=[0] * (rows * cols)))

    def publish(self) -> None:
        self._state.publish(self.state())

    def restart(self) -> None:
        self.destroy_publisher(self._state)
        self._state = self.create_publisher(WorldState, common.WORLD_STATE_TOPIC,
                                            common.latched(1))
        self.publish()


def test_a_restarted_world_gets_again_at_once_the_request_the_dead_world_held(
        ros_env) -> None:
    """A robot waited out its whole service timeout (5 s) for the answer to a world request
    sent to a world that had been killed, though the world was back within a second: it now
    sends the request again when it hears a restarted world's first state. The request here is
    the one a starting agent sends first (retire its old body); its moves go the same way."""
    (world, _, agent), stop = _spinning(StalledWorld, lambda c: publish(c, message(PLAN)),
                                        lambda c: AgentNode(context=c, parameter_overrides=[
                                            Parameter('service_timeout', value=60.0)]))
    try:
        wait_for(lambda: world.requests and plan_id(PLAN) in agent._plans)
        for _ in range(3):
            world.publish()
        wait_for(lambda: agent._world_msg is not None)
        time.sleep(1.0)
        assert len(world.requests) == 1  # the same world: the robot waits on
        world.restart()
        wait_for(lambda: len(world.requests) >= 2, seconds=30.0)
    finally:
        stop()
