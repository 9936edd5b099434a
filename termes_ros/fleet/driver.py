"""The robot driver interface an agent drives, and the default simulated driver (ROS-free).

An agent needs four physical actions from its robot, each blocking until done:

- ``move_to(cell)``: one move onto a 4-adjacent cell (from the reservoir: onto an entry cell);
- ``leave()``: step off the grid from an entry cell to the reservoir;
- ``pick_up(cell)`` / ``drop(cell)``: take a block from / put the carried block on an adjacent
  cell (from the ground: the entry cell), or at the reservoir when ``reservoir`` is true; on the
  grid they name the plan step they belong to (``step_id``), which the world records.

Each returns a :class:`~termes_ros.fleet.world.Outcome`; a refused action must leave the robot
where it was. :meth:`RobotDriver.run_step` runs a whole step as those calls
(:func:`driver_calls`, from :func:`termes_ros.planning.actions.step_actions`), one cell at a
time, so a real robot's driver needs only the four motions. To drive real hardware, subclass
:class:`RobotDriver` (docs/nodes.md).

:class:`SimulatedDriver` asks the world (any :class:`WorldLink`, e.g. the world node's service)
to perform each action with its duration, then waits that long: the world judges the action
when it starts and holds the cells it uses until it ends. Durations are the configured times
divided by the robot's ``speed_factor``; before an action the robot may pause (probability
``pause_probability``, ``pause_seconds`` long, from a seeded RNG), so robots of one team run at
their own pace. When every time is zero and the world can run whole steps, a step is one
request.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
import random
import time
from typing import Any, Callable, Optional, Protocol

from termes_ros.fleet.world import Outcome, World
from termes_ros.planning import actions
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import ADD, Cell, Step
from termes_ros.planning.simulate import GROUND

NO_ANSWER = 'no answer from the world'
"""The error of an action whose outcome is unknown (the request or its answer was lost)."""
MOVE = 'move_to'
LEAVE = 'leave'
PICK_UP = 'pick_up'
DROP = 'drop'

DriverCall = tuple[str, dict[str, Any]]
"""A :class:`RobotDriver` method (MOVE, LEAVE, PICK_UP or DROP) and its keyword arguments."""


@dataclass(frozen=True)
class StepOutcome:
    """How a step went: the first refusal (None if none), whether its block moved, and the
    last action's outcome (where the robot ended up)."""

    error: Optional[str]
    block_moved: bool
    last: Outcome


def driver_calls(step: Step) -> tuple[list[DriverCall], int]:
    """The step's actions (:func:`~termes_ros.planning.actions.step_actions`) as driver calls,
    and the index of the call that moves the step's block.

    Every move onto a grid cell is one ``move_to(cell)``, a move onto the ground is
    ``leave()``, the action on the cell is ``drop(cell)`` for an add and ``pick_up(cell)`` for a
    remove, the reservoir action is ``pick_up`` / ``drop`` with ``reservoir=True``.
    O(len(path)).
    """
    calls: list[DriverCall] = []
    block = -1
    for act in actions.step_actions(step):
        if act.kind == actions.MOVE and act.dst is not GROUND:
            calls.append((MOVE, {'cell': act.dst}))
        elif act.kind == actions.MOVE:
            calls.append((LEAVE, {}))
        elif act.kind == actions.BLOCK:
            block = len(calls)
            calls.append((DROP if step.op == ADD else PICK_UP,
                          {'cell': act.dst, 'step_id': step.id}))
        else:
            calls.append((PICK_UP if step.op == ADD else DROP, {'cell': None, 'reservoir': True}))
    return calls, block


def run_calls(step: Step, do: Callable[..., Outcome]) -> StepOutcome:
    """Perform the step's driver calls with ``do(name, **arguments)``, stopping at the first
    refusal."""
    calls, block = driver_calls(step)
    out = None
    for i, (name, kwargs) in enumerate(calls):
        out = do(name, **kwargs)
        if not out.accepted:
            return StepOutcome(out.reason, i > block, out)
    return StepOutcome(None, True, out)


class WorldLink(Protocol):
    """Performs one physical action in the (simulated) world for one robot."""

    def __call__(self, action: str, cell: Optional[Cell] = None, reservoir: bool = False,
                 step_id: Optional[int] = None, seconds: float = 0.0) -> Outcome:
        """Perform ``action`` (MOVE, LEAVE, PICK_UP or DROP, the last two for plan step
        ``step_id`` on the grid), lasting ``seconds``; how it went."""


class RobotDriver(ABC):
    """The physical robot behind an agent; every call blocks until the action is over."""

    whole_steps = False
    """Whether :meth:`run_step` runs a step as one indivisible request (actions that take no
    time) rather than as its calls one by one."""
    speed_factor = 1.0
    """The robot's nominal speed: its actions take ``1 / speed_factor`` of a nominal action's
    time (what the schedule is told)."""

    @abstractmethod
    def move_to(self, cell: Cell) -> Outcome:
        """Move onto the 4-adjacent ``cell`` (from the reservoir: onto an entry cell)."""

    @abstractmethod
    def leave(self) -> Outcome:
        """Step from the entry cell the robot stands on to the reservoir."""

    @abstractmethod
    def pick_up(self, cell: Optional[Cell], reservoir: bool = False,
                step_id: Optional[int] = None) -> Outcome:
        """Take a block from ``cell`` for plan step ``step_id`` (or from the reservoir)."""

    @abstractmethod
    def drop(self, cell: Optional[Cell], reservoir: bool = False,
             step_id: Optional[int] = None) -> Outcome:
        """Put the carried block on ``cell`` for plan step ``step_id`` (or into the
        reservoir)."""

    def run_step(self, step: Step) -> StepOutcome:
        """Execute a whole step: its calls (:func:`driver_calls`) one after the other."""
        return run_calls(step, lambda name, **kwargs: getattr(self, name)(**kwargs))

    def close(self) -> None:
        """Release the hardware (nothing to do by default)."""


@dataclass(frozen=True)
class Pace:
    """How a simulated robot moves: seconds per move, pickup and drop at speed 1, its speed
    factor (durations are divided by it) and its random pauses before actions."""

    move_seconds: float = 0.0
    pickup_seconds: float = 0.0
    drop_seconds: float = 0.0
    speed_factor: float = 1.0
    pause_probability: float = 0.0
    pause_seconds: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ('move_seconds', 'pickup_seconds', 'drop_seconds', 'pause_seconds'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise TermesInputError(f'{name} must be a finite number >= 0, got {value!r}')
        if not (math.isfinite(self.speed_factor) and self.speed_factor > 0):
            raise TermesInputError(f'speed_factor must be a finite number > 0, '
                                   f'got {self.speed_factor!r}')
        if not 0 <= self.pause_probability <= 1:
            raise TermesInputError(f'pause_probability must be in [0, 1], '
                                   f'got {self.pause_probability!r}')

    @property
    def instant(self) -> bool:
        """True when no action and no pause takes any time."""
        return (self.move_seconds == self.pickup_seconds == self.drop_seconds == 0
                and (self.pause_probability == 0 or self.pause_seconds == 0))


class SimulatedDriver(RobotDriver):
    """A robot moving at its :class:`Pace`; the world judges and performs each action."""

    def __init__(self, world: WorldLink, pace: Pace = Pace(),
                 sleep: Callable[[float], None] = time.sleep,
                 world_step: Optional[Callable[[Step], StepOutcome]] = None) -> None:
        self._world = world
        self._pace = pace
        self._rng = random.Random(pace.seed)
        self._sleep = sleep
        self._world_step = world_step if pace.instant else None
        self.whole_steps = self._world_step is not None
        self.speed_factor = pace.speed_factor

    def run_step(self, step: Step) -> StepOutcome:
        """One request for the whole step when actions take no time, else action by action."""
        if self._world_step is not None:
            return self._world_step(step)
        return super().run_step(step)

    def _act(self, action: str, base_seconds: float, **kwargs: Any) -> Outcome:
        """Maybe pause, then have the world start the action and wait until it ends."""
        pace = self._pace
        if pace.pause_probability and self._rng.random() < pace.pause_probability:
            self._wait(pace.pause_seconds)
        seconds = base_seconds / pace.speed_factor
        out = self._world(action, seconds=seconds, **kwargs)
        if out.accepted:
            self._wait(seconds)
        return out

    def _wait(self, seconds: float) -> None:
        if seconds > 0:
            self._sleep(seconds)

    def move_to(self, cell: Cell) -> Outcome:
        """See :meth:`RobotDriver.move_to`."""
        return self._act(MOVE, self._pace.move_seconds, cell=cell)

    def leave(self) -> Outcome:
        """See :meth:`RobotDriver.leave`."""
        return self._act(LEAVE, self._pace.move_seconds)

    def pick_up(self, cell: Optional[Cell], reservoir: bool = False,
                step_id: Optional[int] = None) -> Outcome:
        """See :meth:`RobotDriver.pick_up`."""
        return self._act(PICK_UP, self._pace.pickup_seconds, cell=cell, reservoir=reservoir,
                         step_id=step_id)

    def drop(self, cell: Optional[Cell], reservoir: bool = False,
             step_id: Optional[int] = None) -> Outcome:
        """See :meth:`RobotDriver.drop`."""
        return self._act(DROP, self._pace.drop_seconds, cell=cell, reservoir=reservoir,
                         step_id=step_id)


def local_world_link(world: World, robot_id: str, plan_id: str = '') -> WorldLink:
    """A WorldLink straight onto an in-process :class:`~termes_ros.fleet.world.World`; its
    block actions belong to plan ``plan_id`` ('' = the world's plan)."""
    def act(action: str, cell: Optional[Cell] = None, reservoir: bool = False,
            step_id: Optional[int] = None, seconds: float = 0.0) -> Outcome:
        step = None if step_id is None else (plan_id, step_id)
        if action == MOVE:
            return world.move(robot_id, cell, seconds)
        if action == LEAVE:
            return world.leave(robot_id, seconds)
        if action == PICK_UP:
            return world.pick_up(robot_id, cell, reservoir, step, seconds)
        return world.drop(robot_id, cell, reservoir, step, seconds)
    return act


def perform_step(world: World, robot_id: str, step: Step) -> StepOutcome:
    """Run a whole step on an in-process world (what the world node does for zero-time robots).

    The step is checked whole first (:meth:`World.step_error`: physics, and the other robots'
    bodies when collisions are modelled): one that could not run to its end is refused before
    its first action, so a refused step changes nothing; then the world judges every action.
    """
    reason = world.step_error(robot_id, step)
    if reason:
        return StepOutcome(reason, False, world.refuse(robot_id, reason))
    return run_calls(step, local_world_link(world, robot_id))
