"""``termes bench team``: end-to-end steps per second of a team build on ROS, zero-time robots.

For every robot count (default 1, 3 and 8) runs ``termes team`` (real processes on
localhost-only DDS, the simulated driver with zero time per action) on one structure and prints
the steps done per second of building (first claim to last report), the wall time including
start-up and planning, and the ratio of the steps executed end to end to the steps of the
offline schedule (1.00 when every step ran exactly once), beside the batches and makespan of the
offline paper schedule (the offline DAG scheduler models collisions and is far too slow to run
here on every count). Target: at least 100 steps/s with 3 agents. Exit code 1 if any run was not
clean.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import tempfile

import numpy as np

from termes_ros.cli.options import add_run_arguments, add_team_planner_arguments, planner_options
from termes_ros.cli.team_run import run_team, TeamOptions
from termes_ros.planning.planner import make_plan, tree_for_team
from termes_ros.planning.schedule import make_schedule, PAPER
from termes_ros.planning.structure import load_structure, random_structure, save_structure


def _structure(args: argparse.Namespace, workdir: Path) -> str:
    """The structure to build: the one named, or a seeded random 15x15 written to ``workdir``."""
    if args.structure:
        return args.structure
    path = workdir / 'random15.txt'
    save_structure(random_structure(15, 15, args.max_height, args.p_empty,
                                    np.random.default_rng(args.instance_seed)), path)
    return str(path)


def _run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix='termes-bench-team-') as tmp:
        structure = _structure(args, Path(tmp))
        tree = tree_for_team(args.tree, max(args.robots))
        plan = make_plan(load_structure(structure), planner_options(args), tree=tree)
        print(f'structure {args.structure or "random 15x15"}: {len(plan.steps)} steps, '
              f'{plan.blocks} blocks, tree {tree}, {args.rules} rules, zero-time driver')
        print(f'{"robots":>6} {"steps":>6} {"batches":>7} {"makespan":>8} {"build s":>8} '
              f'{"steps/s":>8} {"wall s":>7} {"executed/offline":>16} {"clean":>5}')
        clean = True
        for k in args.robots:
            offline = make_schedule(plan, k, PAPER)
            summary = run_team(TeamOptions(structure, k, args.rules, tree, args.seed,
                                           args.search_flips, args.domain_id,
                                           timeout=args.timeout, log_dir=args.log_dir,
                                           shared_memory=args.shared_memory))
            ratio = summary.steps_executed / len(offline.timed) if offline.timed else 1.0
            ok = 'yes' if summary.ok else 'NO'
            batches = len(offline.batches)
            print(f'{k:>6} {summary.steps_done:>6} {batches:>7} {offline.makespan:>8} '
                  f'{summary.build_seconds:>8.2f} {summary.steps_per_second:>8.1f} '
                  f'{summary.wall_seconds:>7.1f} {ratio:>16.2f} {ok:>5}')
            if not summary.ok:
                clean = False
                print(f'       not clean: {summary.error or summary.count_problems[:2]}'
                      f' refused={summary.refused_actions} '
                      f'violations={len(summary.rule_violations)} '
                      f'{summary.rule_violations[:2]} '
                      f'collisions seen={len(summary.collisions_seen)} '
                      f'motions missed by the observer={summary.motions_missed} '
                      f'heights equal the target={summary.heights_match_target}')
    return 0 if clean else 1


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``termes bench team``."""
    parser = benches.add_parser('team', help='end-to-end steps per second of a ROS team build')
    parser.add_argument('--structure', help='structure file or built-in name '
                        '(default: a random 15x15, see --max-height)')
    parser.add_argument('--max-height', type=int, default=8,
                        help='random structure: highest tower (default: 8)')
    parser.add_argument('--p-empty', type=float, default=0.3,
                        help='random structure: share of empty cells (default: 0.3)')
    parser.add_argument('--instance-seed', type=int, default=0,
                        help='random structure: seed (default: 0)')
    parser.add_argument('--robots', type=int, nargs='+', default=[1, 3, 8],
                        help='robot counts (default: 1 3 8)')
    add_run_arguments(parser)
    add_team_planner_arguments(parser)
    parser.set_defaults(func=_run)
