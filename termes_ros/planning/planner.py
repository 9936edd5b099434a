"""The planner façade: structure -> workspace -> tree -> markers -> steps -> Plan.

This is what the ``termes`` verbs and the planner node call, with a :class:`PlannerOptions`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.expand import LEVEL, expand_steps
from termes_ros.planning.makespan import (best_start, makespan_search, MAKESPAN, OBJECTIVES,
                                          rays_on_site, STEPS)
from termes_ros.planning.markers import TreeDP
from termes_ros.planning.plan import Plan
from termes_ros.planning.rooted_tree import RootedTree
from termes_ros.planning.search import local_search
from termes_ros.planning.site import SiteSpec
from termes_ros.planning.trees import build_tree
from termes_ros.planning.trips import shorten_trips
from termes_ros.planning.workspace import Workspace


@dataclass(frozen=True)
class PlannerOptions:
    """How :func:`make_plan` plans: the one place the planner's defaults are defined.

    The ``termes`` flags and the planner node's parameters read their defaults from here.
    ``tree``: a kind of :data:`~termes_ros.planning.trees.TREE_KINDS` (None: ``mst``, or
    ``ramps`` on a site);
    ``pad``: rings of zeros added (None: :func:`~termes_ros.planning.workspace.default_pad`);
    ``seed``: the seed of every random choice; ``order``: the step order within a wave
    (:data:`~termes_ros.planning.expand.ORDERS`); ``short_trips``: walk the shortest way over
    the cells no step builds on (:func:`plan_on_tree`); ``search_flips``, ``cycle_filter``,
    ``entries`` ('corner' or 'border'), ``return_best``: the local search
    (:func:`~termes_ros.planning.search.local_search`; none when ``search_flips`` is 0 and
    ``entries`` is 'corner'); ``root``: the entry cell of a rooted tree (a border cell of the
    padded grid; None: the top-left corner); ``objective``: what the local search minimises
    (:data:`~termes_ros.planning.makespan.OBJECTIVES`: ``steps``, the paper's, or
    ``makespan``, the ``robots``-robot makespan proxy plus ``steps_weight`` per step, searched
    by :func:`~termes_ros.planning.makespan.makespan_search` for ``search_flips`` tried flips).
    """

    tree: str | None = None
    pad: int | None = None
    seed: int = 0
    order: str = LEVEL
    short_trips: bool = True
    search_flips: int = 0
    cycle_filter: int | None = None
    entries: str = 'corner'
    return_best: bool = True
    root: tuple[int, int] | None = None
    objective: str = STEPS
    robots: int = 1
    steps_weight: float = 0.0


TEAM_TREE = 'rays'
"""The tree a team of several robots plans on unless told otherwise: its entries on every side
let robots work in parallel (on a single-entry tree they queue in one-cell corridors)."""


def tree_for_team(tree: str | None, robots: int) -> str:
    """``tree`` if given (not None or ''), else :data:`TEAM_TREE` for more than one robot and
    ``mst`` for one."""
    if tree:
        return tree
    return TEAM_TREE if robots > 1 else 'mst'


def plan_on_tree(ws: Workspace, tree: RootedTree, extra: dict | None = None,
                 order: str = PlannerOptions.order,
                 short_trips: bool = PlannerOptions.short_trips) -> Plan:
    """The plan the marker DP gives on ``tree`` (score == number of steps).

    ``order`` is the step order within a wave (:func:`~termes_ros.planning.expand.expand_steps`).
    With ``short_trips`` the cells no step builds on are re-hung as shortest paths from the
    root (:func:`~termes_ros.planning.trips.shorten_trips`: the same markers and steps, shorter
    walks); the plan's tree is then that tree.

    ``tree`` spans the grid, or the grid plus the virtual ground node ``ws.n`` as its root (a
    forest whose entries are the ground's children). On a site the markers keep to its caps and
    the plan carries the site (extra key ``site``, :meth:`~termes_ros.planning.site.Site.to_dict`).
    """
    dp = TreeDP(ws.target_flat, tree.parent, tree.root, ws.caps)
    markers = dp.global_markers()
    if short_trips:
        tree = shorten_trips(ws, tree, markers)
    steps = expand_steps(ws, tree, markers, order)
    if len(steps) != dp.score:
        raise AssertionError(f'tree score {dp.score} != {len(steps)} steps')
    parent = [ws.cell_of(v) + ws.cell_of(p)
              for v, p in enumerate(tree.parent[:ws.n]) if 0 <= p < ws.n]
    entries = tree.children[ws.n] if tree.root == ws.n else [tree.root]
    extra = dict(extra or {}, trips='short' if short_trips else 'tree')
    if ws.site is not None:
        extra['site'] = ws.site.to_dict()
    return Plan(structure=ws.structure.tolist(), pad=ws.pad, target=ws.target.tolist(),
                entries=[ws.cell_of(e) for e in entries], parent=parent, steps=steps,
                score=dp.score, extra=extra)


def make_plan(structure: object, options: PlannerOptions = PlannerOptions(),
              progress: Callable[[int, int, int], None] | None = None,
              site: SiteSpec | None = None, **changes: Any) -> Plan:
    """Plan the construction of ``structure`` (a matrix of heights) as ``options`` say.

    ``changes`` replace fields of ``options`` (``make_plan(H, tree='rbr', seed=3)``);
    ``progress(flips, score, best)`` is called after every flip of the local search. The plan's
    extra keys record ``tree``, ``seed``, ``order``, ``trips`` and, after a search, ``search``.
    ``site`` (:mod:`~termes_ros.planning.site`): the site's constraints; it gives the default
    pad and the entries (``root`` and ``entries`` do not apply), and the tree is ``ramps``
    (when ``tree`` is None; without a site None is ``mst``). TermesInputError on bad input, and
    (one line, why) for a site that cannot be built (TypeError for a field that does not
    exist). With the ``makespan`` objective the default tree is ``rays`` (on a site the better
    of ``ramps`` and, where it keeps the site, ``rays``) and the extra key ``search`` records
    the makespan search.
    """
    opts = replace(options, **changes)
    if opts.objective not in OBJECTIVES:
        raise TermesInputError(f'objective must be one of {", ".join(OBJECTIVES)}, got '
                               f'{opts.objective!r}')
    ws = Workspace(structure, opts.pad, site)
    if opts.tree:
        tree = opts.tree
    elif site is not None:
        tree = 'ramps'
    else:
        tree = TEAM_TREE if opts.objective == MAKESPAN else 'mst'
    if site is not None and opts.root is not None:
        raise TermesInputError('a site gives its own entries: a root does not apply')
    rooted = build_tree(ws, tree, seed=opts.seed, root=opts.root)
    extra: dict = {'tree': tree, 'seed': opts.seed, 'order': opts.order}
    if opts.objective == MAKESPAN:
        def plan_of(t: RootedTree) -> Plan:
            return plan_on_tree(ws, t, order=opts.order, short_trips=opts.short_trips)
        starts = {tree: rooted}
        rays = None if opts.tree or site is None else rays_on_site(ws, opts.seed)
        if rays is not None:
            starts[TEAM_TREE] = rays
        tree, rooted = best_start(starts, plan_of, opts.robots, opts.steps_weight)
        extra['tree'] = tree
        found = makespan_search(ws, rooted, plan_of, opts.robots, opts.search_flips,
                                seed=opts.seed, weight=opts.steps_weight, progress=progress)
        rooted = found.tree
        extra['search'] = {'objective': MAKESPAN, 'robots': opts.robots,
                           'steps_weight': opts.steps_weight, 'flips': found.flips,
                           'kept': found.kept, 'initial_proxy': found.initial_proxy,
                           'best_proxy': found.proxy, 'seconds': round(found.seconds, 3)}
    elif opts.search_flips or opts.entries != 'corner':
        result = local_search(ws, rooted, opts.search_flips, cycle_filter=opts.cycle_filter,
                              seed=opts.seed, entries=opts.entries,
                              return_best=opts.return_best, progress=progress)
        rooted = result.tree
        extra['search'] = {'flips': result.flips, 'cycle_filter': opts.cycle_filter,
                           'entries': opts.entries, 'initial_score': result.initial_score,
                           'best_score': result.best_score, 'final_score': result.final_score,
                           'seconds': round(result.seconds, 3)}
    return plan_on_tree(ws, rooted, extra=extra, order=opts.order, short_trips=opts.short_trips)
