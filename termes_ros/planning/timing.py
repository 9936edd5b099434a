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

:func:`replay` is the referee for schedules: it trusts only the plan's target, entries and steps
and the ``(step, robot, start)`` triples, and expands every step itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from termes_ros.planning.actions import BLOCK, MOVE, RESERVOIR, step_actions
from termes_ros.planning.plan import Cell, Plan, Step
from termes_ros.planning.simulate import GROUND, action_error, apply_action, move_error

__all__ = ['MOVE', 'BLOCK', 'RESERVOIR', 'Action', 'Timed', 'Heights', 'duration', 'makespan',
           'actions', 'positions', 'ReplayResult', 'replay']

Heights = Sequence[Sequence[int]]
"""A height matrix of the padded grid (lists, tuples or a numpy array)."""


class Action(NamedTuple):
    """One unit-time action of a step at ``offset`` from its start.

    ``kind`` is :data:`MOVE` (``src`` -> ``dst``), :data:`BLOCK` (standing on ``src``, ``op`` on
    the cell ``dst``) or :data:`RESERVOIR` (the block operation at the reservoir, no cell).
    """

    offset: int
    kind: str
    src: Cell | None
    dst: Cell | None


class Timed(NamedTuple):
    """A step placed in time: executed by ``robot`` from ``start`` to ``start + duration``."""

    step: int
    robot: int
    start: int


def duration(step: Step) -> int:
    """Time units of ``step``: ``2 len(path) + 2``."""
    return 2 * len(step.path) + 2


def makespan(plan: Plan, timed: Iterable[Timed]) -> int:
    """When the last step of a timed schedule ends (0 for no steps)."""
    return max((t.start + duration(plan.steps[t.step]) for t in timed), default=0)


def actions(step: Step) -> list[Action]:
    """The step's actions in order, one per time unit (module docstring). O(len(path))."""
    return [Action(k, *act) for k, act in enumerate(step_actions(step))]


def positions(step: Step) -> list[Cell | None]:
    """Where the robot is at offsets ``0..duration`` from the start (:data:`GROUND` off-grid)."""
    out: list[Cell | None] = [GROUND]
    for act in actions(step):
        out.append(act.dst if act.kind == MOVE else out[-1])
    return out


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


def _shape_error(plan: Plan, timed: list[Timed], robots: int) -> tuple[str, int | None] | None:
    """Every step placed once, robots in range, no robot doing two steps at once."""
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
        busy.setdefault(t.robot, []).append((t.start, t.start + duration(plan.steps[t.step]),
                                             t.step))
    for robot, spans in busy.items():
        spans.sort()
        for (_, end, a), (start, _, b) in zip(spans, spans[1:]):
            if start < end:
                return f'robot {robot} starts step {b} at {start} before step {a} ends', b
    return None


def _collisions(plan: Plan, timed: list[Timed]) -> tuple[list, dict]:
    """Vertex and swap conflicts, and the occupancy table ``(cell, time) -> step``.

    Returns the conflicts as ``(time, message, step)`` and the table. O(total actions).
    """
    conflicts = []
    occupied: dict[tuple[Cell, int], int] = {}
    crossing: dict[tuple[Cell | None, Cell | None, int], int] = {}
    for t in timed:
        step = plan.steps[t.step]
        for k, cell in enumerate(positions(step)):
            if cell is GROUND:
                continue
            other = occupied.setdefault((cell, t.start + k), t.step)
            if other != t.step:
                conflicts.append((t.start + k, f'steps {other} and {t.step} put two robots on '
                                  f'{_fmt(cell)} at time {t.start + k}', t.step))
        for act in actions(step):
            if act.kind != MOVE:
                continue
            slot = t.start + act.offset
            crossing[(act.src, act.dst, slot)] = t.step
            other = crossing.get((act.dst, act.src, slot))
            if other is not None:
                conflicts.append((slot, f'steps {other} and {t.step} swap robots between '
                                  f'{_fmt(act.src)} and {_fmt(act.dst)} at time {slot}', t.step))
    return conflicts, occupied


def replay(plan: Plan, timed: Iterable[Timed], robots: int,
           collisions: bool = True, start: Heights | None = None) -> ReplayResult:
    """Replay a timed schedule action by action in time order; report the first violation.

    Checks the schedule's shape (every step once, robot ids, no robot in two steps at once),
    every move and block operation against the heights at its time unit, two operations on one
    cell in a unit, the collision rules when ``collisions`` (module docstring), and that the
    grid ends at the target. ``start``: the heights at time 0 (default all 0). O(A log A) for
    A actions in total.
    """
    timed = list(timed)
    heights = np.zeros((len(plan.target), len(plan.target[0])), dtype=np.int64)
    if start is not None:
        heights[:] = np.asarray(start, dtype=np.int64)
    end = makespan(plan, (t for t in timed if 0 <= t.step < len(plan.steps)))
    bad = _shape_error(plan, timed, robots)
    if bad:
        return ReplayResult(False, bad[0], None, bad[1], heights, end)
    conflicts, occupied = _collisions(plan, timed) if collisions else ([], {})
    first_conflict = min(conflicts, default=None)
    events = sorted((t.start + a.offset, t.step, a) for t in timed
                    for a in actions(plan.steps[t.step]))
    entries = set(plan.entries)
    i = 0
    while i < len(events):
        slot = events[i][0]
        if first_conflict and first_conflict[0] <= slot:
            break
        j = i
        while j < len(events) and events[j][0] == slot:
            j += 1
        err = _slot_error(plan, heights, events[i:j], entries, occupied)
        if err:
            return ReplayResult(False, err[1], slot, err[0], heights, end)
        i = j
    if first_conflict:
        slot, msg, step_id = first_conflict
        return ReplayResult(False, msg, slot, step_id, heights, end)
    wrong = np.argwhere(heights != np.asarray(plan.target))
    if len(wrong):
        cell = (int(wrong[0][0]), int(wrong[0][1]))
        return ReplayResult(False, f'{len(wrong)} cells miss their target at the end; first '
                            f'{_fmt(cell)} at height {heights[cell]}, target '
                            f'{plan.target[cell[0]][cell[1]]}', None, None, heights, end)
    return ReplayResult(True, None, None, None, heights, end)


def _slot_error(plan: Plan, heights: np.ndarray, events: list, entries: set[Cell],
                occupied: dict[tuple[Cell, int], int]) -> tuple[int, str] | None:
    """Check and apply the simultaneous actions of one time unit; ``(step, why)`` if illegal."""
    touched: dict[Cell, int] = {}
    blocks = []
    for slot, step_id, act in events:
        step = plan.steps[step_id]
        label = f'time {slot}, step {step_id} ({step.op} {_fmt(step.cell)})'
        if act.kind == MOVE:
            err = move_error(heights, act.src, act.dst, entries)
        elif act.kind == BLOCK:
            err = action_error(heights, step.op, act.src, act.dst, entries)
            other = touched.setdefault(act.dst, step_id)
            if not err and other != step_id:
                err = f'steps {other} and {step_id} both change {_fmt(act.dst)}'
            for t in (slot, slot + 1):
                robot_on = occupied.get((act.dst, t))
                if not err and robot_on is not None:
                    err = f'a robot of step {robot_on} is on {_fmt(act.dst)}'
            blocks.append((step.op, act.dst))
        else:
            continue
        if err:
            return step_id, f'{label}: {err}'
    for op, cell in blocks:
        apply_action(heights, op, cell)
    return None
