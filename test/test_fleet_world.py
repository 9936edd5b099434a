"""The world (ROS-free): physical actions by the simulator's physics; whole steps; agents."""

from __future__ import annotations

import numpy as np
import pytest

from termes_ros.fleet.agent import Agent, LocalCoordinatorLink
from termes_ros.fleet.coordinator import Coordinator
from termes_ros.fleet.driver import (driver_calls, local_world_link, NO_ANSWER, perform_step,
                                     SimulatedDriver, StepOutcome)
from termes_ros.fleet.status import RobotMode
from termes_ros.fleet.world import Outcome, World
from termes_ros.planning.plan import Step
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import PAPER
from termes_ros.planning.structure import load_structure

CASTLE = make_plan(load_structure('castle'))


def _world(plan=CASTLE) -> World:
    return World(*plan.shape, plan.entries)


def test_every_plan_step_is_accepted_in_order():
    world = _world()
    for step in CASTLE.steps:
        assert perform_step(world, 'r1', step).error is None
    assert world.heights.tolist() == CASTLE.target
    assert world.refused == 0
    assert world.dropped - world.picked_up == CASTLE.blocks


def test_illegal_actions_are_refused_and_change_nothing():
    world = _world()
    entry = CASTLE.entries[0]
    far = (CASTLE.shape[0] - 1, CASTLE.shape[1] - 1)
    answers = [
        world.move('r1', far),
        world.move('r1', (-1, 0)),
        world.leave('r1'),
        world.drop('r1', entry),
        world.pick_up('r1', entry),
        world.drop('r1', None, reservoir=True),
    ]
    for out in answers:
        assert not out.accepted and out.reason
        assert out.cell is None and not out.carrying
    assert world.refused == len(answers) and world.accepted == 0
    assert not world.heights.any()


def test_a_step_that_cannot_be_done_stops_at_the_refused_action():
    world = _world()
    removal = next(s for s in CASTLE.steps if s.op == 'remove')
    out = perform_step(world, 'r1', removal)
    assert out.error and not out.block_moved
    assert not world.heights.any() and world.refused == 1


@pytest.mark.parametrize('op', ['add', 'remove'])
def test_driver_calls_move_the_block_once(op):
    step = Step(0, 1 if op == 'add' else 2, op, (0, 2), ((0, 0), (0, 1)))
    actions, block = driver_calls(step)
    names = [name for name, _ in actions]
    assert names.count('drop') + names.count('pick_up') == 2
    assert actions[block][1].get('cell') == (0, 2)
    assert actions[-1][0] == ('leave' if op == 'add' else 'drop')


def test_a_paper_team_of_agents_builds_in_process():
    coord = Coordinator()
    coord.load_plan(CASTLE, 3, PAPER)
    world = _world()
    states = []
    agents = [Agent(LocalCoordinatorLink(coord, f'r{i}'),
                    SimulatedDriver(local_world_link(world, f'r{i}')), states.append,
                    sleep=lambda s: None) for i in range(3)]
    for _ in range(10 * len(CASTLE.steps)):
        if coord.finished:
            break
        for agent in agents:
            agent.work_once()
    assert coord.finished and world.refused == 0
    assert world.heights.tolist() == CASTLE.target
    finished = [s.last_step_id for s in states
                if s.mode == 'idle' and s.last_step_id is not None]
    assert sorted(set(finished)) == list(range(len(CASTLE.steps)))


def test_an_agent_whose_step_is_refused_reports_it_and_goes_home():
    coord = Coordinator()
    coord.load_plan(CASTLE, 1, PAPER)
    world = _world()
    world.heights[CASTLE.steps[0].cell] = 5
    driver = SimulatedDriver(local_world_link(world, 'r1'))
    agent = Agent(LocalCoordinatorLink(coord, 'r1'), driver, lambda s: None, sleep=lambda s: None)
    agent.work_once()
    assert world.refused >= 1
    assert agent.state.mode != RobotMode.FAILED
    assert agent.state.cell is None and not agent.state.carrying
    assert coord.progress().steps_done == 0
    assert np.count_nonzero(world.heights) == 1


def test_an_agent_that_gets_no_answer_leaves_the_step_to_reconciliation():
    coord = Coordinator()
    coord.load_plan(CASTLE, 1, PAPER)
    world = _world()

    class LostAnswer(SimulatedDriver):
        """Performs the step in the world, but the answer never comes back."""

        def run_step(self, step):
            perform_step(world, 'r1', step)
            return StepOutcome(NO_ANSWER, False, Outcome(False, NO_ANSWER, None, 0, False))

    states = []
    agent = Agent(LocalCoordinatorLink(coord, 'r1'), LostAnswer(local_world_link(world, 'r1')),
                  states.append, sleep=lambda s: None)
    agent.work_once()
    assert agent.session == '' and all(s.last_step_id is None for s in states)
    assert coord.progress().steps_done == 0
    agent.work_once()
    coord.expire_leases(lambda: world.heights.tolist())
    assert coord.progress().steps_done == 1 and coord.progress().steps_reclaimed == 1
