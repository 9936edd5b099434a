"""``termes plan STRUCTURE``: plan a structure, print its figures, write a ``termes-plan/1`` file.

Every planner flag of :mod:`termes_ros.cli.options` and the objective's; a local search shows its
progress on a terminal.
"""

from __future__ import annotations

import argparse
import time
from typing import Callable

from termes_ros.cli.options import (add_objective_arguments, add_planner_arguments,
                                    describe_options, planner_options)
from termes_ros.cli.progress import ProgressBar
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan, write_plan
from termes_ros.planning.planner import make_plan, PlannerOptions
from termes_ros.planning.site import PRESETS, SiteSpec
from termes_ros.planning.structure import (describe, FORMATS, load_structure_and_site,
                                           MAX_FILE_BYTES, MAX_HEIGHT, MAX_SIDE)

TTY_INTERVAL = 0.1
"""Seconds between two redraws of the search's progress bar."""


def search_progress(total: int, bar: ProgressBar | None = None
                    ) -> Callable[[int, int, int], None]:
    """A ``progress(flips, score, best)`` for ``make_plan`` that shows a search of ``total``
    flips on ``bar`` (default: stderr, on a terminal only), with the flips per second."""
    bar = bar or ProgressBar(tty_interval=TTY_INTERVAL)
    start = time.perf_counter()

    def show(flips: int, score: int, best: int) -> None:
        rate = flips / max(time.perf_counter() - start, 1e-9)
        bar(f'{flips}/{total} flips, score {score}, best {best}, {rate:.0f} flips/s',
            flips, total, flips >= total)
    return show


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` verb."""
    parser = subparsers.add_parser(
        'plan', help='plan the construction of a structure',
        description=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('structure', metavar='STRUCTURE',
                        help=f'a structure file ({" ".join(FORMATS)}; at most '
                        f'{MAX_FILE_BYTES >> 20} MiB, {MAX_SIDE}x{MAX_SIDE} cells, heights up to '
                        f'{MAX_HEIGHT}) or a built-in name')
    add_planner_arguments(parser)
    add_objective_arguments(parser)
    parser.add_argument('--site', choices=PRESETS, default=None,
                        help='plan on a site preset, added to any site the structure file '
                        'gives; lam: one ring of entries robots never build on (pad 1; '
                        'docs/site.md)')
    parser.add_argument('-o', '--output', metavar='PLAN.json',
                        help='write the plan to this file (termes-plan/1)')
    parser.set_defaults(func=run)


def summary(plan: Plan, seconds: float) -> list[str]:
    """The figures of a plan, one ``name: value`` line each."""
    steps, blocks = len(plan.steps), plan.blocks
    ratio = f'{steps / blocks:.3f}' if blocks else 'n/a'
    rows = [
        ('score', plan.stats()['score']),
        ('steps', steps),
        ('waves', plan.waves),
        ('entry cells', len(plan.entries)),
        ('path cells per step', f'{sum(len(s.path) for s in plan.steps) / max(steps, 1):.1f}'),
        ('pickups + drop-offs', 2 * steps),
        ('blocks', blocks),
        ('steps / blocks', ratio),
        ('planning time', f'{seconds:.3f} s'),
    ]
    search = plan.extra.get('search', {})
    if search.get('objective'):  # a makespan search: its proxy (planning/makespan.py)
        rows.insert(3, (f'makespan proxy, {search["robots"]} robots',
                        f'{search["best_proxy"]} (initial tree {search["initial_proxy"]})'))
    width = max(len(name) for name, _ in rows)
    return [f'{name + ":":<{width + 1}} {value}' for name, value in rows]


def run(args: argparse.Namespace) -> int:
    """Load, plan, print the figures, and write the plan if asked."""
    heights, site = load_structure_and_site(args.structure)
    if args.site:
        site = (site or SiteSpec()).with_preset(args.site)
    options = planner_options(args)
    start = time.perf_counter()
    plan = make_plan(heights, options, progress=search_progress(options.search_flips), site=site)
    seconds = time.perf_counter() - start
    shown = {'tree': plan.extra['tree'], 'pad': plan.pad}
    if site is not None:  # the site gives the entries
        shown['site'] = site.preset or 'from the file'
    if options.objective != PlannerOptions.objective:
        shown.update(objective=options.objective, robots=options.robots,
                     steps_weight=options.steps_weight)
    # a site gives the entries, and the makespan search moves them over the whole border
    fixed = site is not None or options.objective != PlannerOptions.objective
    settings = describe_options(options, hide=('entries',) if fixed else (), **shown)
    print(f'{args.structure}: {describe(heights)} ({settings})')
    print('\n'.join(summary(plan, seconds)))
    if args.output:
        try:
            write_plan(plan, args.output)
        except OSError as exc:
            raise TermesInputError(f'cannot write plan {args.output}: {exc.strerror}') from None
        print(f'wrote {args.output}')
    return 0
