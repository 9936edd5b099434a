"""``termes bench table2``: the seed's Table 2, four building models on 1..8 robots.

Plans each model (planner flags as ``termes plan``; the default tree here is ``rbr``) in both
step orders (``level`` and ``depth``, :mod:`termes_ros.planning.expand`: the same steps, ordered
differently within a wave), schedules it for every robot count under the paper rules on each
order, and under the DAG rules (collision-free) and the DAG rules with ghost robots on the
``--order`` plan; referees every schedule with the event-level simulator (collisions checked
for the DAG column, ignored for the paper and ghost columns, as in the seed) and prints
batches, makespan and speed-up beside the published 1/2/3-robot time steps. For the DAG column
it also prints the lower bound of :func:`~termes_ros.planning.dag.lower_bound` (``bound``,
strict) and ``max(critical path, work / K)`` (``cpb``, not strict: conflicting steps may overlap
when physics allows) with how close the schedule comes to each. Exit code 1 if a DAG schedule
fails the referee (a paper schedule that fails is reported as the finding it is).
"""

from __future__ import annotations

import argparse

from termes_ros.cli.plan import add_planner_arguments, bounded_int, planner_options
from termes_ros.planning.dag import lower_bound
from termes_ros.planning.expand import ORDERS
from termes_ros.planning.plan import Plan
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import DAG, PAPER, Schedule, make_schedule
from termes_ros.planning.structure import load_structure
from termes_ros.planning.timing import replay

MODELS = ('eiffel_tower', 'empire_state', 'giza_pyramid', 'taj_mahal')
# seed Table 2: parallel time steps with 1, 2 and 3 robots
PUBLISHED = {
    'eiffel_tower': (9064, 6758, 6110),
    'empire_state': (5068, 3740, 3278),
    'giza_pyramid': (5190, 3344, 2958),
    'taj_mahal': (8064, 5448, 4756),
}


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``termes bench table2``."""
    parser = benches.add_parser('table2', help='multi-robot schedules of the building models '
                                "against the seed's Table 2")
    add_planner_arguments(parser)
    parser.set_defaults(tree='rbr')
    parser.add_argument('--robots', type=bounded_int(1), nargs='+', default=[1, 2, 3, 4, 8],
                        metavar='K', help='robot counts (default: 1 2 3 4 8)')
    parser.add_argument('--models', nargs='+', default=list(MODELS), metavar='NAME',
                        help='structures to plan (default: the four building models)')
    parser.set_defaults(func=run)


COLUMNS = tuple((f'{PAPER}/{order}', PAPER, None, order) for order in ORDERS) + (
    (DAG, DAG, True, None), ('ghosts', DAG, False, None))
"""(label, rules, collisions, step order or None for the ``--order`` plan) of each column."""


def _verdict(plan: Plan, schedule: Schedule) -> str:
    result = replay(plan, schedule.timed, schedule.robots, collisions=schedule.collisions)
    return 'ok' if result.ok else f'FAIL@{result.time}'


def run(args: argparse.Namespace) -> int:
    """Plan, schedule, referee and print; 1 if any DAG schedule fails the referee."""
    robots = sorted(set(args.robots) | {1})
    options = planner_options(args)
    print(f'planner: {options}; time unit = one move, pickup or drop; '
          f'paper and ghost schedules ignore collisions, dag schedules avoid them')
    paper = ' | '.join(f'{"batches":>7} {label:>12} {"x":>5} {"valid":>6}'
                       for label, rules, _, _ in COLUMNS if rules == PAPER)
    print(f'{"model":<13} {"K":>2} {"steps":>5} | {paper} | {"dag":>6} {"x":>5} '
          f'{"bound":>6} {"/bnd":>5} {"cpb":>6} {"/cpb":>5} {"valid":>6} | '
          f'{"ghosts":>6} {"x":>5} {"valid":>6} | {"published":>9} {"x":>5}')
    speedups: dict[tuple[str, int], list[float]] = {}
    failed = 0
    for name in args.models:
        heights = load_structure(name)
        plans = {order: make_plan(heights, **dict(options, order=order)) for order in ORDERS}
        base: dict[str, int] = {}
        for k in robots:
            row = [f'{name:<13} {k:>2} {len(plans[args.order].steps):>5}']
            for label, rules, collisions, order in COLUMNS:
                plan = plans[order or args.order]
                sched = make_schedule(plan, k, rules, collisions=collisions)
                base.setdefault(label, sched.makespan)
                gain = base[label] / sched.makespan if sched.makespan else 1.0
                speedups.setdefault((label, k), []).append(gain)
                verdict = _verdict(plan, sched)
                width = 12 if rules == PAPER else 6
                cell = f'{sched.makespan:>{width}} {gain:>5.2f}'
                if rules == PAPER:
                    cell = f'{len(sched.batches):>7} {cell}'
                else:
                    failed += verdict != 'ok'
                if collisions:
                    bounds = lower_bound(plan, k)
                    strict = bounds['bound']
                    loose = max(bounds['critical_path'], bounds['work'])
                    cell += (f' {strict:>6} {sched.makespan / strict:>5.2f}'
                             f' {loose:>6} {sched.makespan / loose:>5.2f}')
                row.append(f'{cell} {verdict:>6}')
            pub = PUBLISHED.get(name, ())
            row.append(f'{pub[k - 1]:>9} {pub[0] / pub[k - 1]:>5.2f}' if k <= len(pub)
                       else f'{"":>9} {"":>5}')
            print(' | '.join(row), flush=True)
    for label, _, _, _ in COLUMNS:
        for k in robots[1:]:
            gains = speedups[label, k]
            print(f'{label:>12}, {k} robots: speed-up {min(gains):.2f} .. {max(gains):.2f}')
    for k in (2, 3):
        published = [p[0] / p[k - 1] for p in PUBLISHED.values()]
        print(f'{"published":>12}, {k} robots: speed-up {min(published):.2f} .. '
              f'{max(published):.2f}')
    return 1 if failed else 0
