"""The simulated world's ground truth: block heights and robot positions (ROS-free).

Every physical action is checked by the simulator's physics (:func:`simulate.move_error` and
:func:`simulate.action_error`, never a copy of them) and refused with a reason when illegal; a
refused action changes nothing. A robot first appears at the reservoir, off the grid, empty.

Actions: ``move(cell)`` is one move to a 4-adjacent cell (from the reservoir: an entry cell);
``leave()`` steps from an entry cell back to the reservoir; ``pick_up`` / ``drop`` act on an
adjacent cell (or, from the ground, on an entry cell), or at the reservoir.

Bodies (``collisions=True``, the default): every robot has one body, on one cell or at the
reservoir (which holds any number). An action takes ``seconds`` of the world's clock and is
judged when it starts; meanwhile it holds the cells it uses: a move holds the cell it leaves
until it ends and the cell it enters from its start, a block operation holds the cell it acts
on. Refused, with a reason, and counted in ``collisions_refused``: a move onto a cell another
robot stands on, is entering, or leaves only after this move ends; a swap (two robots crossing
one edge in opposite directions, the ground-entry edge included); a block operation on a cell a
robot holds; any action of a robot whose previous action has not ended. A robot following
another onto the cell it leaves is fine when the leader's move ends first (they never overlap).
With ``collisions=False`` robots pass through each other (the paper's model). Each action costs
O(robots).

The world is the ground truth of the build: once it holds a plan (:meth:`World.adopt_plan`),
a pick-up or drop on the grid must name its plan step, must be that step's operation on that
step's cell, and is refused for a step already done; the world records which robot moved the
block of which step (``done_by``, in the order the blocks moved), which is what the coordinator
counts as done. A world can be saved and restored whole (:meth:`World.snapshot`,
:meth:`World.from_snapshot`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any, Callable, Iterable, Optional, Sequence

import numpy as np

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import ADD, Cell, REMOVE, Step
from termes_ros.planning.simulate import (action_error, apply_action, execute_step, GROUND,
                                          move_error)

RETIRE = 'retire'
"""The motion kind of a robot the world took off (its lease lapsed): it left its cell."""
StepRef = tuple[str, int]
"""(plan id, step id) an action belongs to; plan id '' = the world's plan."""


@dataclass(frozen=True)
class Outcome:
    """Answer to an action and where the robot is afterwards (``cell`` None: at the reservoir);
    ``world_actions``: the world's count of accepted actions after this one (0: unknown)."""

    accepted: bool
    reason: str
    cell: Optional[Cell]
    height: int
    carrying: bool
    world_actions: int = 0


@dataclass
class RobotBody:
    """A robot as the world sees it: where it is (the cell it is entering, while it moves) and
    the cells its current action still holds besides (``holds``, until ``busy_until``)."""

    cell: Optional[Cell] = GROUND
    carrying: bool = False
    holds: tuple = field(default=())
    busy_until: float = float('-inf')


@dataclass(frozen=True)
class Motion:
    """One accepted action as it happened in the world, for observers.

    ``kind`` is a driver action name (move, leave, pick_up, drop) or :data:`RETIRE`; ``src`` is
    where the robot was and ``dst`` the cell it entered or acted on (None: the reservoir, or
    off the world); from ``start`` to ``end`` by the world's clock.
    """

    robot_id: str
    kind: str
    src: Optional[Cell]
    dst: Optional[Cell]
    start: float
    end: float


class World:
    """Heights of a ``rows`` x ``cols`` grid (all 0 at the start) and the robots on it."""

    def __init__(self, rows: int, cols: int, entries: Iterable[Cell], collisions: bool = True,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.heights = np.zeros((rows, cols), dtype=np.int64)
        self.entries = {tuple(c) for c in entries}
        self.collisions = collisions
        self.clock = clock
        self.robots: dict[str, RobotBody] = {}
        self.motions: list[Motion] = []
        self.collisions_refused = 0
        self.accepted = 0
        self.refused = 0
        self.last_refusal = ''
        self.dropped = 0
        self.picked_up = 0
        self.taken_from_reservoir = 0
        self.returned_to_reservoir = 0
        self.held_by_retired = 0
        self.plan_id = ''
        self.done_by: dict[int, str] = {}
        """Step id -> the robot that moved its block, in the order the blocks moved."""
        self._steps: dict[int, Step] = {}

    def robot(self, robot_id: str) -> RobotBody:
        """The robot's body; a robot never seen is at the reservoir (recorded once it acts)."""
        return self.robots.get(robot_id) or RobotBody()

    def _answer(self, robot_id: str, reason: Optional[str],
                body: Optional[RobotBody] = None) -> Outcome:
        """Count the answer; an accepted action records the (possibly new) robot's body."""
        body = body or self.robot(robot_id)
        if reason:
            self.refused += 1
            self.last_refusal = f'{robot_id}: {reason}'
        else:
            self.accepted += 1
            self.robots[robot_id] = body
        height = 0 if body.cell is GROUND else int(self.heights[body.cell])
        return Outcome(not reason, reason or '', body.cell, height, body.carrying,
                       self.accepted)

    def move(self, robot_id: str, cell: Cell, seconds: float = 0.0) -> Outcome:
        """One move onto the 4-adjacent ``cell`` (from the reservoir: onto an entry cell),
        lasting ``seconds``."""
        body = self.robot(robot_id)
        cell = tuple(cell)
        err = move_error(self.heights, body.cell, cell, self.entries)
        return self._motion(robot_id, body, 'move', cell, seconds, err)

    def leave(self, robot_id: str, seconds: float = 0.0) -> Outcome:
        """Step off the grid from an entry cell to the reservoir, lasting ``seconds``."""
        body = self.robot(robot_id)
        if body.cell is GROUND:
            return self._answer(robot_id, 'the robot is already off the grid')
        err = move_error(self.heights, body.cell, GROUND, self.entries)
        return self._motion(robot_id, body, 'leave', GROUND, seconds, err)

    def pick_up(self, robot_id: str, cell: Optional[Cell], reservoir: bool = False,
                step: Optional[StepRef] = None, seconds: float = 0.0) -> Outcome:
        """Take a block from ``cell`` (or from the reservoir) for plan step ``step``, lasting
        ``seconds``."""
        return self._block(robot_id, REMOVE, cell, reservoir, step, seconds)

    def drop(self, robot_id: str, cell: Optional[Cell], reservoir: bool = False,
             step: Optional[StepRef] = None, seconds: float = 0.0) -> Outcome:
        """Put the carried block on ``cell`` (or back in the reservoir) for plan step ``step``,
        lasting ``seconds``."""
        return self._block(robot_id, ADD, cell, reservoir, step, seconds)

    def _block(self, robot_id: str, op: str, cell: Optional[Cell], reservoir: bool,
               step: Optional[StepRef], seconds: float) -> Outcome:
        body = self.robot(robot_id)
        now = self.clock()
        busy = self._busy_error(body, now)
        if busy:
            return self._answer(robot_id, busy)
        if op == ADD and not body.carrying:
            return self._answer(robot_id, 'the robot carries no block to drop')
        if op == REMOVE and body.carrying:
            return self._answer(robot_id, 'the robot already carries a block')
        if reservoir:
            if body.cell is not GROUND:
                return self._answer(robot_id, 'the reservoir is reachable only off the grid')
            if op == ADD:
                self.returned_to_reservoir += 1
            else:
                self.taken_from_reservoir += 1
        else:
            cell = tuple(cell)
            err = (self._step_refusal(op, cell, step)
                   or action_error(self.heights, op, body.cell, cell, self.entries))
            if err:
                return self._answer(robot_id, err)
            err = self._block_collision(robot_id, cell, now)
            if err:
                return self._collision(robot_id, err)
            apply_action(self.heights, op, tuple(cell))
            self._record_step(robot_id, step)
            if op == ADD:
                self.dropped += 1
            else:
                self.picked_up += 1
        body.carrying = op == REMOVE
        kind = 'drop' if op == ADD else 'pick_up'
        self._occupy(robot_id, body, kind, body.cell, None if reservoir else cell, now, seconds,
                     () if reservoir else (cell,))
        return self._answer(robot_id, None, body)

    def step_error(self, robot_id: str, step: Step) -> Optional[str]:
        """Why ``step`` could not run whole for the robot now, or None. O(cells + path).

        A whole step starts at the reservoir empty-handed; its moves and its action are checked
        on a copy of the heights by the simulator (the way back mirrors the way in).
        """
        body = self.robot(robot_id)
        if body.cell is not GROUND or body.carrying:
            return 'a whole step starts at the reservoir, empty-handed'
        if self._steps and self._steps.get(step.id) != step:
            return f'step {step.id} is not a step of plan {self.plan_id}'
        return (self._busy_error(body, self.clock())
                or self._step_refusal(step.op, step.cell, (self.plan_id, step.id))
                or execute_step(self.heights.copy(), step, self.entries)
                or self._step_collision(robot_id, step))

    def _step_collision(self, robot_id: str, step: Step) -> Optional[str]:
        """Why a zero-time whole ``step`` would meet another robot now, or None. O(path robots).

        The robot walks the path in and out and acts on the step's cell at one instant, so
        every cell it uses must be free of other robots' bodies and of their actions.
        """
        if not self.collisions:
            return None
        now = self.clock()
        for cell in list(step.path) + [step.cell]:
            other = self._holder(robot_id, tuple(cell), now)
            if other:
                self.collisions_refused += 1
                return f'collision: {_fmt(tuple(cell))} is occupied by robot {other}'
        return None

    # -- bodies ---------------------------------------------------------------------------

    def _busy_error(self, body: RobotBody, now: float) -> Optional[str]:
        """Refusal for a robot whose previous action has not ended."""
        if body.busy_until > now:
            return f'the robot is still busy for {body.busy_until - now:.3f} s'
        return None

    def _holder(self, robot_id: str, cell: Cell, after: float) -> Optional[str]:
        """Another robot on ``cell``, or holding it for an action that ends after ``after``."""
        for rid, other in self.robots.items():
            if rid != robot_id and (other.cell == cell
                                    or (cell in other.holds and other.busy_until > after)):
                return rid
        return None

    def _move_collision(self, robot_id: str, src: Optional[Cell], dst: Optional[Cell],
                        now: float, end: float) -> Optional[str]:
        """Why a move ``src`` -> ``dst`` over ``[now, end)`` would collide, or None."""
        for rid, other in self.robots.items():
            if (rid != robot_id and other.busy_until > now and other.cell == src
                    and dst in other.holds):
                return f'swap with robot {rid} between {_fmt(src)} and {_fmt(dst)}'
        if dst is GROUND:
            return None
        other = self._holder(robot_id, dst, end)
        return f'{_fmt(dst)} is occupied by robot {other}' if other else None

    def _block_collision(self, robot_id: str, cell: Cell, now: float) -> Optional[str]:
        """Why a block operation on ``cell`` now would hit a robot, or None."""
        if not self.collisions:
            return None
        other = self._holder(robot_id, cell, now)
        return f'robot {other} is on {_fmt(cell)}' if other else None

    def _motion(self, robot_id: str, body: RobotBody, kind: str, dst: Optional[Cell],
                seconds: float, err: Optional[str]) -> Outcome:
        """Judge and perform a move of ``body`` onto ``dst`` (physics error ``err``)."""
        now = self.clock()
        err = err or self._busy_error(body, now)
        if err:
            return self._answer(robot_id, err)
        src = body.cell
        if self.collisions:
            err = self._move_collision(robot_id, src, dst, now, now + seconds)
            if err:
                return self._collision(robot_id, err)
        body.cell = dst
        self._occupy(robot_id, body, kind, src, dst, now, seconds,
                     () if src is GROUND else (src,))
        return self._answer(robot_id, None, body)

    def _occupy(self, robot_id: str, body: RobotBody, kind: str, src: Optional[Cell],
                dst: Optional[Cell], now: float, seconds: float, holds: tuple) -> None:
        """Record an accepted action: the cells it holds until it ends, and its motion."""
        body.holds, body.busy_until = holds, now + seconds
        self.motions.append(Motion(robot_id, kind, src, dst, now, now + seconds))

    def _collision(self, robot_id: str, reason: str) -> Outcome:
        self.collisions_refused += 1
        return self._answer(robot_id, f'collision: {reason}')

    def refuse(self, robot_id: str, reason: str) -> Outcome:
        """Count a refusal decided before any single action (a whole step); nothing changes."""
        return self._answer(robot_id, reason)

    def retire(self, robot_id: str) -> Outcome:
        """Take a robot that is gone (its lease lapsed) off the world, wherever it stands.

        A block it carried is counted in ``held_by_retired``, so that blocks taken from the
        reservoir minus blocks returned always equal the blocks on the grid plus the blocks
        carried by robots, alive or retired. Should the robot act again it starts afresh at the
        reservoir, empty-handed, so a robot wrongly thought dead cannot finish its old step.
        Retiring a robot that is not in the world changes nothing (it is accepted, idempotent).
        """
        body = self.robots.pop(robot_id, None)
        if body is not None:
            self.held_by_retired += body.carrying
            self.accepted += 1
            now = self.clock()
            self.motions.append(Motion(robot_id, RETIRE, body.cell, None, now, now))
        return Outcome(True, '' if body is not None else 'not in the world', GROUND, 0, False)

    # -- the record of steps -------------------------------------------------------------

    def adopt_plan(self, plan_id: str, steps: Sequence[Step]) -> None:
        """Check every pick-up and drop on the grid against ``steps`` of plan ``plan_id``."""
        self.plan_id = plan_id
        self._steps = {s.id: s for s in steps}

    def _step_refusal(self, op: str, cell: Cell, step: Optional[StepRef]) -> Optional[str]:
        """Why a block action on ``cell`` cannot count as ``step``, or None (always None while
        the world holds no plan). O(1)."""
        if not self._steps:
            return None
        if step is None:
            return 'a pick-up or drop on the grid must name its plan step'
        plan, sid = step
        if plan and plan != self.plan_id:
            return f'step of plan {plan}, but the world holds plan {self.plan_id}'
        known = self._steps.get(sid)
        if known is None:
            return f'step {sid} is not in plan {self.plan_id}'
        if known.op != op or tuple(known.cell) != cell:
            return (f'step {sid} is {known.op} on {list(known.cell)}, not {op} on {list(cell)}')
        if sid in self.done_by:
            return f'step {sid} was already done by {self.done_by[sid]}'
        return None

    def _record_step(self, robot_id: str, step: Optional[StepRef]) -> None:
        if self._steps and step is not None:
            self.done_by[step[1]] = robot_id

    def snapshot(self) -> dict[str, Any]:
        """Everything this world holds except its plan's steps, as plain JSON-able data."""
        return {'heights': self.heights.tolist(), 'entries': sorted(self.entries),
                'robots': {rid: [b.cell, b.carrying] for rid, b in self.robots.items()},
                'counters': [self.accepted, self.refused, self.dropped, self.picked_up,
                             self.taken_from_reservoir, self.returned_to_reservoir,
                             self.held_by_retired],
                'last_refusal': self.last_refusal, 'plan_id': self.plan_id,
                'done_by': [[sid, rid] for sid, rid in self.done_by.items()],
                'collisions': self.collisions, 'collisions_refused': self.collisions_refused}

    @classmethod
    def from_snapshot(cls, data: dict[str, Any], steps: Sequence[Step]) -> World:
        """The world :meth:`snapshot` saved, holding ``steps`` of its plan again; a
        :class:`TermesInputError` when ``data`` is not such a snapshot."""
        try:
            return cls._restored(data, steps)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise TermesInputError(f'not a world snapshot of this version '
                                   f'({type(exc).__name__}: {exc})') from None

    @classmethod
    def _restored(cls, data: dict[str, Any], steps: Sequence[Step]) -> World:
        heights = data['heights']
        world = cls(len(heights), len(heights[0]), [tuple(c) for c in data['entries']],
                    collisions=data.get('collisions', True))
        world.collisions_refused = data.get('collisions_refused', 0)
        world.heights[:, :] = np.array(heights, dtype=np.int64)
        world.robots = {rid: RobotBody(tuple(cell) if cell is not None else GROUND, carrying)
                        for rid, (cell, carrying) in data['robots'].items()}
        (world.accepted, world.refused, world.dropped, world.picked_up,
         world.taken_from_reservoir, world.returned_to_reservoir,
         world.held_by_retired) = data['counters']
        world.last_refusal = data['last_refusal']
        world.adopt_plan(data['plan_id'], steps)
        if not isinstance(data['done_by'], list):
            raise TypeError('done_by must list [step, robot] pairs in the order done')
        world.done_by = {int(sid): str(rid) for sid, rid in data['done_by']}
        return world


def _fmt(cell: Optional[Cell]) -> str:
    return 'the reservoir' if cell is GROUND else f'[{cell[0]}, {cell[1]}]'
