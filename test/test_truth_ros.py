"""The world is the ground truth, over real DDS: the coordinator and world nodes in one executor
and an operator that plays robot, liar and intruder.

Checks the node shells pass the ROS-free rules through: a done report without the block moved
is refused, a step op the message does not define is refused without killing the world, a reset
without the admin token is refused, a world node restarted on its journal has its heights (and
one of another shape stops it), and the observer checks the order from the world's record.
"""

from __future__ import annotations


import pytest
import rclpy
from rclpy.parameter import Parameter
from termes_msgs.msg import Plan as PlanMsg, WorldState
from termes_msgs.srv import ClaimStep, ExecuteStep, RegisterRobot, ReportStep, ResetBuild

from spin_thread import SpinThread
from termes_ros.fleet.driver import perform_step
from termes_ros.fleet.journal import WorldJournal
from termes_ros.fleet.world import World
from termes_ros.nodes import common
from termes_ros.nodes.convert import height_map, plan_msg, step_msg
from termes_ros.nodes.coordinator import CoordinatorNode
from termes_ros.nodes.observer import TeamObserver
from termes_ros.nodes.world import WorldNode
from termes_ros.planning.dag import block_predecessors
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import plan_id, plan_to_dict
from termes_ros.planning.planner import make_plan
from test_faults_ros_requests import Operator, wait_for

PLAN = make_plan([[2, 1], [0, 3]])
PID = plan_id(PLAN)


@pytest.fixture
def team(ros_env, tmp_path):
    journal = Parameter('journal', value=str(tmp_path / 'world.sqlite'))

    def make_nodes(context):
        planner = rclpy.create_node('fake_planner', context=context)
        planner.create_publisher(PlanMsg, common.PLAN_TOPIC, common.latched(1)).publish(
            plan_msg(PLAN, PID, 'test', 1, 'paper', 1))
        return [CoordinatorNode(context=context, parameter_overrides=[
                    Parameter('confirm_wait', value=0.5)]),
                WorldNode(context=context, parameter_overrides=[journal]), Operator(context),
                planner]
    spin = SpinThread(make_nodes)
    yield spin.context, spin.executor, spin.nodes, journal
    spin.stop()


def test_the_world_decides_what_is_done_and_survives_a_restart(team) -> None:
    context, executor, (coordinator, world, operator, _), journal = team
    wait_for(lambda: world.world is not None and coordinator.coordinator.plan_id == PID)
    reg = operator.call(RegisterRobot, robot_id='r1')
    assert reg.accepted
    session, request = reg.session, 0

    def claim():
        nonlocal request
        request += 1
        answer = operator.call(ClaimStep, robot_id='r1', session=session, request_id=request)
        assert answer.assignment.accepted and answer.assignment.status == 1
        return answer.assignment.step

    def report(step_id):
        nonlocal request
        request += 1
        return operator.call(ReportStep, robot_id='r1', session=session, request_id=request,
                             plan_id=PID, step_id=step_id)

    wait_for(lambda: coordinator._world_ready())
    first = claim()
    bad = step_msg(PLAN.steps[first.id])
    bad.op = 7
    refused = operator.call(ExecuteStep, robot_id='r1', plan_id=PID, step=bad)
    assert not refused.accepted and 'op' in refused.reason
    done = operator.call(ExecuteStep, robot_id='r1', plan_id=PID, step=first)
    assert done.accepted and done.block_moved
    assert report(first.id).accepted
    second = claim()
    lie = report(second.id)
    assert not lie.accepted and 'no record' in lie.reason
    assert coordinator.coordinator.progress().steps_done == 1
    reset = operator.call(ResetBuild)
    assert not reset.accepted and 'admin token' in reset.reason
    assert coordinator.coordinator.plan_id == PID

    heights = world.world.heights.tolist()
    executor.remove_node(world)
    world.destroy_node()
    again = WorldNode(context=context, parameter_overrides=[journal])
    executor.add_node(again)
    assert again.world is not None and again.world.heights.tolist() == heights
    assert again.world.done_by == {first.id: 'r1'}


def test_a_world_journal_of_another_shape_stops_the_world_with_one_line(ros_env, tmp_path):
    path = tmp_path / 'world.sqlite'
    world = World(*PLAN.shape, PLAN.entries)
    world.adopt_plan(PID, PLAN.steps)
    assert perform_step(world, 'r1', PLAN.steps[0]).error is None
    journal = WorldJournal(path)
    journal.save('plan', plan_to_dict(PLAN))
    journal.save('world', dict(world.snapshot(), done_by={'0': 'r1'}))  # an older shape
    journal.close()
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(TermesInputError,
                           match=f'world journal {path}: not a world snapshot of this version'):
            WorldNode(context=context, parameter_overrides=[Parameter('journal', value=str(path))])
    finally:
        rclpy.try_shutdown(context=context)


def test_the_observer_checks_the_order_from_the_worlds_record(ros_env):
    steps = len(PLAN.steps)
    later, first = next((s, preds[0]) for s, preds in enumerate(block_predecessors(PLAN)) if preds)
    context = rclpy.Context()
    rclpy.init(context=context)
    observer = TeamObserver([], context=context)
    try:
        observer._on_plan(plan_msg(PLAN, PID, 'test', 1, 'dag', 1))

        def violations(order):
            observer._on_world(WorldState(plan_id=PID, heights=height_map(PLAN.target),
                                          done_steps=order, done_by=['r1'] * len(order)))
            return observer.rule_observer().rule_violations()
        assert violations(list(range(steps))) == []
        early = [s for s in range(steps) if s != first] + [first]
        assert f'step {later} moved its block before its predecessor {first} did' in (
            violations(early))
    finally:
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
