"""DAG rules: the dependencies physics really needs, and a collision-free list schedule.

Dependencies. Step ``i`` *reads* the cells of its path (it walks on them, and its action depends
on the height of the last one) and *writes* its target. Two steps conflict when one writes a
cell the other reads or writes; a conflicting pair keeps the plan order, the later one starting
after the earlier one ends. Every step then sees, on every cell it reads or writes, the heights
of the sequential plan, so every move and block operation stays legal whatever else runs at the
same time, and no block lands on a cell a robot is standing on (that robot's step reads it).
The wave barrier of the paper rules is gone. :func:`dag_predecessors` keeps, per cell, only the
last writer and the readers since it, so its transitive closure is exactly the set of
conflicting pairs while the lists stay short.

Collisions are modelled (see :mod:`termes_ros.planning.timing`): the list scheduler keeps a
reservation table of every robot's cell at every time and every edge crossing, and starts a step
only when its whole rigid trajectory (no waiting inside a step) is free of vertex and swap
conflicts with the steps already running.

List scheduling: event-driven over unit time; at each time the ready steps (every predecessor
finished) are tried in decreasing *bottom level* (the longest chain of durations from the step
to the end of the DAG, the critical-path priority), ties by plan order, on the free robots.
"""

from __future__ import annotations

import heapq

from termes_ros.planning.plan import Plan
from termes_ros.planning.timing import MOVE, Timed, actions, duration, positions


def dag_predecessors(plan: Plan) -> list[list[int]]:
    """For every step, the earlier steps it must wait for (sorted ids). O(total path length)."""
    last_writer: dict = {}
    readers: dict = {}
    preds: list[list[int]] = []
    for i, step in enumerate(plan.steps):
        mine = set()
        for cell in step.path:
            if cell in last_writer:
                mine.add(last_writer[cell])
            readers.setdefault(cell, []).append(i)
        cell = step.cell
        if cell in last_writer:
            mine.add(last_writer[cell])
        mine.update(readers.pop(cell, ()))
        last_writer[cell] = i
        mine.discard(i)
        preds.append(sorted(mine))
    return preds


def bottom_levels(plan: Plan, preds: list[list[int]]) -> list[int]:
    """Longest chain of step durations from each step to a sink, the step included. O(V + E)."""
    level = [duration(s) for s in plan.steps]
    for i in range(len(plan.steps) - 1, -1, -1):
        for p in preds[i]:
            level[p] = max(level[p], duration(plan.steps[p]) + level[i])
    return level


def lower_bound(plan: Plan, robots: int, preds: list[list[int]] | None = None) -> dict[str, int]:
    """``max(critical path, ceil(total work / robots))`` for schedules under the DAG rules.

    Returns ``{'critical_path', 'work', 'bound'}`` in time units.
    """
    if preds is None:
        preds = dag_predecessors(plan)
    critical = max(bottom_levels(plan, preds), default=0)
    work = sum(duration(s) for s in plan.steps)
    return {'critical_path': critical, 'work': work, 'bound': max(critical, -(-work // robots))}


class _Reservations:
    """Which step holds each ``(cell, time)`` and each directed edge crossing per time unit."""

    def __init__(self) -> None:
        self.cells: set = set()
        self.moves: set = set()

    def free(self, where: list, moves: list, start: int) -> bool:
        """Whether a trajectory (relative positions and moves) started at ``start`` fits."""
        cells = self.cells
        for k, cell in where:
            if (cell, start + k) in cells:
                return False
        crossing = self.moves
        for k, src, dst in moves:
            if (dst, src, start + k) in crossing:
                return False
        return True

    def reserve(self, where: list, moves: list, start: int) -> None:
        """Book a trajectory started at ``start``."""
        self.cells.update((cell, start + k) for k, cell in where)
        self.moves.update((src, dst, start + k) for k, src, dst in moves)


def list_schedule(plan: Plan, robots: int,
                  preds: list[list[int]] | None = None) -> list[Timed]:
    """Schedule the plan on ``robots`` robots under the DAG rules (module docstring).

    Returns one :class:`Timed` per step, indexed by step id. O(T R L) in the worst case for T
    time units, R ready steps and L path length; in practice near O(total actions).
    """
    steps = plan.steps
    n = len(steps)
    if preds is None:
        preds = dag_predecessors(plan)
    level = bottom_levels(plan, preds)
    succs: list[list[int]] = [[] for _ in range(n)]
    waiting = [len(p) for p in preds]
    for i, ps in enumerate(preds):
        for p in ps:
            succs[p].append(i)
    where = [[(k, c) for k, c in enumerate(positions(s)) if c is not None] for s in steps]
    moves = [[(a.offset, a.src, a.dst) for a in actions(s) if a.kind == MOVE] for s in steps]
    ready = [(-level[i], i) for i in range(n) if not waiting[i]]
    heapq.heapify(ready)
    free = list(range(robots))
    running: list[tuple[int, int, int]] = []
    table = _Reservations()
    out: list[Timed | None] = [None] * n
    t = 0
    done = 0
    while done < n:
        while running and running[0][0] <= t:
            _, robot, i = heapq.heappop(running)
            heapq.heappush(free, robot)
            done += 1
            for s in succs[i]:
                waiting[s] -= 1
                if not waiting[s]:
                    heapq.heappush(ready, (-level[s], s))
        blocked = []
        while free and ready:
            item = heapq.heappop(ready)
            i = item[1]
            if table.free(where[i], moves[i], t):
                robot = heapq.heappop(free)
                table.reserve(where[i], moves[i], t)
                out[i] = Timed(i, robot, t)
                heapq.heappush(running, (t + duration(steps[i]), robot, i))
            else:
                blocked.append(item)
        for item in blocked:
            heapq.heappush(ready, item)
        if free and ready:
            t += 1
        elif running:
            t = running[0][0]
    return out  # type: ignore[return-value]
