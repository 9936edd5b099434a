"""The rest of a build, scheduled over the robots it has now (ROS-free).

A live build runs a collision-free schedule as an action dependency graph
(:mod:`termes_ros.planning.adg`). When a robot dies or joins, the steps not done yet are
scheduled again over the robots that are live, from the heights the world shows, with every
robot at the reservoir. That is sound when the done steps are closed under the plan's physical
dependencies (every predecessor of a done step is done): then the steps left, in plan order,
run from those heights exactly as they would have in the whole plan, so the DAG scheduler's
guarantee holds for them. The graph execution keeps the done steps closed (a step's block moves
only after every earlier action on its cells); :func:`rest_error` checks it anyway, by running
the steps left on the heights given.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Collection, Optional, Sequence

from termes_ros.planning.adg import action_graph
from termes_ros.planning.dag import dag_schedule
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan
from termes_ros.planning.simulate import simulate_steps
from termes_ros.planning.timing import Heights, TICKS, action_ticks, makespan, replay


@dataclass(frozen=True)
class RobotPart:
    """One robot's share of a schedule: its steps (plan step ids) in order, and the waits of
    its actions as ``(action, slot, index)``: its action number ``action`` (counted over its
    steps' actions, from 0) may start once the robot in ``slot`` completed more than ``index``
    actions."""

    steps: tuple[int, ...]
    waits: tuple[tuple[int, int, int], ...]


@dataclass(frozen=True)
class RobotParts:
    """A schedule of the steps left, per robot slot, and its offline makespan (time units,
    rounded up for a speed-aware schedule)."""

    parts: tuple[RobotPart, ...]
    makespan: int

    @property
    def steps(self) -> int:
        """Steps the schedule holds."""
        return sum(len(p.steps) for p in self.parts)


def remaining_plan(plan: Plan, done: Collection[int]) -> tuple[Plan, list[int]]:
    """The plan reduced to its steps not in ``done`` (in plan order, renumbered from 0), and
    each kept step's original id. O(steps)."""
    kept = [s for s in plan.steps if s.id not in done]
    return (replace(plan, steps=[replace(s, id=k) for k, s in enumerate(kept)]),
            [s.id for s in kept])


def rest_error(plan: Plan, done: Collection[int], heights: Heights) -> Optional[str]:
    """Why the steps left cannot run from ``heights`` in plan order (None: they can, and end at
    the target). O(total path length of the steps left)."""
    rest, ids = remaining_plan(plan, done)
    result = simulate_steps(plan.target, plan.entries, rest.steps, heights)
    if result.ok:
        return None
    if result.step_id is not None:
        return f'step {ids[result.step_id]} cannot run from the heights now: {result.error}'
    return result.error


def schedule_rest(plan: Plan, done: Collection[int], heights: Heights, robots: int,
                  speeds: Optional[Sequence[float]] = None) -> RobotParts:
    """A collision-free schedule of the steps not in ``done`` over ``robots`` robots, starting
    from ``heights`` with every robot at the reservoir, as per-robot parts of its action
    dependency graph. ``speeds``: the robots' nominal speed factors, by slot (default all 1): the
    schedule then gives more work to faster robots (:func:`~termes_ros.planning.timing.
    action_ticks`). Checked by the referee; TermesInputError when the steps left cannot run
    from ``heights`` or the speeds do not fit. Costs one DAG schedule of the steps left (more
    with uneven speeds: :func:`~termes_ros.planning.dag.list_schedule`).
    """
    if robots < 1:
        raise TermesInputError(f'robot count must be at least 1, got {robots}')
    if speeds is not None and len(speeds) != robots:
        raise TermesInputError(f'{len(speeds)} speed factors for {robots} robots')
    try:
        ticks = action_ticks(speeds)
    except ValueError as exc:
        raise TermesInputError(str(exc)) from None
    err = rest_error(plan, done, heights)
    if err:
        raise TermesInputError(err)
    rest, ids = remaining_plan(plan, done)
    timed = dag_schedule(rest, robots, start=heights, ticks=ticks)
    check = replay(rest, timed, robots, start=heights, ticks=ticks)
    if not check.ok:
        raise TermesInputError(f'the schedule of the steps left is invalid: {check.error}')
    graph = action_graph(rest, timed, robots, ticks)
    parts = []
    for acts in graph.robots:
        steps: list[int] = []
        waits = []
        covered: dict[int, int] = {}  # per other slot, the highest index waited for so far
        for k, act in enumerate(acts):
            if not steps or steps[-1] != ids[act.step]:
                steps.append(ids[act.step])
            for slot, index in act.waits_for:
                # the robot's actions run in order, so a wait no higher than one an earlier
                # action of it had is released already
                if index > covered.get(slot, -1):
                    covered[slot] = index
                    waits.append((k, slot, index))
        parts.append(RobotPart(tuple(steps), tuple(waits)))
    span = makespan(rest, timed, ticks)
    return RobotParts(tuple(parts), span if ticks is None else -(-span // TICKS))
