"""``termes bench search``: how fast the local search flips, on the Table 1 instances.

Runs ``--flips`` flips of local search from every seed tree (RBR, MST, RMST) on the first
``--instances`` random 15x15 structures (max height 15) of each emptiness, one process, and
prints flips per second of CPU time (the figure the one-core target is about) and of wall time
per emptiness and seed tree, beside the target of 1000 flips per second. Every searched tree's
plan is checked by the simulator. The searches are the ones ``termes bench table1`` runs (same
instances, seeds and flips), so the two benches' scores agree.
"""

from __future__ import annotations

import argparse
import time

from termes_ros.cli.bench_trees import (add_instance_arguments, check_plan, EMPTY, instances,
                                        positive_int, SEED_TREES)
from termes_ros.planning.planner import plan_on_tree
from termes_ros.planning.search import local_search
from termes_ros.planning.trees import build_tree
from termes_ros.planning.workspace import Workspace

TARGET = 1000
"""Flips per second on one core that the full Table 1 needs to finish within an hour."""


def run(args: argparse.Namespace) -> int:
    """Search, validate and print the speeds."""
    print(f'{args.instances} instances, {args.flips} flips per search, seed {args.seed}')
    print(f'{"%empty":>6} {"tree":>5} {"flips":>7} {"cpu s":>7} {"flips/s cpu":>11} '
          f'{"flips/s wall":>12} {"mean best":>9}')
    total_flips = total_cpu = 0.0
    for p_empty in EMPTY:
        structures = instances(args.instances, p_empty, args.seed)
        for kind in SEED_TREES:
            flips = cpu = wall = 0.0
            best = []
            for index, structure in enumerate(structures):
                ws = Workspace(structure)
                tree = build_tree(ws, kind, seed=args.seed)
                start = time.process_time()
                result = local_search(ws, tree, args.flips, seed=args.seed + index)
                cpu += time.process_time() - start
                wall += result.seconds
                flips += result.flips
                check_plan(plan_on_tree(ws, result.tree), f'{kind} plan (search)')
                best.append(result.best_score)
            total_flips += flips
            total_cpu += cpu
            print(f'{p_empty * 100:>5.0f}% {kind:>5} {flips:>7.0f} {cpu:>7.1f} '
                  f'{flips / cpu:>11.0f} {flips / wall:>12.0f} {sum(best) / len(best):>9.1f}',
                  flush=True)
    print(f'all {total_flips / total_cpu:.0f} flips per CPU second (target {TARGET}); every '
          f'searched plan passed the simulator')
    return 0


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``termes bench search``."""
    parser = benches.add_parser('search', help='local-search speed (flips per second)')
    add_instance_arguments(parser, 'instance and search seed (0)', count=2)
    parser.add_argument('--flips', type=positive_int, default=2000,
                        help='flips per search (default 2000)')
    parser.set_defaults(func=run)
