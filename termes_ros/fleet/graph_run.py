"""The schedule a build runs under dag rules, revision by revision (coordinator side, ROS-free).

Under dag rules the coordinator hands out no steps: it publishes a *revision*, a collision-free
schedule of the steps left split into one part per robot (:mod:`termes_ros.planning.reschedule`),
and the robots execute their parts as an action dependency graph, releasing each other's
actions by publishing their completed-action counts (:mod:`termes_ros.fleet.graph_robot`).
The coordinator is out of that loop; it only decides when a new revision is needed:

- *gathering*: a plan is loaded; the first revision is cut once as many robots hold a lease as
  the plan was made for, or ``gather_seconds`` after the first robot came (a build under way,
  resumed by a restarted coordinator, gathers for at most a lease: the robots still at work
  register again within about a heartbeat, and one that does not is as good as gone);
- *running*: a robot that joins, or a member that is *gone* (its lease lapsed, or it came back
  as a fresh process that lost its place), starts a drain;
- *draining*: robots finish the step they are in (a wait on a gone robot, or on one that
  stopped short of the action waited for, is void: the robot then goes home by the world's
  heights) and stop at the reservoir;
- a revision ends when every member has stopped or is gone; if steps are left, the next
  revision is cut over the robots holding a lease, from the world's heights and record.

Revisions are numbered within an ``epoch`` (one per coordinator start), so robots tell a new
revision from a late copy of an old one. Costs: every event is O(1) or O(robots); cutting a
revision is one DAG schedule of the steps left (done by the caller, off the executor thread).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Callable, Collection, Optional

from termes_ros.planning.plan import Plan
from termes_ros.planning.reschedule import RobotParts

NO_REVISION = -1
"""The revision number before the first."""


class Phase(StrEnum):
    """Where the schedule of a build stands."""

    GATHERING = 'gathering'
    """Waiting for robots before the first revision."""
    RUNNING = 'running'
    """Robots execute the current revision."""
    DRAINING = 'draining'
    """Robots finish the step they are in and stop; a new revision follows."""
    FINISHED = 'finished'
    """Every step is done."""
    STUCK = 'stuck'
    """The steps left cannot run from the world's heights (the detail says why)."""


@dataclass(frozen=True)
class Revision:
    """What the coordinator publishes: the revision in force and how to run it.

    ``robots[slot]`` runs ``parts.parts[slot]`` (RUNNING); ``gone`` are members of the running
    revision whose actions left will never happen (DRAINING; waits on them are void).
    """

    plan_id: str
    epoch: str
    number: int
    phase: Phase
    robots: tuple[str, ...] = ()
    parts: Optional[RobotParts] = None
    gone: tuple[str, ...] = ()
    detail: str = ''


@dataclass
class GraphRun:
    """The revisions of one plan's build; see the module docstring.

    ``planned_robots`` is the team size the plan was made for; ``clock`` gives seconds.
    """

    plan: Plan
    plan_id: str
    planned_robots: int
    epoch: str
    clock: Callable[[], float]
    gather_seconds: float = 5.0
    phase: Phase = Phase.GATHERING
    number: int = NO_REVISION
    robots: tuple[str, ...] = ()
    parts: Optional[RobotParts] = None
    detail: str = ''
    _gone: set[str] = field(default_factory=set)
    _stopped: dict[str, bool] = field(default_factory=dict)
    """Per member that counted in the running revision, whether it stopped."""
    world_mark: int = 0
    """The world's count of accepted actions after the latest action a robot counted: a world
    state to cut a revision from must be at least that fresh."""
    _first_robot: Optional[float] = None
    _cutting: bool = False

    @property
    def revision(self) -> Revision:
        """The revision to publish now."""
        return Revision(self.plan_id, self.epoch, self.number, self.phase, self.robots,
                        self.parts, tuple(sorted(self._gone)), self.detail)

    # -- events --------------------------------------------------------------------------

    def robot_seen(self) -> None:
        """A robot is there: the gathering time runs from the first."""
        if self._first_robot is None:
            self._first_robot = self.clock()

    def gathered_for(self) -> float:
        """Seconds since the first robot came (0 before one did)."""
        return 0.0 if self._first_robot is None else self.clock() - self._first_robot

    def joined(self, robot_id: str, resuming: bool) -> bool:
        """A robot registered; ``resuming``: it keeps its place (only its session was lost).
        Whether the revision to publish changed."""
        self.robot_seen()
        if self.phase not in (Phase.RUNNING, Phase.DRAINING):
            return False
        member = robot_id in self.robots
        if member and resuming:
            return False
        if member:
            self._gone.add(robot_id)
        return self._drain()

    def gone(self, robot_id: str) -> bool:
        """A robot's lease lapsed, or it failed. Whether the revision to publish changed."""
        if robot_id not in self.robots or self.phase not in (Phase.RUNNING, Phase.DRAINING):
            return False
        self._gone.add(robot_id)
        return self._drain()

    def counted(self, robot_id: str, epoch: str, number: int, stopped: bool, stranded: bool,
                world_actions: int) -> bool:
        """A robot published its count of completed actions of revision ``number``: whether it
        stopped, and how fresh the world was after its last action. Returns whether the robot is
        newly *stranded*: stopped on the grid, unable to get home (the caller takes its body off
        the world; it is gone). A count of another revision, or of a robot that is no member,
        changes nothing: a forged count's freshness would hold every later cut back for good."""
        if epoch != self.epoch or number != self.number or robot_id not in self.robots:
            return False
        self.world_mark = max(self.world_mark, world_actions)
        self._stopped[robot_id] = stopped
        if stranded and robot_id not in self._gone:
            self.gone(robot_id)
            return True
        return False

    def finished(self) -> bool:
        """Every step is done: the build ends. Whether the revision to publish changed."""
        if self.phase == Phase.FINISHED:
            return False
        self.phase, self.detail = Phase.FINISHED, ''
        return True

    def _drain(self) -> bool:
        self.phase = Phase.DRAINING
        return True

    # -- revisions -----------------------------------------------------------------------

    def heard_by_all(self) -> bool:
        """Whether every member of the running revision has counted in it (so has it)."""
        return all(rid in self._stopped or rid in self._gone for rid in self.robots)

    def ended(self) -> bool:
        """Whether every member of the running revision stopped or is gone."""
        return all(rid in self._gone or self._stopped.get(rid, False)
                   for rid in self.robots)

    def cut_due(self, live: Collection[str]) -> bool:
        """Whether a new revision should be cut now for the ``live`` robots (holding a lease):
        gathering is over, or the running revision ended; never while one is being cut."""
        if self._cutting or not live or self.phase in (Phase.FINISHED, Phase.STUCK):
            return False
        if self.phase == Phase.GATHERING:
            waited = self._first_robot is not None and self.gathered_for() >= self.gather_seconds
            return len(live) >= self.planned_robots or waited
        return self.ended()

    def cutting(self) -> None:
        """The caller started cutting a revision (in the background)."""
        self._cutting = True

    def adopt(self, robots: tuple[str, ...], parts: RobotParts) -> Revision:
        """The next revision: ``robots[slot]`` runs ``parts.parts[slot]``."""
        self._cutting = False
        self.number += 1
        self.phase, self.detail = Phase.RUNNING, ''
        self.robots, self.parts = robots, parts
        self._gone.clear()
        self._stopped.clear()
        return self.revision

    def stuck(self, reason: str) -> Revision:
        """No revision can be cut: the steps left cannot run (``reason``)."""
        self._cutting = False
        self.phase, self.detail = Phase.STUCK, reason
        return self.revision
