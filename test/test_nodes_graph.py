"""The nodes in one process over real DDS: latched plan and batches, services with reasons."""

from __future__ import annotations

import itertools
import time

import needs_ros  # noqa: F401 - skips this module without rclpy and termes_msgs
import pytest
import rclpy
from rclpy.parameter import Parameter
from termes_msgs.msg import Assignment
from termes_msgs.srv import ClaimStep, ExecuteStep, RegisterRobot, ReportStep, WorldAction

from spin_thread import SpinThread
from termes_ros.nodes import common
from termes_ros.nodes.convert import cell_msg, duration_msg, seconds_of, step_msg, step_of
from termes_ros.nodes.coordinator import CoordinatorNode
from termes_ros.nodes.observer import TeamObserver
from termes_ros.nodes.planner import PlannerNode
from termes_ros.nodes.world import WorldNode
from termes_ros.planning.plan import plan_id
from termes_ros.planning.schedule import paper_batches


def spinning(make_nodes):
    """Yield (context, executor) with the nodes ``make_nodes(context)`` spinning in a thread of
    their own; all shut down afterwards. The body of graph fixtures."""
    spin = SpinThread(make_nodes)
    try:
        yield spin.context, spin.executor
    finally:
        spin.stop()


@pytest.fixture(params=['paper'])
def graph(ros_env, request):
    """A context with planner (castle, 2 robots, the param's rules), coordinator and world
    spinning in a thread."""
    yield from spinning(lambda context: [
        PlannerNode(context=context, parameter_overrides=[
            Parameter('structure', value='castle'), Parameter('robots', value=2),
            Parameter('rules', value=request.param)]),
        CoordinatorNode(context=context), WorldNode(context=context)])


def _wait(condition, seconds=15.0):
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.05)


def test_a_late_joiner_gets_the_plan_and_every_batch(graph):
    context, executor = graph
    time.sleep(1.0)
    observer = TeamObserver(['robot1'], context=context)
    executor.add_node(observer)
    _wait(lambda: observer.plan is not None and observer.batches_complete)
    assert plan_id(observer.plan) == observer.plan_msg.plan_id
    assert observer.batch_count == len(paper_batches(observer.plan, 2))
    assert observer.plan_msg.stats.steps == len(observer.plan.steps)


def _caller(context, executor):
    client = rclpy.create_node('test_client', context=context)
    executor.add_node(client)

    def call(srv, name, **fields):
        c = client.create_client(srv, name)
        assert c.wait_for_service(timeout_sec=10)
        return c.call(srv.Request(**fields), timeout_sec=10)
    return client, call


@pytest.mark.parametrize('graph', ['dag'], indirect=True)
def test_the_world_service_refuses_a_collision_and_publishes_motions(graph):
    context, executor = graph
    client, call = _caller(context, executor)
    observer = TeamObserver([], context=context)
    executor.add_node(observer)
    _wait(lambda: observer.plan is not None and observer.world is not None
          and observer.world.collisions_modelled)
    entry = observer.plan.entries[0]
    move = WorldAction.Request.ACTION_MOVE
    first = call(WorldAction, common.WORLD_ACTION_SERVICE, robot_id='r1', request_id=1,
                 action=move, cell=cell_msg(entry), duration=duration_msg(0.2))
    assert first.accepted and first.on_grid
    second = call(WorldAction, common.WORLD_ACTION_SERVICE, robot_id='r2', request_id=1,
                  action=move, cell=cell_msg(entry))
    assert not second.accepted and second.reason.startswith('collision:')
    # under dag rules the coordinator may take r1 off meanwhile (it holds no lease): a retire
    _wait(lambda: observer.world.collisions_refused == 1
          and observer.bodies.report().total == 0
          and [m.kind for m in observer.bodies.motions if m.kind != 'retire'] == ['move'])
    client.destroy_node()


def test_services_answer_with_ids_and_reasons(graph):
    context, executor = graph
    client, call = _caller(context, executor)
    request_ids = itertools.count(1)

    ghost = call(ClaimStep, common.CLAIM_SERVICE, robot_id='ghost', session='x',
                 request_id=1).assignment
    assert not ghost.accepted and 'unknown robot' in ghost.reason
    reg = call(RegisterRobot, common.REGISTER_SERVICE, robot_id='r1')
    assert reg.accepted and reg.session and seconds_of(reg.lease) > 0
    _wait(lambda: call(ClaimStep, common.CLAIM_SERVICE, robot_id='r1', session=reg.session,
                       request_id=next(request_ids),
                       max_wait=duration_msg(0.5)).assignment.status
          == Assignment.STATUS_ASSIGNED)
    claim = call(ClaimStep, common.CLAIM_SERVICE, robot_id='r1', session=reg.session,
                 request_id=next(request_ids)).assignment
    assert claim.accepted and claim.plan_id and claim.status == Assignment.STATUS_ASSIGNED
    wrong = call(ReportStep, common.REPORT_SERVICE, robot_id='r1', session=reg.session,
                 request_id=next(request_ids), step_id=claim.step.id + 1,
                 outcome=ReportStep.Request.OUTCOME_DONE)
    assert not wrong.accepted and 'claimed by' in wrong.reason
    far = call(WorldAction, common.WORLD_ACTION_SERVICE, robot_id='r1', request_id=7,
               action=WorldAction.Request.ACTION_MOVE, cell=cell_msg((99, 99)))
    assert not far.accepted and 'outside the grid' in far.reason and far.request_id == 7
    done = call(ExecuteStep, common.WORLD_STEP_SERVICE, robot_id='r1', request_id=8,
                step=step_msg(step_of(claim.step)))
    assert done.accepted and done.block_moved and not done.on_grid
    report = call(ReportStep, common.REPORT_SERVICE, robot_id='r1', session=reg.session,
                  request_id=next(request_ids), step_id=claim.step.id,
                  outcome=ReportStep.Request.OUTCOME_DONE)
    assert report.accepted
    again = call(ReportStep, common.REPORT_SERVICE, robot_id='r1', session=reg.session,
                 request_id=next(request_ids), step_id=claim.step.id,
                 outcome=ReportStep.Request.OUTCOME_DONE)
    assert not again.accepted and 'already done' in again.reason
    client.destroy_node()
