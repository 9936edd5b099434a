"""The unit-time model of a step and the event-level replay of a multi-robot schedule.

Time model (one move, one pickup or one drop = 1 time unit; docs/schedule.md):

- Robots wait at the reservoir, on the ground outside the grid, between steps; the ground holds
  any number of robots. A step with a path of ``L`` cells lasts ``2 L + 2`` units: 2 block
  operations and ``2 L`` moves (ground -> entry counts as a move).
- Action ``a`` of a step started at ``t`` happens during ``[t + a, t + a + 1)``, the actions
  being those of :func:`termes_ros.planning.actions.step_actions`:

  - add: ``a = 0`` pick up at the reservoir; ``1..L`` walk ground -> ``path[0]`` -> ...
    ``path[-1]``; ``L + 1`` drop on the target; ``L + 2 .. 2 L + 1`` walk back to the ground;
  - remove: ``0..L-1`` walk in; ``L`` pick up from the target; ``L + 1 .. 2 L`` walk back;
    ``2 L + 1`` drop at the reservoir.

  A root step (empty path) is the two block operations from the ground.
- A robot's position at integer time ``t`` is where it is after the actions before ``t``.
- All actions of one time unit are simultaneous: each is checked against the heights at the
  start of the unit (the physics of :mod:`termes_ros.planning.simulate`), then the block
  operations are applied together; two block operations on one cell in one unit are illegal.

Collisions (``collisions=True``, the default; the paper ignores them): at every integer time a
cell holds at most one robot; two robots may not swap along an edge in one unit (the
ground-entry edge included); a block may not be dropped on or picked up from a cell a robot
occupies at the start or the end of the unit. With ``collisions=False`` robots are ghosts to each
other (the paper's model) and only the heights are checked.

Robots of known, uneven speeds (``ticks``): time counts in ticks, :data:`TICKS` to a time unit,
and each action of robot ``r`` lasts ``ticks[r]`` ticks (:func:`action_ticks`). An action that
starts at tick ``s`` and lasts ``d`` is checked against the heights at the start of ``s``; a block
operation changes its cell at the end of its last tick, ``s + d - 1``, and two block operations on
one cell may not overlap in time; a move holds both its cells at its inner ticks ``s + 1 .. s + d
- 1`` (:func:`occupancy`), so robots only follow each other across a tick when both take one tick
per action. With one tick per action every rule above is the unit-time one.

:func:`replay` is the referee for schedules: it trusts only the plan's target, entries and steps
and the ``(step, robot, start)`` triples, and expands every step itself.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from termes_ros.planning.actions import BLOCK, MOVE, RESERVOIR, step_actions
from termes_ros.planning.plan import Cell, Plan, Step
from termes_ros.planning.simulate import GROUND, action_error, apply_action, move_error

__all__ = ['MOVE', 'BLOCK', 'RESERVOIR', 'Action', 'Timed', 'Heights', 'TICKS', 'action_ticks',
           'duration', 'makespan', 'actions', 'positions', 'occupancy', 'ReplayResult', 'replay']

Heights = Sequence[Sequence[int]]
"""A height matrix of the padded grid (lists, tuples or a numpy array)."""

TICKS = 4
"""Ticks per time unit when robots have speeds (:func:`action_ticks`)."""


class Action(NamedTuple):
    """One action of a step at ``offset`` from its start (time units, or ticks).

    ``kind`` is :data:`MOVE` (``src`` -> ``dst``), :data:`BLOCK` (standing on ``src``, ``op`` on
    the cell ``dst``) or :data:`RESERVOIR` (the block operation at the reservoir, no cell).
    """

    offset: int
    kind: str
    src: Cell | None
    dst: Cell | None


class Timed(NamedTuple):
    """A step placed in time: executed by ``robot`` from ``start`` to ``start + duration``
    (time units, or ticks for a schedule with ``ticks``)."""

    step: int
    robot: int
    start: int


def action_ticks(speeds: Sequence[float] | None) -> list[int] | None:
    """Ticks per action of each robot, from its speed factor (1: the schedule's pace): ``max(1,
    round(TICKS / speed))``; None when there are no speeds or all robots get the same (the
    unit-time model then schedules them alike). ValueError for a speed that is not positive."""
    if not speeds:
        return None
    if any(not s > 0 for s in speeds):
        raise ValueError(f'speed factors must be positive, got {list(speeds)}')
    ticks = [max(1, round(TICKS / s)) for s in speeds]
    return None if len(set(ticks)) == 1 else ticks


def duration(step: Step, ticks: int = 1) -> int:
    """Time units of ``step``: ``2 len(path) + 2`` (times ``ticks`` per action: ticks)."""
    return (2 * len(step.path) + 2) * ticks


def makespan(plan: Plan, timed: Iterable[Timed], ticks: Sequence[int] | None = None) -> int:
    """When the last step of a timed schedule ends (0 for no steps); in ticks with ``ticks``."""
    return max((t.start + duration(plan.steps[t.step], _per_action(ticks, t.robot))
                for t in timed), default=0)


def _per_action(ticks: Sequence[int] | None, robot: int) -> int:
    """Ticks per action of ``robot`` (1 without ``ticks`` or for a robot out of range)."""
    return ticks[robot] if ticks is not None and 0 <= robot < len(ticks) else 1


def actions(step: Step, ticks: int = 1) -> list[Action]:
    """The step's actions in order, each ``ticks`` long (module docstring). O(len(path))."""
    return [Action(k * ticks, *act) for k, act in enumerate(step_actions(step))]


def positions(step: Step) -> list[Cell | None]:
    """Where the robot is at offsets ``0..duration`` from the start (:data:`GROUND` off-grid)."""
    out: list[Cell | None] = [GROUND]
    for act in actions(step):
        out.append(act.dst if act.kind == MOVE else out[-1])
    return out


def occupancy(step: Step, ticks: int = 1) -> list[tuple[int, Cell]]:
    """The ``(offset, cell)`` grid cells the robot is on at every offset ``0..duration`` (a move
    of ``ticks > 1`` is on both its cells at its inner ticks), in offset order. With ``ticks``
    1: :func:`positions` on the grid. O(ticks len(path))."""
    out: list[tuple[int, Cell]] = []
    cell: Cell | None = GROUND
    for act in actions(step, ticks):
        if cell is not GROUND:
            out.extend((act.offset + m, cell) for m in range(ticks))
        if act.kind == MOVE:
            if act.dst is not GROUND:
                out.extend((act.offset + m, act.dst) for m in range(1, ticks))
            cell = act.dst
    return sorted(out)


@dataclass
class ReplayResult:
    """Outcome of :func:`replay`.

    ``error`` is one line (None when ``ok``); ``time`` is the time unit of the first violation
    and ``step_id`` the step it belongs to (None for a bad schedule shape or a missed target);
    ``heights`` is the grid when the replay stopped; ``makespan`` the last step's end.
    """

    ok: bool
    error: str | None
    time: int | None
    step_id: int | None
    heights: np.ndarray
    makespan: int


def _fmt(cell: Cell | None) -> str:
    return 'the ground' if cell is GROUND else f'[{cell[0]}, {cell[1]}]'


def _shape_error(plan: Plan, timed: list[Timed], robots: int,
                 ticks: Sequence[int] | None) -> tuple[str, int | None] | None:
    """Every step placed once, robots in range, no robot doing two steps at once."""
    if ticks is not None and (len(ticks) != robots or min(ticks, default=1) < 1):
        return f'ticks per action must be {robots} positive integers, got {list(ticks)}', None
    ids = sorted(t.step for t in timed)
    if ids != list(range(len(plan.steps))):
        return 'the schedule must place every step exactly once', None
    if any(s.id != i for i, s in enumerate(plan.steps)):
        return 'step ids must be 0..n-1 in order', None
    busy: dict[int, list[tuple[int, int, int]]] = {}
    for t in timed:
        if not 0 <= t.robot < robots:
            return f'step {t.step}: robot {t.robot} is not in 0..{robots - 1}', t.step
        if t.start < 0:
            return f'step {t.step}: start {t.start} is negative', t.step
        end = t.start + duration(plan.steps[t.step], _per_action(ticks, t.robot))
        busy.setdefault(t.robot, []).append((t.start, end, t.step))
    for robot, spans in busy.items():
        spans.sort()
        for (_, end, a), (start, _, b) in zip(spans, spans[1:]):
            if start < end:
                return f'robot {robot} starts step {b} at {start} before step {a} ends', b
    return None


def _collisions(plan: Plan, timed: list[Timed],
                ticks: Sequence[int] | None) -> tuple[list, dict]:
    """Vertex and swap conflicts, and the occupancy table ``(cell, time) -> step``.

    A move crosses its edge at every tick it lasts. Returns the conflicts as ``(time, message,
    step)`` and the table. O(total ticks).
    """
    conflicts = []
    occupied: dict[tuple[Cell, int], int] = {}
    crossing: dict[tuple[Cell | None, Cell | None, int], int] = {}
    for t in timed:
        step = plan.steps[t.step]
        d = _per_action(ticks, t.robot)
        for k, cell in occupancy(step, d):
            other = occupied.setdefault((cell, t.start + k), t.step)
            if other != t.step:
                conflicts.append((t.start + k, f'steps {other} and {t.step} put two robots on '
                                  f'{_fmt(cell)} at time {t.start + k}', t.step))
        for act in actions(step, d):
            if act.kind != MOVE:
                continue
            for slot in range(t.start + act.offset, t.start + act.offset + d):
                crossing[(act.src, act.dst, slot)] = t.step
                other = crossing.get((act.dst, act.src, slot))
                if other is not None:
                    conflicts.append((slot, f'steps {other} and {t.step} swap robots between '
                                      f'{_fmt(act.src)} and {_fmt(act.dst)} at time {slot}',
                                      t.step))
    return conflicts, occupied


def replay(plan: Plan, timed: Iterable[Timed], robots: int,
           collisions: bool = True, start: Heights | None = None,
           ticks: Sequence[int] | None = None) -> ReplayResult:
    """Replay a timed schedule action by action in time order; report the first violation.

    Checks the schedule's shape (every step once, robot ids, no robot in two steps at once),
    every move and block operation against the heights at its time unit, two operations on one
    cell at once, the collision rules when ``collisions`` (module docstring), and that the
    grid ends at the target. ``start``: the heights at time 0 (default all 0). ``ticks``: ticks
    per action of every robot (times are then ticks; module docstring). O(A log A) for A
    actions in total (times ticks per action with ``ticks``).
    """
    timed = list(timed)
    heights = np.zeros((len(plan.target), len(plan.target[0])), dtype=np.int64)
    if start is not None:
        heights[:] = np.asarray(start, dtype=np.int64)
    end = makespan(plan, (t for t in timed if 0 <= t.step < len(plan.steps)), ticks)
    bad = _shape_error(plan, timed, robots, ticks)
    if bad:
        return ReplayResult(False, bad[0], None, bad[1], heights, end)
    conflicts, occupied = _collisions(plan, timed, ticks) if collisions else ([], {})
    first_conflict = min(conflicts, default=None)
    events = sorted((t.start + a.offset, t.step, a, _per_action(ticks, t.robot)) for t in timed
                    for a in actions(plan.steps[t.step], _per_action(ticks, t.robot)))
    entries = set(plan.entries)
    changing: dict[Cell, tuple[int, int]] = {}  # per cell, its last block operation's end, step
    pending: list[tuple[int, str, Cell]] = []  # block operations begun: (last tick, op, cell)
    i = 0
    while i < len(events):
        slot = events[i][0]
        _apply_before(heights, pending, slot)
        if first_conflict and first_conflict[0] <= slot:
            break
        j = i
        while j < len(events) and events[j][0] == slot:
            j += 1
        err = _slot_error(plan, heights, events[i:j], entries, occupied, changing, pending)
        if err:
            return ReplayResult(False, err[1], slot, err[0], heights, end)
        i = j
    if first_conflict:
        slot, msg, step_id = first_conflict
        return ReplayResult(False, msg, slot, step_id, heights, end)
    _apply_before(heights, pending, None)
    wrong = np.argwhere(heights != np.asarray(plan.target))
    if len(wrong):
        cell = (int(wrong[0][0]), int(wrong[0][1]))
        return ReplayResult(False, f'{len(wrong)} cells miss their target at the end; first '
                            f'{_fmt(cell)} at height {heights[cell]}, target '
                            f'{plan.target[cell[0]][cell[1]]}', None, None, heights, end)
    return ReplayResult(True, None, None, None, heights, end)


def _apply_before(heights: np.ndarray, pending: list[tuple[int, str, Cell]],
                  slot: int | None) -> None:
    """Apply the block operations of ``pending`` (a heap) whose last tick is before ``slot``
    (all of them for None)."""
    while pending and (slot is None or pending[0][0] < slot):
        _, op, cell = heapq.heappop(pending)
        apply_action(heights, op, cell)


def _slot_error(plan: Plan, heights: np.ndarray, events: list, entries: set[Cell],
                occupied: dict[tuple[Cell, int], int], changing: dict[Cell, tuple[int, int]],
                pending: list[tuple[int, str, Cell]]) -> tuple[int, str] | None:
    """Check the actions that start in one time unit (or tick) and queue their block operations
    on ``pending``; ``(step, why)`` if one is illegal. ``changing``: per cell, the end and step
    of its latest block operation."""
    for slot, step_id, act, d in events:
        step = plan.steps[step_id]
        label = f'time {slot}, step {step_id} ({step.op} {_fmt(step.cell)})'
        if act.kind == MOVE:
            err = move_error(heights, act.src, act.dst, entries)
        elif act.kind == BLOCK:
            err = action_error(heights, step.op, act.src, act.dst, entries)
            other_end, other = changing.get(act.dst, (slot, step_id))
            if not err and other_end > slot:
                err = f'steps {other} and {step_id} both change {_fmt(act.dst)}'
            changing[act.dst] = (slot + d, step_id)
            for t in range(slot, slot + d + 1):
                robot_on = occupied.get((act.dst, t))
                if not err and robot_on is not None:
                    err = f'a robot of step {robot_on} is on {_fmt(act.dst)}'
            heapq.heappush(pending, (slot + d - 1, step.op, act.dst))
        else:
            continue
        if err:
            return step_id, f'{label}: {err}'
    return None
