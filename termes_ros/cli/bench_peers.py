"""``termes bench peers``: termes beside ReRamp on ReRamp's own instances (docs/peers.md).

For each of the six standard structures in ReRamp's grids (``grids`` of
``config/peers/reramp.json``: 10x10 and 12x12, the outer ring at height 0 the entry ring), plans
with termes in that geometry: the grid at pad 0 under the ``lam`` site, so termes enters from
every ring cell and never builds on the ring, as ReRamp. The candidates are the ``ramps`` tree
with ``--seeds`` seeds, each without search, with ``--flips``, after that many flips of
step-count search, and after ``--makespan-flips`` tried flips of the makespan search for K
robots (:mod:`~termes_ros.planning.makespan`), and the ``rays`` and ``mst`` trees planned
without the site, kept only where their plans keep it. Every candidate is checked by the
simulator with the ``lam`` site, scheduled with the collision-free DAG rules for ReRamp's robot
count K and refereed by the timed replay (collisions on). The row keeps the candidate of the
shortest makespan (fewer block operations on a tie) and prints it beside ReRamp's block
operations and ``entry_time 2`` makespan (our time units). Targets: makespan and block
operations at most ReRamp's on every row.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import time
from typing import Iterator

from termes_ros.cli.options import bounded_int
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.makespan import MAKESPAN
from termes_ros.planning.plan import ADD, Plan
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import DAG, make_schedule
from termes_ros.planning.simulate import simulate
from termes_ros.planning.site import LAM_SITE, Site
from termes_ros.planning.structure import STANDARD_STRUCTURES as STANDARD, STRUCTURES_DIR
from termes_ros.planning.timing import replay

PEERS_FILE = STRUCTURES_DIR.parent / 'peers' / 'reramp.json'
"""ReRamp's recorded figures (docs/peers.md), beside the structure library."""
GEOMETRIES = ('10x10', '12x12')
TIMING = 'entry_time_2'
"""ReRamp's timing whose trips last as long as ours (docs/peers.md, Time units)."""
MAKESPAN_FLIPS = 1500
"""Default tries of the makespan search per seed (docs/peers.md: what fewer gave)."""
OPEN_TREES = ('rays', 'mst')
"""Trees planned without the site, kept where their plans keep it anyway."""


@dataclass(frozen=True)
class Candidate:
    """One termes plan of a row and what became of it."""

    label: str
    plan: Plan | None
    makespan: int | None
    problem: str | None
    """Why the candidate was dropped (refused, off the site) or invalid; None when it counts."""
    invalid: bool = False
    """The plan failed the simulator on its own site or its schedule failed the referee."""


@dataclass(frozen=True)
class Row:
    """One structure in one grid: ReRamp's figures and termes's best candidate."""

    name: str
    geometry: str
    robots: int
    reramp_ops: int
    reramp_makespan: int
    candidates: tuple[Candidate, ...]

    @property
    def best(self) -> Candidate | None:
        """The valid candidate of the shortest makespan, fewer block operations on a tie."""
        kept = [c for c in self.candidates if c.problem is None]
        return min(kept, key=lambda c: (c.makespan, len(c.plan.steps)), default=None)

    @property
    def invalid(self) -> list[Candidate]:
        """Candidates whose plan or schedule failed a check."""
        return [c for c in self.candidates if c.invalid]


def load_peers() -> dict:
    """The data file's JSON object."""
    return json.loads(PEERS_FILE.read_text())


def candidate_plans(grid: list[list[int]], seeds: int, flips: int, robots: int,
                    makespan_flips: int) -> Iterator[tuple[str, Plan | None, str | None]]:
    """``(label, plan, refusal)`` of every candidate on ``grid`` at pad 0: ``ramps`` under
    ``lam`` per seed (without search, then with ``flips`` flips if any, then the makespan
    search for ``robots`` robots with ``makespan_flips`` tries if any, from ``rays`` where that
    keeps the site and starts better), then the open trees."""
    for seed in range(seeds):
        searches = [(f' {n} flips', dict(search_flips=n)) for n in sorted({0, flips})]
        if makespan_flips:
            searches.append((f' makespan {makespan_flips} flips',
                             dict(search_flips=makespan_flips, objective=MAKESPAN,
                                  robots=robots)))
        for suffix, options in searches:
            label = f'ramps seed {seed}' + (suffix if options['search_flips'] else '')
            try:
                plan = make_plan(grid, pad=0, seed=seed, site=LAM_SITE, **options)
            except TermesInputError as exc:
                yield label, None, str(exc)
                continue
            if plan.extra['tree'] != 'ramps':  # the makespan search started from rays
                label = label.replace('ramps', plan.extra['tree'], 1)
            yield label, plan, None
    for tree in OPEN_TREES:
        try:
            yield tree, make_plan(grid, pad=0, tree=tree), None
        except TermesInputError as exc:
            yield tree, None, str(exc)


def judge(label: str, plan: Plan, site: Site, robots: int) -> Candidate:
    """Check ``plan`` with the simulator and ``site``, schedule it for ``robots`` robots with
    the DAG rules and referee the schedule with collisions."""
    own = simulate(plan)
    if not own.ok:
        return Candidate(label, plan, None, f'failed the simulator: {own.error}', True)
    on_site = simulate(plan, site)
    if not on_site.ok:
        # a plan made under the site must keep it; an open tree's plan may not, and drops out
        return Candidate(label, plan, None, f'off the lam site: {on_site.error}',
                         'site' in plan.extra)
    schedule = make_schedule(plan, robots, DAG)
    verdict = replay(plan, schedule.timed, robots, collisions=True)
    if not verdict.ok:
        return Candidate(label, plan, None, f'schedule refused by the referee: '
                         f'{verdict.error}', True)
    return Candidate(label, plan, schedule.makespan, None)


def measure_row(data: dict, name: str, geometry: str, seeds: int, flips: int,
                makespan_flips: int) -> Row:
    """Plan, check, schedule and referee every candidate of ``name`` in ``geometry``."""
    grid = data['grids'][geometry][name]
    figures = data['results'][TIMING][name][geometry]
    robots = figures['robots']
    site = LAM_SITE.on_grid((len(grid), len(grid[0])), 0)
    candidates = []
    for label, plan, refusal in candidate_plans(grid, seeds, flips, robots, makespan_flips):
        if plan is None:
            candidates.append(Candidate(label, None, None, f'refused: {refusal}'))
        else:
            candidates.append(judge(label, plan, site, robots))
    return Row(name, geometry, robots, figures['block_operations'], figures['makespan'],
               tuple(candidates))


def _mark(ours: int, theirs: int) -> str:
    return 'yes' if ours <= theirs else 'NO'


def print_row(row: Row, seconds: float) -> tuple[bool, bool]:
    """Print ``row`` (and its invalid candidates); whether termes met each target on it."""
    best = row.best
    head = f'{row.name:<16} {row.geometry:>5} {row.robots:>3} {row.reramp_ops:>7} ' \
           f'{row.reramp_makespan:>8}'
    if best is None:
        print(f'{head}  no candidate planned and passed the checks ({seconds:.1f} s)')
        ok_ops = ok_span = False
    else:
        ops = len(best.plan.steps)
        adds = sum(s.op == ADD for s in best.plan.steps)
        ok_ops, ok_span = ops <= row.reramp_ops, best.makespan <= row.reramp_makespan
        search = best.plan.extra.get('search', {})
        proxy = f', proxy {search["best_proxy"]}' if search.get('objective') else ''
        print(f'{head} {f"{adds} + {ops - adds}":>9} {ops:>4} {best.makespan:>8} '
              f'{_mark(ops, row.reramp_ops):>4} {_mark(best.makespan, row.reramp_makespan):>5}'
              f'  {best.label}{proxy} ({seconds:.1f} s)', flush=True)
    for candidate in row.invalid:
        print(f'    INVALID {candidate.label}: {candidate.problem}')
    return ok_ops, ok_span


def run(args: argparse.Namespace) -> int:
    """Measure and print every row; exit code 1 if a target is missed or a check failed."""
    data = load_peers()
    geometries = GEOMETRIES if args.geometry is None else (args.geometry,)
    searches = ', '.join(['no search'] + [f'{args.flips} flips'] * bool(args.flips)
                         + [f'makespan search of {args.makespan_flips} flips']
                         * bool(args.makespan_flips))
    print(f'termes beside {data["peer"]} ({data["commit"][:7]}), makespans in our units '
          f'(ReRamp: entry_time 2); termes: lam site at pad 0, best of ramps x {args.seeds} '
          f'seeds ({searches}) and {"/".join(OPEN_TREES)} where they keep the site, DAG rules '
          "with collisions for ReRamp's K")
    print(f'{"structure":<16} {"grid":>5} {"K":>3} {"ReRamp":>7} {"":>8} {"termes":>9}')
    print(f'{"":<16} {"":>5} {"":>3} {"ops":>7} {"makespan":>8} {"add + rem":>9} {"ops":>4} '
          f'{"makespan":>8} {"ops<=":>4} {"span<=":>5}  best candidate (row CPU s)')
    span_missed, ops_missed, invalid = [], [], 0
    proxies: list[tuple[int, int]] = []  # (real, proxy) of every makespan-search candidate
    for geometry in geometries:
        for name in STANDARD:
            start = time.process_time()
            row = measure_row(data, name, geometry, args.seeds, args.flips,
                              args.makespan_flips)
            ok_ops, ok_span = print_row(row, time.process_time() - start)
            invalid += len(row.invalid)
            proxies += [(c.makespan, c.plan.extra['search']['best_proxy'])
                        for c in row.candidates if c.makespan is not None
                        and c.plan.extra.get('search', {}).get('objective')]
            if not ok_span:
                span_missed.append(f'{name} {geometry}')
            if not ok_ops:
                ops_missed.append(f'{name} {geometry}')
    rows = len(geometries) * len(STANDARD)
    print(f'targets: makespan <= ReRamp on all {rows}: {rows - len(span_missed)} of {rows}'
          f'{" (missed: " + ", ".join(span_missed) + ")" if span_missed else ""}; '
          f'block operations <= ReRamp: {rows - len(ops_missed)} of {rows}'
          f'{" (missed: " + ", ".join(ops_missed) + ")" if ops_missed else ""}; '
          f'invalid plans or schedules: {invalid}')
    if proxies:
        ratios = [real / proxy for real, proxy in proxies]
        print(f'makespan search: real makespan <= its proxy on '
              f'{sum(real <= proxy for real, proxy in proxies)} of {len(proxies)} plans, '
              f'real / proxy {min(ratios):.2f} to {max(ratios):.2f}, equal on '
              f'{sum(real == proxy for real, proxy in proxies)}')
    return 1 if span_missed or ops_missed or invalid else 0


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``termes bench peers``."""
    summary = ('termes beside ReRamp on its own instances (docs/peers.md); exit 1 if a '
               "makespan or a block-operation count is above ReRamp's or a plan or schedule "
               'fails its check')
    parser = benches.add_parser('peers', help=summary, description=summary)
    parser.add_argument('--flips', type=bounded_int(0), default=0,
                        help='flips of local search per ramps seed, besides no search '
                        '(default 0)')
    parser.add_argument('--makespan-flips', type=bounded_int(0), default=MAKESPAN_FLIPS,
                        help='tried flips of the makespan search for K robots per ramps seed '
                        '(0: none; default %(default)s)')
    parser.add_argument('--seeds', type=bounded_int(1), default=3,
                        help='ramps tree seeds 0 .. N-1 (default 3)')
    parser.add_argument('--geometry', choices=GEOMETRIES, default=None,
                        help='one grid only (default both)')
    parser.set_defaults(func=run)
