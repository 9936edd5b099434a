"""The makespan objective: a local search over trees judged by a K-robot schedule.

The step-count search (:mod:`~termes_ros.planning.search`) makes plans of few steps, but a team
is judged by when its last robot is back: a tree whose trips all pass one entry, or whose tall
cells hang on one long chain of dependent steps, keeps the robots waiting however few steps it
has. This search walks the same moves (the flips of
:class:`~termes_ros.planning.search.TreeSearchState`, through the ground node too, so entries
move) and judges every tree by

    objective = proxy makespan + weight * steps,

where the *proxy* is :func:`proxy_makespan`: one collision-free list schedule of the tree's plan
with critical-path priority (:func:`~termes_ros.planning.dag.list_schedule`), the first of the two
schedules :func:`~termes_ros.planning.dag.dag_schedule` tries, so the real scheduler's makespan
on the final plan is never above it (half its cost; ``docs/planning.md`` gives the figures).

Search: draw a non-tree edge and one of the edges of the cycle it closes, at random, among the
flips that leave the caps room for markers; re-plan the tree (the planner's
:func:`~termes_ros.planning.planner.plan_on_tree`) and keep the flip if the objective, then the
steps, do not rise (ties taken: the proxy is an integer with wide plateaus), else flip back.
The best tree seen (objective, then steps) is returned. The planner starts it from the better
(by the objective) of its tree kind and, when no kind is given, ``rays`` where it keeps the site
(:func:`rays_on_site`). Cost per tried flip: one marker DP of
the tree, one step expansion and one list schedule, far more than a step-count flip: it is meant
for small plans.
"""

from __future__ import annotations

from dataclasses import dataclass
import random
import time
from typing import Callable

from termes_ros.planning.dag import list_schedule
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.markers import INF, TreeDP
from termes_ros.planning.plan import Plan
from termes_ros.planning.rooted_tree import RootedTree
from termes_ros.planning.search import TreeSearchState
from termes_ros.planning.timing import makespan
from termes_ros.planning.trees import build_tree
from termes_ros.planning.workspace import Workspace

STEPS = 'steps'
MAKESPAN = 'makespan'
OBJECTIVES = (STEPS, MAKESPAN)
"""``termes plan --objective`` values: what the local search minimises."""

PlanOf = Callable[[RootedTree], Plan]
"""Makes the plan of a tree (the planner's :func:`~termes_ros.planning.planner.plan_on_tree`)."""


def proxy_makespan(plan: Plan, robots: int) -> int:
    """Makespan of one collision-free list schedule of ``plan`` on ``robots`` robots,
    critical-path priority: an upper bound on the ``dag_schedule`` makespan."""
    return makespan(plan, list_schedule(plan, robots))


@dataclass
class MakespanResult:
    """Outcome of a makespan search: the best tree, its proxy and objective, and the effort."""

    tree: RootedTree
    proxy: int
    initial_proxy: int
    objective: float
    flips: int
    """Flips tried (each judged); ``kept``: those that did not raise the objective."""
    kept: int
    iterations: int
    seconds: float


def objective(plan: Plan, robots: int, weight: float) -> tuple[float, int, int]:
    """``(proxy + weight * steps, steps, proxy)`` of ``plan``: what the search minimises."""
    proxy = proxy_makespan(plan, robots)
    return proxy + weight * len(plan.steps), len(plan.steps), proxy


def rays_on_site(ws: Workspace, seed: int = 0) -> RootedTree | None:
    """The ``rays`` forest of ``ws``'s grid if it keeps ``ws``'s site, else None.

    ``rays`` ignores sites (:func:`~termes_ros.planning.trees.build_tree` refuses it on one),
    but where every border cell is an entry, no cell is closed and the caps leave its tree
    markers (as in ReRamp's 12x12 grids under ``lam``), its short parallel trips make a better
    start for the makespan than ``ramps``. ``ws`` has a site. O(n) plus one marker DP.
    """
    if ws.closed or set(ws.entry_candidates()) != set(ws.border_ids()):
        return None
    tree = build_tree(Workspace(ws.structure, ws.pad), 'rays', seed=seed)
    try:
        TreeDP(ws.target_flat, tree.parent, tree.root, ws.caps)
    except TermesInputError:  # the caps leave this tree no markers
        return None
    return tree


def best_start(trees: dict[str, RootedTree], plan_of: PlanOf, robots: int, weight: float
               ) -> tuple[str, RootedTree]:
    """The ``(kind, tree)`` of ``trees`` (kind -> tree) of the least objective, then steps."""
    return min(trees.items(), key=lambda kt: objective(plan_of(kt[1]), robots, weight)[:2])


def makespan_search(ws: Workspace, tree: RootedTree, plan_of: PlanOf, robots: int,
                    max_flips: int, seed: int = 0, weight: float = 0.0,
                    progress: Callable[[int, int, int], None] | None = None
                    ) -> MakespanResult:
    """Search from ``tree``, trying ``max_flips`` flips (module doc); the best tree seen.

    ``plan_of`` makes a tree's plan; ``robots`` (>= 1) the team size K; ``weight`` (>= 0) the
    price of one step in time units. Every tried flip is judged, kept or not, so the cost is
    ``max_flips + 1`` plans and proxies; draws that find no legal flip are bounded by
    ``50 * max_flips + 1000``. ``progress(tried, proxy, best proxy)`` after every try.
    """
    if robots < 1:
        raise TermesInputError(f'robots must be at least 1, got {robots}')
    if weight < 0:
        raise TermesInputError(f'the steps weight must be non-negative, got {weight}')
    if max_flips < 0:
        raise TermesInputError(f'the number of flips must be non-negative, got {max_flips}')
    start = time.perf_counter()
    rng = random.Random(seed)
    state = TreeSearchState(ws, tree, entries='border')
    plan = plan_of(state.tree())
    current = objective(plan, robots, weight)
    best, best_tree = current, state.tree()
    initial = current[2]
    edges, in_tree = state.edges, state.in_tree
    flips = kept = iterations = 0
    limit = 50 * max_flips + 1000
    while flips < max_flips and iterations < limit:
        iterations += 1
        u, v = edges[rng.randrange(len(edges))]
        if (u, v) in in_tree:
            continue
        a, b = state.tree_paths(u, v)
        legal = [m for m in state.cycle_moves(u, v, a, b) if state.score + m[3] < INF]
        if not legal:
            continue
        path, hang, _, _ = legal[rng.randrange(len(legal))]
        old_parent = state.parent[path[-1]]
        state.flip(path, hang)
        plan = plan_of(state.tree())
        judged = objective(plan, robots, weight)
        flips += 1
        if judged[:2] > current[:2]:
            state.flip(path[::-1], old_parent)  # back: re-add the removed edge
        else:
            current = judged
            kept += 1
            if judged[:2] < best[:2]:
                best, best_tree = judged, state.tree()
        if progress is not None:
            progress(flips, judged[2], best[2])
    return MakespanResult(tree=best_tree, proxy=best[2], initial_proxy=initial,
                          objective=best[0], flips=flips, kept=kept, iterations=iterations,
                          seconds=time.perf_counter() - start)
