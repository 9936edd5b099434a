"""``termes bench live``: the graph execution on a real ROS graph, robots with their own pace.

For every robot count and delay profile (:mod:`termes_ros.cli.execution_setup`) a team build
(:func:`~termes_ros.cli.team_run.run_team`: world, coordinator, planner and one agent process
per robot, localhost-only DDS) runs under dag rules, every action taking ``--unit`` seconds at
speed 1 (the agents' ``speed_factor`` and pause parameters give the profile; the robots tell
the coordinator their speed when they register, so its schedule gives faster robots more work).
Per run: the offline makespan for robots at speed 1 and the planned makespan of the first
revision (time units), the live makespan (the build's time from the first revision to the last
step done, in units), live / offline and that ratio scaled as in ``bench execution``, the
collisions the observer saw, the actions the world refused, the steps done. The difference to
``bench execution`` (the same protocol in simulated time) is the cost of the real transport:
one world request per action, the counts on a topic. Exit code 1 if a run is not clean (a
collision, a refusal, a step not done once, the target missed).
"""

from __future__ import annotations

import argparse

import numpy as np

from termes_ros.cli.execution_setup import delays_for, PROFILES, slowdown
from termes_ros.cli.options import add_run_arguments
from termes_ros.cli.team_run import run_team, TeamOptions
from termes_ros.planning.planner import make_plan, tree_for_team
from termes_ros.planning.reschedule import schedule_rest
from termes_ros.planning.structure import load_structure


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench live``."""
    parser = subparsers.add_parser('live', help='the graph execution with delays on a real ROS '
                                   'graph', description=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('--structure', default='castle', help='structure (default: castle)')
    parser.add_argument('--robots', type=int, nargs='+', default=[1, 3, 8],
                        help='robot counts (default: 1 3 8)')
    parser.add_argument('--profiles', nargs='+', choices=PROFILES, default=list(PROFILES),
                        help='delay profiles (default: all)')
    parser.add_argument('--unit', type=float, default=0.05,
                        help='seconds of one action at speed 1 (default: %(default)g)')
    parser.add_argument('--pause-units', type=float, default=5.0,
                        help='length of a random pause, time units (default: 5)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the delays')
    add_run_arguments(parser, timeout=300.0, logs="each run's logs")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if any(k < 1 for k in args.robots) or not args.unit > 0 or args.pause_units < 0:
        raise SystemExit('error: robots must be >= 1, --unit > 0 and --pause-units >= 0')
    structure = load_structure(args.structure)
    print(f'{"robots":>6} {"delays":>7} {"offline":>8} {"planned":>8} {"live":>9} {"ratio":>6} '
          f'{"scaled":>6} {"collisions":>10} {"refused":>7} {"steps":>9}')
    clean = True
    for k in args.robots:
        plan = make_plan(structure, tree=tree_for_team('', k))
        ground = np.zeros(plan.shape, dtype=int)
        offline = schedule_rest(plan, set(), ground, k).makespan
        for profile in args.profiles:
            delays = delays_for(profile, k, args.seed + k, args.pause_units)
            speeds = [delays.speed(r) for r in range(k)]
            planned = schedule_rest(plan, set(), ground, k, speeds).makespan
            opts = TeamOptions(args.structure, k, args.rules, domain_id=args.domain_id,
                               move_seconds=args.unit, pickup_seconds=args.unit,
                               drop_seconds=args.unit,
                               speed_factors=tuple(speeds),
                               pause_probability=delays.pause_probability,
                               pause_seconds=delays.pause_units * args.unit,
                               timeout=args.timeout,
                               log_dir=(f'{args.log_dir}/{k}-{profile}' if args.log_dir
                                        else None),
                               shared_memory=args.shared_memory)
            s = run_team(opts)
            live = s.build_seconds / args.unit
            ratio = live / offline if offline else 1.0
            clean = clean and s.ok
            print(f'{k:>6} {profile:>7} {offline:>8} {planned:>8} {live:>9.1f} {ratio:>6.3f} '
                  f'{ratio / slowdown(delays, k):>6.3f} {len(s.collisions_seen):>10} '
                  f'{s.refused_actions:>7} {s.steps_done:>4}/{s.steps_total:<4}'
                  + ('' if s.ok else f'  FAILED: {s.error or "not clean"}'), flush=True)
    return 0 if clean else 1
