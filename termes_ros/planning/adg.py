"""Action dependency graph of a timed schedule: robust execution with delays (ROS-free).

After Hoenig et al., "Persistent and robust execution of MAPF schedules in warehouses" (RA-L
2019). A collision-free timed schedule (:func:`~termes_ros.planning.dag.dag_schedule`) gives
every robot its own ordered actions (:func:`~termes_ros.planning.timing.actions` of its steps,
in start order; a speed-aware schedule times them in ticks, each robot's actions as long as its
pace, and the order on a cell is still the order of their starts, with the same one tie). An
action *uses* cells: a move the cell it leaves and the cell it enters (grid cells only: the
reservoir holds any number), a block operation the cell it acts on. An action
of robot ``j`` waits until every action of another robot that uses one of its cells earlier in
the schedule is done (ties at one time unit: the action leaving the cell first, the only tie a
collision-free schedule allows). Robots run at their own pace otherwise.

Why it is safe: on every cell, the actions of all robots happen in the schedule's order, and a
robot enters a cell only once the robot before it there has finished leaving it; so the heights
every action meets are the schedule's (which the referee accepted) and no two robots are ever
on one cell, swap, or touch a block under a robot, whatever the delays. Why it cannot deadlock:
every dependency points from an earlier (time, tie) key to a later one, so the graph is acyclic,
and the earliest unfinished action always has every dependency done.

Dependencies are kept short: per cell only the last earlier action, when another robot's (the
rest follow by transitivity). Each is a pair ``(robot, index)``: done once that robot completed
more than ``index`` actions, so a robot need only hear how many actions the others completed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from termes_ros.planning.plan import Cell, Plan
from termes_ros.planning.simulate import GROUND
from termes_ros.planning.timing import BLOCK, MOVE, Action, Timed, actions


@dataclass(frozen=True)
class PlannedAction:
    """One action of one robot: the step it belongs to, its scheduled start (time unit, or
    tick), the action,
    and the ``(robot, index)`` actions of other robots it waits for."""

    step: int
    time: int
    action: Action
    waits_for: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class ActionGraph:
    """Per robot (0..robots-1) its actions in order."""

    robots: list[list[PlannedAction]]

    @property
    def size(self) -> int:
        """Actions in the graph."""
        return sum(len(a) for a in self.robots)


def cells_used(act: Action) -> tuple[Cell, ...]:
    """The grid cells an action uses (module docstring)."""
    if act.kind == MOVE:
        return tuple(c for c in (act.src, act.dst) if c is not GROUND)
    if act.kind == BLOCK:
        return (act.dst,)
    return ()


def action_graph(plan: Plan, timed: list[Timed], robots: int,
                 ticks: Sequence[int] | None = None) -> ActionGraph:
    """The action dependency graph of ``timed`` (a valid, collision-free schedule of ``plan``
    on ``robots`` robots, with ``ticks`` per action of each robot if it has them: times are
    then ticks, and actions are ordered by the tick they start). O(A log A) for A actions."""
    own: list[list[tuple[int, int, Action]]] = [[] for _ in range(robots)]
    for t in sorted(timed, key=lambda t: t.start):
        for act in actions(plan.steps[t.step], 1 if ticks is None else ticks[t.robot]):
            own[t.robot].append((t.step, t.start + act.offset, act))
    uses = []
    for r, acts in enumerate(own):
        for k, (_, time, act) in enumerate(acts):
            for cell in cells_used(act):
                leaving = act.kind == MOVE and act.src == cell
                uses.append((time, 0 if leaving else 1, cell, r, k))
    uses.sort(key=lambda u: (u[0], u[1], u[3], u[4]))
    last: dict[Cell, tuple[int, int]] = {}
    waits: list[list[set[tuple[int, int]]]] = [[set() for _ in acts] for acts in own]
    for _, _, cell, r, k in uses:
        before = last.get(cell)
        if before is not None and before[0] != r:
            waits[r][k].add(before)
        last[cell] = (r, k)
    return ActionGraph([[PlannedAction(step, time, act, tuple(sorted(waits[r][k])))
                         for k, (step, time, act) in enumerate(acts)]
                        for r, acts in enumerate(own)])


class Progress:
    """How many actions each robot has completed; answers whether an action may start."""

    def __init__(self, robots: int) -> None:
        self.done = [0] * robots

    def ready(self, action: PlannedAction) -> bool:
        """Whether every action ``action`` waits for is done. O(dependencies)."""
        return all(self.done[r] > k for r, k in action.waits_for)

    def complete(self, robot: int, index: int) -> None:
        """Robot ``robot`` completed its action ``index`` (actions complete in order)."""
        self.done[robot] = max(self.done[robot], index + 1)
