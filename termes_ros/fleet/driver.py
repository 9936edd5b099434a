"""The robot driver interface an agent drives, and the default simulated driver (ROS-free).

An agent needs four physical actions from its robot, each blocking until done:

- ``move(path)``: walk through the cells of ``path`` in order (from the reservoir the first cell
  is an entry cell);
- ``leave()``: step off the grid from an entry cell to the reservoir;
- ``pick_up(cell)`` / ``drop(cell)``: take a block from / put the carried block on an adjacent
  cell (from the ground: the entry cell), or at the reservoir when ``reservoir`` is true.

Each returns a :class:`~termes_ros.fleet.world.Outcome`; a refused action must leave the robot
where it was. To drive real hardware, subclass :class:`RobotDriver` (docs/nodes.md).

:class:`SimulatedDriver` waits the configured time per action (zero allowed) and asks the world
(any :class:`WorldLink`, e.g. the world node's service) to perform it; the world's physics is the
judge.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import time
from typing import Callable, Optional, Protocol, Sequence

from termes_ros.fleet.world import Outcome
from termes_ros.planning.plan import Cell

MOVE = 'move'
LEAVE = 'leave'
PICK_UP = 'pick_up'
DROP = 'drop'


class WorldLink(Protocol):
    """Performs one physical action in the (simulated) world for one robot."""

    def __call__(self, action: str, path: Sequence[Cell] = (), cell: Optional[Cell] = None,
                 reservoir: bool = False) -> Outcome:
        """Perform ``action`` (MOVE, LEAVE, PICK_UP or DROP) and say how it went."""


class RobotDriver(ABC):
    """The physical robot behind an agent; every call blocks until the action is over."""

    @abstractmethod
    def move(self, path: Sequence[Cell]) -> Outcome:
        """Walk through ``path``, one 4-adjacent move per cell."""

    @abstractmethod
    def leave(self) -> Outcome:
        """Step from the entry cell the robot stands on to the reservoir."""

    @abstractmethod
    def pick_up(self, cell: Optional[Cell], reservoir: bool = False) -> Outcome:
        """Take a block from ``cell`` (or from the reservoir)."""

    @abstractmethod
    def drop(self, cell: Optional[Cell], reservoir: bool = False) -> Outcome:
        """Put the carried block on ``cell`` (or into the reservoir)."""

    def close(self) -> None:
        """Release the hardware (nothing to do by default)."""


class SimulatedDriver(RobotDriver):
    """A robot that takes ``move_seconds`` per cell and ``pickup/drop_seconds`` per block."""

    def __init__(self, world: WorldLink, move_seconds: float = 0.0, pickup_seconds: float = 0.0,
                 drop_seconds: float = 0.0, sleep: Callable[[float], None] = time.sleep) -> None:
        self._world = world
        self._move = move_seconds
        self._pickup = pickup_seconds
        self._drop = drop_seconds
        self._sleep = sleep

    def _wait(self, seconds: float) -> None:
        if seconds > 0:
            self._sleep(seconds)

    def move(self, path: Sequence[Cell]) -> Outcome:
        """See :meth:`RobotDriver.move`; the world checks every move at the end of the walk."""
        self._wait(self._move * len(path))
        return self._world(MOVE, path=path)

    def leave(self) -> Outcome:
        """See :meth:`RobotDriver.leave`."""
        self._wait(self._move)
        return self._world(LEAVE)

    def pick_up(self, cell: Optional[Cell], reservoir: bool = False) -> Outcome:
        """See :meth:`RobotDriver.pick_up`."""
        self._wait(self._pickup)
        return self._world(PICK_UP, cell=cell, reservoir=reservoir)

    def drop(self, cell: Optional[Cell], reservoir: bool = False) -> Outcome:
        """See :meth:`RobotDriver.drop`."""
        self._wait(self._drop)
        return self._world(DROP, cell=cell, reservoir=reservoir)


def local_world_link(world, robot_id: str) -> WorldLink:
    """A WorldLink straight onto an in-process :class:`~termes_ros.fleet.world.World`."""
    def act(action: str, path: Sequence[Cell] = (), cell: Optional[Cell] = None,
            reservoir: bool = False) -> Outcome:
        if action == MOVE:
            return world.move(robot_id, path)
        if action == LEAVE:
            return world.leave(robot_id)
        if action == PICK_UP:
            return world.pick_up(robot_id, cell, reservoir)
        return world.drop(robot_id, cell, reservoir)
    return act
