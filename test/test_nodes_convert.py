"""Message conversions (no DDS): enum codes, durations, step ids, assignments, progress, states."""

from __future__ import annotations

from dataclasses import replace

import pytest
from termes_msgs.msg import Assignment as AssignmentMsg, PlanProgress, RobotState

from termes_ros.fleet.agent import AgentState
from termes_ros.fleet.coordinator import Assignment, Coordinator
from termes_ros.fleet.graph_robot import Count
from termes_ros.fleet.graph_run import Phase, Revision
from termes_ros.fleet.status import BuildState, ClaimStatus, RobotMode
from termes_ros.nodes.convert import (assignment_msg, assignment_of, BUILD_STATE_CODES,
                                      count_msg, count_of, decode, duration_msg, MODE_CODES,
                                      plan_msg, progress_msg, progress_of, revision_msg,
                                      revision_of, robot_state_msg, rules_of, RULES_CODES,
                                      seconds_of, STATUS_CODES, step_id_of, time_msg)
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.planner import make_plan
from termes_ros.planning.reschedule import schedule_rest
from termes_ros.planning.schedule import RULES

PLAN = make_plan([[2, 1], [0, 3]])


@pytest.mark.parametrize('codes, values', [(STATUS_CODES, ClaimStatus), (MODE_CODES, RobotMode),
                                           (BUILD_STATE_CODES, BuildState),
                                           (RULES_CODES, RULES)])
def test_every_value_has_its_own_code(codes, values):
    assert set(codes) == set(values)
    assert len(set(codes.values())) == len(codes)
    for value, code in codes.items():
        assert decode(codes, code, 'x') == value


def test_unknown_codes_are_refused():
    with pytest.raises(TermesInputError, match='unknown rules code 7'):
        decode(RULES_CODES, 7, 'rules')
    with pytest.raises(TermesInputError, match='paper or dag'):
        plan_msg(PLAN, 'x', 'test', 1, 'fastest', 1)


@pytest.mark.parametrize('seconds', [-1.0, -0.25, 0.0, 1e-9, 0.5, 3.0, 1234.567891])
def test_durations_and_times_keep_their_seconds(seconds):
    msg = duration_msg(seconds)
    assert 0 <= msg.nanosec < 1_000_000_000
    assert seconds_of(msg) == pytest.approx(seconds, abs=1e-9)
    if seconds >= 0:
        assert seconds_of(time_msg(1.7e9 + seconds)) == pytest.approx(1.7e9 + seconds, abs=1e-6)


def test_durations_beyond_int32_seconds_saturate():
    for big in (1e12, float('inf')):
        assert duration_msg(big).sec == 2 ** 31 - 1
        assert duration_msg(-big).sec == -2 ** 31
    with pytest.raises(TermesInputError, match='nan'):
        duration_msg(float('nan'))


def test_rules_travel_as_codes():
    for rules in RULES:
        msg = plan_msg(PLAN, 'x', 'test', 2, rules, 1)
        assert msg.rules == RULES_CODES[rules] and rules_of(msg) == rules


def test_assignments_survive_the_message():
    coord = Coordinator()
    assert coord.load_plan(PLAN, 1, 'paper').accepted
    session = coord.register('r1').session
    answers = [coord.claim('r1', session, 1), coord.claim('ghost', '', 1),
               Assignment(True, 'every step is done', ClaimStatus.FINISHED, coord.plan_id),
               Coordinator().claim('r1', '', 1)]
    assert answers[0].status == ClaimStatus.ASSIGNED and answers[0].step is not None
    for answer in answers:
        assert assignment_of(assignment_msg(answer)) == answer


def test_an_unfilled_assignment_assigns_nothing():
    answer = assignment_of(AssignmentMsg())
    assert not answer.accepted and answer.status == ClaimStatus.WAIT and answer.step is None
    assert assignment_of(AssignmentMsg(accepted=True, status=200)).status == ClaimStatus.WAIT


def test_progress_survives_the_message():
    now = [10.0]
    coord = Coordinator(clock=lambda: now[0])
    before = coord.progress()
    msg = progress_msg(before)
    assert msg.rules == PlanProgress.RULES_NONE and seconds_of(msg.eta) < 0
    assert progress_of(msg) == before
    assert coord.load_plan(PLAN, 1, 'paper').accepted
    session = coord.register('r1').session
    step = coord.claim('r1', session, 1).step
    now[0] += 1.5
    assert coord.report('r1', session, 2, step.id, True).accepted
    during = coord.progress()
    assert during.eta_seconds > 0 and during.rules == 'paper' and not during.bodies
    again = progress_of(progress_msg(during))
    assert again.elapsed_seconds == pytest.approx(during.elapsed_seconds)
    assert again.eta_seconds == pytest.approx(during.eta_seconds)
    assert (replace(again, elapsed_seconds=0.0, eta_seconds=0.0)
            == replace(during, elapsed_seconds=0.0, eta_seconds=0.0))


def test_a_dag_build_says_robots_have_bodies_and_counts_revisions():
    coord = Coordinator(gather_seconds=0.0, world=lambda: None, clock=lambda: 5.0)
    assert coord.load_plan(PLAN, 1, 'dag').accepted
    coord.register('r1')
    parts = schedule_rest(PLAN, set(), [[0] * PLAN.shape[1]] * PLAN.shape[0], 1)
    coord.adopt_revision(('r1',), parts)
    progress = coord.progress()
    assert progress.bodies and progress.revisions == 1 and progress.rules == 'dag'
    assert progress_of(progress_msg(progress)) == progress


def test_a_revision_survives_the_message_and_a_bad_one_is_refused():
    parts = schedule_rest(PLAN, set(), [[0] * PLAN.shape[1]] * PLAN.shape[0], 2)
    revision = Revision('p1', 'e1', 0, Phase.RUNNING, ('a', 'b'), parts)
    msg = revision_msg(revision)
    assert revision_of(msg, len(PLAN.steps)) == revision
    msg.parts[0].wait_slot = [7] * len(msg.parts[0].wait_slot)
    with pytest.raises(TermesInputError, match='slot'):
        revision_of(msg, len(PLAN.steps))
    with pytest.raises(TermesInputError, match='step id'):
        revision_of(revision_msg(revision), 1)
    count = Count('a', 'e1', 0, 5, True, False, 42)
    assert count_of(count_msg(count)) == count


def test_robot_states_mark_missing_steps():
    idle = robot_state_msg('r1', AgentState(mode=RobotMode.IDLE))
    assert idle.mode == RobotState.MODE_IDLE and idle.step_id == RobotState.NO_STEP
    assert step_id_of(idle.step_id) is None and step_id_of(idle.last_step_id) is None
    working = robot_state_msg('r1', AgentState(mode=RobotMode.WORKING, cell=(0, 1), step_id=0,
                                               batch=2, last_step_id=7))
    assert working.on_grid and (working.cell.row, working.cell.col) == (0, 1)
    assert step_id_of(working.step_id) == 0 and step_id_of(working.last_step_id) == 7
    assert working.batch == 2
