"""Conversions between termes_msgs messages and the ROS-free types of the planning core (plan,
step, grid) and of the fleet (assignments, progress, robot state, status enums, durations).

Enums travel as uint8 constants; each table below maps one fleet enum to its message constants,
and decoding an unknown code raises TermesInputError. Seconds travel as
builtin_interfaces Duration and Time.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, TypeVar

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from termes_msgs.msg import ActionCount, Assignment as AssignmentMsg, BatchPlan, Cell as CellMsg
from termes_msgs.msg import HeightMap, Plan as PlanMsg, PlanProgress, PlanStats, RobotMotion
from termes_msgs.msg import RobotPart as RobotPartMsg, RobotState, ScheduleRevision
from termes_msgs.msg import Step as StepMsg, StepBatch, TreeEdge

from termes_ros.fleet.agent import AgentState
from termes_ros.fleet.coordinator import Assignment, Progress
from termes_ros.fleet.graph_robot import Count
from termes_ros.fleet.graph_run import Phase, Revision
from termes_ros.fleet.health import Health
from termes_ros.fleet.status import BuildState, ClaimStatus, RobotMode
from termes_ros.fleet.world import Motion, RETIRE
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import ADD, Cell, check_grid_shape, Plan, plan_id, REMOVE, Step
from termes_ros.planning.reschedule import RobotPart, RobotParts
from termes_ros.planning.schedule import DAG, PAPER

RULES_CODES = {PAPER: PlanMsg.RULES_PAPER, DAG: PlanMsg.RULES_DAG}
PHASE_CODES = {Phase.GATHERING: ScheduleRevision.PHASE_GATHERING,
               Phase.RUNNING: ScheduleRevision.PHASE_RUNNING,
               Phase.DRAINING: ScheduleRevision.PHASE_DRAINING,
               Phase.FINISHED: ScheduleRevision.PHASE_FINISHED,
               Phase.STUCK: ScheduleRevision.PHASE_STUCK}
REVISION_ROBOTS_MAX = 1024
"""Most robots a revision message may name (the coordinator registers no more)."""
STATUS_CODES = {ClaimStatus.ASSIGNED: AssignmentMsg.STATUS_ASSIGNED,
                ClaimStatus.WAIT: AssignmentMsg.STATUS_WAIT,
                ClaimStatus.FINISHED: AssignmentMsg.STATUS_FINISHED,
                ClaimStatus.NO_PLAN: AssignmentMsg.STATUS_NO_PLAN}
BUILD_STATE_CODES = {BuildState.WAITING_FOR_PLAN: PlanProgress.STATE_WAITING_FOR_PLAN,
                     BuildState.BUILDING: PlanProgress.STATE_BUILDING,
                     BuildState.FINISHED: PlanProgress.STATE_FINISHED,
                     BuildState.REFUSED_PLAN: PlanProgress.STATE_REFUSED_PLAN}
MODE_CODES = {RobotMode.STARTING: RobotState.MODE_STARTING,
              RobotMode.IDLE: RobotState.MODE_IDLE,
              RobotMode.WAITING: RobotState.MODE_WAITING,
              RobotMode.WORKING: RobotState.MODE_WORKING,
              RobotMode.FINISHED: RobotState.MODE_FINISHED,
              RobotMode.FAILED: RobotState.MODE_FAILED}
MOTION_CODES = {'move': RobotMotion.KIND_MOVE, 'leave': RobotMotion.KIND_LEAVE,
                'pick_up': RobotMotion.KIND_PICK_UP, 'drop': RobotMotion.KIND_DROP,
                RETIRE: RobotMotion.KIND_RETIRE}

_Value = TypeVar('_Value')


def decode(codes: dict[_Value, int], code: int, what: str) -> _Value:
    """The value whose message constant in ``codes`` is ``code``; TermesInputError if none."""
    for value, known in codes.items():
        if known == code:
            return value
    raise TermesInputError(f'unknown {what} code {code}')


# -- time ------------------------------------------------------------------------------------


_INT32 = 2 ** 31


def _split_seconds(seconds: float) -> tuple[int, int]:
    """(whole seconds rounded down, nanoseconds 0..999999999), the seconds held in int32
    (saturated, infinities included); TermesInputError for NaN."""
    if math.isnan(seconds):
        raise TermesInputError('a duration or time must be a number, got nan')
    seconds = min(max(seconds, -2.0 * _INT32), 2.0 * _INT32)
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    if not -_INT32 <= sec < _INT32:
        return (_INT32 - 1, 999_999_999) if sec > 0 else (-_INT32, 0)
    return sec, nanosec


def duration_msg(seconds: float) -> Duration:
    """``seconds`` (any sign; saturated at the int32 range of its seconds) as a Duration."""
    sec, nanosec = _split_seconds(seconds)
    return Duration(sec=sec, nanosec=nanosec)


def time_msg(seconds: float) -> Time:
    """Seconds since the epoch as a Time stamp."""
    sec, nanosec = _split_seconds(seconds)
    return Time(sec=sec, nanosec=nanosec)


def seconds_of(msg: Duration | Time) -> float:
    """A Duration or Time as seconds."""
    return msg.sec + msg.nanosec * 1e-9


# -- planning types --------------------------------------------------------------------------


def cell_msg(cell: Sequence[int]) -> CellMsg:
    """A (row, col) cell as a message."""
    return CellMsg(row=int(cell[0]), col=int(cell[1]))


def cell_of(msg: CellMsg) -> Cell:
    """A Cell message as a (row, col) tuple."""
    return (msg.row, msg.col)


def motion_msg(motion: Motion) -> RobotMotion:
    """A world :class:`~termes_ros.fleet.world.Motion` as a message."""
    msg = RobotMotion(robot_id=motion.robot_id, kind=MOTION_CODES[motion.kind],
                      src_on_grid=motion.src is not None, dst_on_grid=motion.dst is not None,
                      start=time_msg(motion.start), end=time_msg(motion.end))
    if motion.src is not None:
        msg.src = cell_msg(motion.src)
    if motion.dst is not None:
        msg.dst = cell_msg(motion.dst)
    return msg


def motion_of(msg: RobotMotion) -> Motion:
    """A RobotMotion message as a Motion; TermesInputError for an unknown kind."""
    return Motion(msg.robot_id, decode(MOTION_CODES, msg.kind, 'motion kind'),
                  cell_of(msg.src) if msg.src_on_grid else None,
                  cell_of(msg.dst) if msg.dst_on_grid else None,
                  seconds_of(msg.start), seconds_of(msg.end))


def step_msg(step: Step) -> StepMsg:
    """A plan step as a message."""
    return StepMsg(id=step.id, wave=step.wave, op=StepMsg.OP_ADD if step.op == ADD
                   else StepMsg.OP_REMOVE, cell=cell_msg(step.cell),
                   path=[cell_msg(c) for c in step.path])


def step_of(msg: StepMsg) -> Step:
    """A Step message as a plan step."""
    if msg.op not in (StepMsg.OP_ADD, StepMsg.OP_REMOVE):
        raise TermesInputError(f'step {msg.id} has unknown op {msg.op}')
    return Step(msg.id, msg.wave, ADD if msg.op == StepMsg.OP_ADD else REMOVE, cell_of(msg.cell),
                tuple(cell_of(c) for c in msg.path))


def height_map(matrix: Sequence[Sequence[int]], stamp: Optional[object] = None) -> HeightMap:
    """A matrix of heights as a row-major HeightMap."""
    out = HeightMap(rows=len(matrix), cols=len(matrix[0]) if len(matrix) else 0,
                    heights=[int(v) for row in matrix for v in row])
    if stamp is not None:
        out.header.stamp = stamp
    return out


def matrix_of(msg: HeightMap) -> list[list[int]]:
    """A HeightMap as a list of rows; TermesInputError if its size does not match or is past
    the grid limit (checked first, in O(1))."""
    check_grid_shape(msg.rows, msg.cols, len(msg.heights), 'height map')
    values = list(msg.heights)
    return [values[r * msg.cols:(r + 1) * msg.cols] for r in range(msg.rows)]


def plan_msg(plan: Plan, plan_id: str, structure_name: str, robots: int, rules: str,
             batches: int, stamp: Optional[object] = None) -> PlanMsg:
    """The whole plan, with the robot count and rules (``paper`` or ``dag``) it is to be run
    under, as a message; TermesInputError for other rules."""
    if rules not in RULES_CODES:
        raise TermesInputError(f'rules must be paper or dag, got {rules!r}')
    stats = plan.stats()
    out = PlanMsg(plan_id=plan_id, structure_name=structure_name,
                  structure=height_map(plan.structure), pad=plan.pad,
                  target=height_map(plan.target),
                  entries=[cell_msg(c) for c in plan.entries],
                  tree=str(plan.extra.get('tree', '')),
                  tree_edges=[TreeEdge(child=cell_msg(p[:2]), parent=cell_msg(p[2:]))
                              for p in plan.parent],
                  steps=[step_msg(s) for s in plan.steps], robots=robots,
                  rules=RULES_CODES[rules],
                  stats=PlanStats(steps=stats['steps'], waves=stats['waves'],
                                  score=stats['score'],
                                  pickups_dropoffs=stats['pickups_dropoffs'],
                                  blocks=stats['blocks'], batches=batches))
    if stamp is not None:
        out.header.stamp = stamp
    return out


def plan_of(msg: PlanMsg) -> Plan:
    """A Plan message as a plan (TermesInputError if its grids do not fit together)."""
    target = matrix_of(msg.target)
    if not target:
        raise TermesInputError('plan message has an empty target')
    rows, cols = len(target), len(target[0])
    cells = [cell_of(c) for c in msg.entries]
    cells += [cell_of(s.cell) for s in msg.steps]
    for cell in cells:
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise TermesInputError(f'plan message cell {list(cell)} is outside the '
                                   f'{rows}x{cols} grid')
    parent = [cell_of(e.child) + cell_of(e.parent) for e in msg.tree_edges]
    return Plan(matrix_of(msg.structure), msg.pad, target, cells[:len(msg.entries)], parent,
                [step_of(s) for s in msg.steps], msg.stats.score, {'tree': msg.tree})


def verified_plan_of(msg: PlanMsg) -> Plan:
    """:func:`plan_of`, also refusing (TermesInputError) a plan whose content does not hash to
    its ``plan_id``: what the world and the coordinator adopt."""
    plan = plan_of(msg)
    if plan_id(plan) != msg.plan_id:
        raise TermesInputError(f'its content hashes to {plan_id(plan)}')
    return plan


def batch_msg(plan_id: str, index: int, count: int, steps: Sequence[Step],
              stamp: Optional[object] = None) -> StepBatch:
    """One batch of the schedule as a message."""
    out = StepBatch(plan_id=plan_id, index=index, count=count, steps=[step_msg(s) for s in steps])
    if stamp is not None:
        out.header.stamp = stamp
    return out


def batch_plan_msg(plan: Optional[Plan], plan_id: str, rules: str,
                   batches: Sequence[Sequence[int]], revision: int, robots: int,
                   current_batch: int, stamp: Optional[object] = None) -> BatchPlan:
    """Every batch in force (lists of step ids of ``plan``) in one message; ``plan`` None (and
    no batches) after a reset. O(steps)."""
    out = BatchPlan(plan_id=plan_id, rules=RULES_CODES.get(rules, BatchPlan.RULES_NONE),
                    revision=revision, robots=robots, current_batch=current_batch,
                    batches=[batch_msg(plan_id, index, len(batches),
                                       [plan.steps[i] for i in ids], stamp)
                             for index, ids in enumerate(batches)])
    if stamp is not None:
        out.header.stamp = stamp
    return out


def batches_of(msg: BatchPlan) -> list[list[int]]:
    """The step ids of every batch of a BatchPlan message; TermesInputError when its batches
    are out of order or disagree with it on the plan or the count."""
    for index, batch in enumerate(msg.batches):
        if batch.index != index or batch.count != len(msg.batches) or batch.plan_id != msg.plan_id:
            raise TermesInputError(f'batch {index} of plan {msg.plan_id} says index '
                                   f'{batch.index} of {batch.count}, plan {batch.plan_id}')
    return [[step.id for step in batch.steps] for batch in msg.batches]


def rules_of(msg: PlanMsg) -> str:
    """The rules a Plan message is to be run under (``paper`` or ``dag``); TermesInputError for
    an unknown code."""
    return decode(RULES_CODES, msg.rules, 'rules')


# -- fleet types -----------------------------------------------------------------------------


def step_id_msg(step_id: Optional[int]) -> int:
    """A step id for RobotState (None: RobotState.NO_STEP)."""
    return RobotState.NO_STEP if step_id is None else step_id


def step_id_of(value: int) -> Optional[int]:
    """A RobotState step id field (RobotState.NO_STEP: None)."""
    return None if value == RobotState.NO_STEP else value


def assignment_msg(assignment: Assignment) -> AssignmentMsg:
    """The answer to a claim as a message."""
    out = AssignmentMsg(accepted=assignment.accepted, reason=assignment.reason,
                        status=STATUS_CODES[assignment.status], plan_id=assignment.plan_id,
                        batch=assignment.batch)
    if assignment.step is not None:
        out.step = step_msg(assignment.step)
    return out


def assignment_of(msg: AssignmentMsg) -> Assignment:
    """An Assignment message as the fleet's answer; an unknown status reads as ``wait`` (ask
    again), and the step is only read when assigned."""
    try:
        status = decode(STATUS_CODES, msg.status, 'claim status')
    except TermesInputError:
        status = ClaimStatus.WAIT
    step = step_of(msg.step) if status == ClaimStatus.ASSIGNED else None
    return Assignment(msg.accepted, msg.reason, status, msg.plan_id, step, msg.batch)


def progress_msg(progress: Progress, stamp: Optional[object] = None) -> PlanProgress:
    """The coordinator's figures as a PlanProgress message."""
    out = PlanProgress(state=BUILD_STATE_CODES[progress.state], detail=progress.detail,
                       plan_id=progress.plan_id,
                       rules=RULES_CODES.get(progress.rules, PlanProgress.RULES_NONE),
                       current_batch=progress.current_batch,
                       batches_total=progress.batches_total, steps_done=progress.steps_done,
                       steps_in_progress=progress.steps_in_progress,
                       steps_total=progress.steps_total, percent_done=progress.percent_done,
                       blocks_placed=progress.blocks_placed,
                       blocks_removed=progress.blocks_removed,
                       robots_active=progress.robots_active,
                       steps_reclaimed=progress.steps_reclaimed,
                       elapsed=duration_msg(progress.elapsed_seconds),
                       eta=duration_msg(progress.eta_seconds), bodies=progress.bodies,
                       revisions=progress.revisions)
    if stamp is not None:
        out.header.stamp = stamp
    return out


def progress_of(msg: PlanProgress) -> Progress:
    """A PlanProgress message as the coordinator's figures (TermesInputError for an unknown
    state or rules code); a negative ETA reads as -1 (unknown)."""
    rules = ('' if msg.rules == PlanProgress.RULES_NONE
             else decode(RULES_CODES, msg.rules, 'rules'))
    eta = seconds_of(msg.eta)
    return Progress(decode(BUILD_STATE_CODES, msg.state, 'build state'), msg.detail,
                    msg.plan_id, rules, msg.current_batch, msg.batches_total, msg.steps_done,
                    msg.steps_in_progress, msg.steps_total, msg.blocks_placed,
                    msg.blocks_removed, msg.robots_active, msg.steps_reclaimed,
                    seconds_of(msg.elapsed), eta if eta >= 0 else -1.0, msg.bodies,
                    msg.revisions)


def revision_msg(revision: Revision, stamp: Optional[object] = None) -> ScheduleRevision:
    """A schedule revision as a ScheduleRevision message."""
    parts = revision.parts.parts if revision.parts is not None else ()
    out = ScheduleRevision(
        plan_id=revision.plan_id, epoch=revision.epoch, number=revision.number,
        phase=PHASE_CODES[revision.phase], detail=revision.detail,
        robot_ids=list(revision.robots), gone=list(revision.gone),
        makespan=revision.parts.makespan if revision.parts is not None else 0,
        parts=[RobotPartMsg(step_ids=list(p.steps), wait_action=[w[0] for w in p.waits],
                            wait_slot=[w[1] for w in p.waits],
                            wait_index=[w[2] for w in p.waits]) for p in parts])
    if stamp is not None:
        out.header.stamp = stamp
    return out


def revision_of(msg: ScheduleRevision, steps_total: int) -> Revision:
    """A ScheduleRevision message as a revision of a plan of ``steps_total`` steps, checked:
    TermesInputError for an unknown phase, parts that do not match the robots, a step id
    outside the plan, a wait on a slot that does not exist or arrays of unequal length."""
    phase = decode(PHASE_CODES, msg.phase, 'schedule phase')
    robots = len(msg.robot_ids)
    if robots > REVISION_ROBOTS_MAX or len(msg.gone) > REVISION_ROBOTS_MAX:
        raise TermesInputError(f'a revision names at most {REVISION_ROBOTS_MAX} robots')
    if phase == Phase.RUNNING and len(msg.parts) != robots:
        raise TermesInputError(f'{len(msg.parts)} parts for {robots} robots')
    parts = []
    for p in msg.parts:
        if not len(p.wait_action) == len(p.wait_slot) == len(p.wait_index):
            raise TermesInputError('wait arrays of unequal length')
        if any(sid >= steps_total for sid in p.step_ids):
            raise TermesInputError(f'a step id beyond the plan (0..{steps_total - 1})')
        if any(slot >= robots for slot in p.wait_slot):
            raise TermesInputError(f'a wait on a slot beyond the robots (0..{robots - 1})')
        parts.append(RobotPart(tuple(p.step_ids), tuple(zip(p.wait_action, p.wait_slot,
                                                            p.wait_index))))
    return Revision(msg.plan_id, msg.epoch, msg.number, phase, tuple(msg.robot_ids),
                    RobotParts(tuple(parts), msg.makespan) if parts else None,
                    tuple(msg.gone), msg.detail)


def count_msg(count: Count, stamp: Optional[object] = None) -> ActionCount:
    """A robot's count of completed actions as an ActionCount message."""
    out = ActionCount(robot_id=count.robot_id, epoch=count.epoch, number=count.number,
                      done=count.done, stopped=count.stopped, stranded=count.stranded,
                      world_actions=count.world_actions)
    if stamp is not None:
        out.header.stamp = stamp
    return out


def count_of(msg: ActionCount) -> Count:
    """An ActionCount message as a robot's count."""
    return Count(msg.robot_id, msg.epoch, msg.number, msg.done, msg.stopped, msg.stranded,
                 msg.world_actions)


def robot_state_msg(robot_id: str, state: AgentState, stamp: Optional[object] = None
                    ) -> RobotState:
    """What an agent publishes about its robot, as a RobotState message."""
    out = RobotState(robot_id=robot_id, mode=MODE_CODES[state.mode], detail=state.detail,
                     plan_id=state.plan_id, on_grid=state.cell is not None,
                     height=state.height, carrying_block=state.carrying,
                     step_id=step_id_msg(state.step_id), batch=state.batch,
                     step_started=time_msg(state.step_started),
                     last_step_id=step_id_msg(state.last_step_id),
                     last_step_started=time_msg(state.last_step_started),
                     last_step_finished=time_msg(state.last_step_finished),
                     steps_done=state.steps_done)
    if state.cell is not None:
        out.cell = cell_msg(state.cell)
    if stamp is not None:
        out.header.stamp = stamp
    return out


def diagnostics_msg(healths: Sequence[Health], hardware_id: str,
                    stamp: Optional[object] = None) -> DiagnosticArray:
    """Health reports as one /diagnostics message (levels keep their numbers)."""
    out = DiagnosticArray(status=[
        DiagnosticStatus(level=bytes([int(h.level)]), name=h.name, message=h.message,
                         hardware_id=hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in h.values.items()])
        for h in healths])
    if stamp is not None:
        out.header.stamp = stamp
    return out
