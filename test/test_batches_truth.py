"""The batches that are enforced are the batches published, and robot states keep their plan.

ROS-free: every re-cut of a build is a new revision of its batches; an agent that registered
before the first plan learns the plan from its assignments and keeps it after the build.
Over DDS: the coordinator publishes its live batches in one latched message, so a subscriber
that starts after a re-cut gets every batch of the cut the claims follow.
"""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.parameter import Parameter
from termes_msgs.msg import Assignment as AssignmentMsg, BatchPlan
from termes_msgs.srv import ClaimStep, ExecuteStep, RegisterRobot, ReportStep

from termes_ros.fleet.agent import Agent, LocalCoordinatorLink
from termes_ros.fleet.coordinator import Coordinator
from termes_ros.fleet.driver import local_world_link, perform_step, SimulatedDriver
from termes_ros.fleet.status import RobotMode
from termes_ros.fleet.world import World
from termes_ros.nodes import common
from termes_ros.nodes.convert import batches_of, duration_msg, step_of
from termes_ros.nodes.coordinator import CoordinatorNode
from termes_ros.nodes.planner import PlannerNode
from termes_ros.nodes.world import WorldNode
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import PAPER, paper_batch_end, paper_batches, plan_index
from termes_ros.planning.structure import load_structure
from test_faults_ros_requests import wait_for
from test_nodes_graph import spinning

CASTLE = make_plan(load_structure('castle'))


def _recut(plan, planned: int, opened: int, robots: int) -> list[list[int]]:
    """The batches of ``plan`` cut for ``planned`` robots before batch ``opened`` and for
    ``robots`` from it on: what a coordinator enforces after one re-cut."""
    before = paper_batches(plan, planned)[:opened]
    start, index, out = before[-1][-1] + 1 if before else 0, plan_index(plan), list(before)
    while start < len(plan.steps):
        end = paper_batch_end(index, start, robots)
        out.append(list(range(start, end)))
        start = end
    return out


def test_every_recut_is_a_new_revision_of_the_batches():
    coord = Coordinator()
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    assert coord.build.cut == (0, 1)
    assert coord.build.batches == paper_batches(CASTLE, 1)
    world = World(len(CASTLE.target), len(CASTLE.target[0]), CASTLE.entries)
    sessions = {rid: coord.register(rid).session for rid in ('r0', 'r1', 'r2')}
    step = coord.claim('r0', sessions['r0'], 1).step
    assert perform_step(world, 'r0', step).block_moved
    assert coord.report('r0', sessions['r0'], 2, step.id, True).accepted
    assert coord.build.cut == (1, 3)
    batches = coord.build.batches
    assert batches == _recut(CASTLE, 1, 1, 3) != paper_batches(CASTLE, 1)
    assert all(coord.build.batch_of(sid) == b for b, ids in enumerate(batches) for sid in ids)
    batches[1].append(-1)
    assert coord.build.batches != batches, 'batches must be a copy'


def test_an_agent_registered_before_the_plan_keeps_its_plan_id_when_finished():
    coord = Coordinator()
    world = World(len(CASTLE.target), len(CASTLE.target[0]), CASTLE.entries)
    states = []
    agent = Agent(LocalCoordinatorLink(coord, 'r1'),
                  SimulatedDriver(local_world_link(world, 'r1')), states.append,
                  sleep=lambda s: None)
    agent.work_once()
    assert agent.state.plan_id == '' and agent.state.mode == RobotMode.WAITING
    assert coord.load_plan(CASTLE, 1, PAPER).accepted
    for _ in range(2 * len(CASTLE.steps) + 2):
        agent.work_once()
    assert coord.finished and agent.state.mode == RobotMode.FINISHED
    assert agent.state.plan_id == plan_id(CASTLE)
    working = [s for s in states if s.mode == RobotMode.WORKING]
    assert working and all(s.plan_id == plan_id(CASTLE) for s in working)


@pytest.fixture
def team_graph(ros_env):
    """Planner (castle on mst, cut for 2 robots, paper rules), coordinator (long leases) and
    world spinning."""
    yield from spinning(lambda context: [
        PlannerNode(context=context, parameter_overrides=[
            Parameter('structure', value='castle'), Parameter('robots', value=2),
            Parameter('tree', value='mst'), Parameter('rules', value='paper')]),
        CoordinatorNode(context=context, parameter_overrides=[
            Parameter('lease_seconds', value=60.0)]),
        WorldNode(context=context)])


def test_a_late_subscriber_gets_every_live_batch_after_a_recut(team_graph):
    context, executor = team_graph
    client = rclpy.create_node('batches_client', context=context)
    heard: list[BatchPlan] = []
    client.create_subscription(BatchPlan, common.BATCHES_TOPIC, heard.append, common.latched(1))
    executor.add_node(client)

    def call(srv, name, **fields):
        c = client.create_client(srv, name)
        assert c.wait_for_service(timeout_sec=10)
        return c.call(srv.Request(**fields), timeout_sec=10)

    sessions = {rid: call(RegisterRobot, common.REGISTER_SERVICE, robot_id=rid).session
                for rid in ('r1', 'r2', 'r3')}
    wait_for(lambda: heard and heard[-1].plan_id == plan_id(CASTLE))
    assert heard[-1].revision == 0 and heard[-1].robots == 2
    assert batches_of(heard[-1]) == paper_batches(CASTLE, 2)
    request = 0
    assigned_batches = {}
    while not heard[-1].revision:
        request += 1
        claim = call(ClaimStep, common.CLAIM_SERVICE, robot_id='r1', session=sessions['r1'],
                     request_id=request, max_wait=duration_msg(0.5)).assignment
        if claim.status != AssignmentMsg.STATUS_ASSIGNED:
            time.sleep(0.05)
            continue
        assert call(ExecuteStep, common.WORLD_STEP_SERVICE, robot_id='r1', request_id=request,
                    step=claim.step).block_moved
        request += 1
        assert call(ReportStep, common.REPORT_SERVICE, robot_id='r1', session=sessions['r1'],
                    request_id=request, step_id=claim.step.id,
                    outcome=ReportStep.Request.OUTCOME_DONE).accepted
        assigned_batches[claim.step.id] = claim.batch
        time.sleep(0.2)
    recut = heard[-1]
    assert recut.robots == 3 and recut.current_batch >= 1
    expected = _recut(CASTLE, 2, recut.current_batch, 3)
    assert expected != paper_batches(CASTLE, 2)

    late = rclpy.create_node('late_subscriber', context=context)
    late_heard: list[BatchPlan] = []
    late.create_subscription(BatchPlan, common.BATCHES_TOPIC, late_heard.append,
                             common.latched(1))
    executor.add_node(late)
    wait_for(lambda: late_heard)
    assert len(late_heard) == 1 and late_heard[0].revision == recut.revision
    assert batches_of(late_heard[0]) == expected
    assert [b.count for b in late_heard[0].batches] == [len(expected)] * len(expected)

    request += 1
    claim = call(ClaimStep, common.CLAIM_SERVICE, robot_id='r1', session=sessions['r1'],
                 request_id=request, max_wait=duration_msg(2.0)).assignment
    assert claim.status == AssignmentMsg.STATUS_ASSIGNED
    batch_of = {sid: b for b, ids in enumerate(expected) for sid in ids}
    assert claim.batch == batch_of[step_of(claim.step).id] >= recut.current_batch
    assert all(batch_of[sid] == b for sid, b in assigned_batches.items())
    late.destroy_node()
    client.destroy_node()
