"""``termes bench execution``: the collision-free DAG schedule executed robustly, with delays.

For every structure (castle, a random 15x15, one landmark model), robot count and delay profile
the offline collision-free DAG schedule (rays tree) becomes an action dependency graph
(:mod:`termes_ros.planning.adg`) executed in a world with bodies, in simulated time
(:mod:`termes_ros.fleet.execution`, no ROS). Profiles: ``none``; ``speeds`` (per-robot speed
factors from U(0.5, 1.5)); ``pauses`` (before every action a pause of ``--pause-units`` with
probability 5 %). The robots' speeds are known to the fleet, so under ``speeds`` the graph is
built from the speed-aware schedule (``dag_schedule`` with ``ticks``, refereed), which gives
faster robots more work. Per run: offline makespan (the schedule for robots at speed 1), the
planned makespan of the schedule executed (time units), the live makespan, live / offline,
that ratio scaled by the robots' mean slowdown (mean of 1 / speed, and the mean pause per
action), the collisions the observer saw, actions the world refused, steps done. Exit code 1 if
any run has a collision, a refusal, misses the target, stalls or its schedule fails the referee.
"""

from __future__ import annotations

import argparse

from termes_ros.cli.execution_setup import delays_for, PROFILES, slowdown, structures
from termes_ros.fleet.execution import execute
from termes_ros.planning.adg import action_graph
from termes_ros.planning.dag import dag_schedule
from termes_ros.planning.planner import make_plan, TEAM_TREE
from termes_ros.planning.timing import action_ticks, makespan, replay, TICKS


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench execution``."""
    parser = subparsers.add_parser('execution', help='robust execution of the DAG schedule '
                                   'with delays, in simulated time',
                                   description=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('--robots', type=int, nargs='+', default=[1, 3, 8, 16],
                        help='robot counts (default: 1 3 8 16)')
    parser.add_argument('--structures', nargs='+', default=None,
                        help='subset of castle random15 eiffel_tower (default: all)')
    parser.add_argument('--pause-units', type=float, default=5.0,
                        help='length of a random pause, time units (default: 5)')
    parser.add_argument('--seed', type=int, default=0, help='seed of delays and random15')
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if any(k < 1 for k in args.robots) or args.pause_units < 0:
        raise SystemExit('error: robots must be >= 1 and --pause-units >= 0')
    every = structures(args.seed)
    names = args.structures or list(every)
    unknown = [n for n in names if n not in every]
    if unknown:
        raise SystemExit(f'error: unknown structure {unknown[0]} (choose from {", ".join(every)})')
    print(f'{"structure":>12} {"robots":>6} {"delays":>7} {"offline":>8} {"planned":>9} '
          f'{"live":>9} {"ratio":>6} {"scaled":>6} {"collisions":>10} {"refused":>7} {"steps":>9}')
    clean = True
    for name in names:
        plan = make_plan(every[name], tree=TEAM_TREE)
        for k in args.robots:
            timed = dag_schedule(plan, k)
            offline = makespan(plan, timed)
            graph = action_graph(plan, timed, k)
            for profile in PROFILES:
                delays = delays_for(profile, k, args.seed + k, args.pause_units)
                run_graph, planned, rejected = graph, float(offline), None
                ticks = action_ticks(delays.speeds)
                if ticks is not None:
                    paced = dag_schedule(plan, k, ticks=ticks)
                    check = replay(plan, paced, k, ticks=ticks)
                    rejected = None if check.ok else f'schedule rejected: {check.error}'
                    run_graph = action_graph(plan, paced, k, ticks)
                    planned = makespan(plan, paced, ticks) / TICKS
                result = execute(plan, run_graph, delays)
                ratio = result.makespan / offline if offline else 1.0
                ok = (not result.stuck and result.reached_target and result.refused == 0
                      and result.collisions.total == 0 and rejected is None)
                clean = clean and ok
                why = rejected or result.first_refusal or 'stalled'
                print(f'{name:>12} {k:>6} {profile:>7} {offline:>8} {planned:>9.1f} '
                      f'{result.makespan:>9.1f} {ratio:>6.3f} {ratio / slowdown(delays, k):>6.3f} '
                      f'{result.collisions.total:>10} {result.refused:>7} '
                      f'{result.steps_done:>4}/{len(plan.steps):<4}'
                      + ('' if ok else f'  FAILED: {why}'))
    return 0 if clean else 1
