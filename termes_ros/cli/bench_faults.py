"""``termes bench faults``: chaos runs of a real multi-process team, under a CPU hog per core.

For every rule set of ``--rules`` and every team size of ``--robots``, the team first builds
the structure undisturbed (``termes team``'s runner) ``--fault-free-runs`` times to time it
(their median: one run on a loaded machine is a noisy yardstick), then builds it ``--runs``
times under every fault of :mod:`termes_ros.cli.chaos` (kills, a join, a pause past the lease,
coordinator, world and planner restarts, a torn journal, a full disk, a second planner, a rogue
participant), each run with its own fault schedule (seeds ``--seed``, ``--seed`` + 1, ...).
Meanwhile ``--hogs`` processes (default: one per core) spin the CPU. The full disk needs root:
this process then moves into a mount namespace of its own, where each run's journals live on a
small tmpfs (:mod:`termes_ros.cli.private_disk`); without root that fault is left out and said so.

Printed: a line per run, then per rule set and team size the runs, faults injected, runs
completed, runs whose final heights equal the structure's (from the world topic), steps executed
twice and never (from the world's motion stream), logs with a traceback, problems (an expected
one-line error missing, a rogue request accepted) and the worst completion time over the
fault-free time. Exit code 0 when every run completed with the target heights, nothing executed
twice, no traceback, no problem, each within ``--max-ratio`` (3) times its fault-free time.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
import os
from pathlib import Path
import random
import statistics
import subprocess
import sys
import tempfile

from termes_ros.cli.chaos import ChaosRun, plan_faults, RunReport
from termes_ros.cli.options import (add_place_arguments, add_team_tree_argument,
                                    add_transport_argument)
from termes_ros.cli.private_disk import private_mounts, SmallDisk
from termes_ros.cli.team_run import run_team, TeamOptions
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.schedule import DAG, RULES
from termes_ros.planning.structure import load_structure

DISK_SIZE = '16m'
"""The tmpfs that holds a run's journals (a castle build's take a few hundred KB)."""
HOG = 'while True:\n    pass\n'


@dataclass
class Soak:
    """The runs of one rule set and team size, against its fault-free time."""

    rules: str
    robots: int
    baseline_seconds: float
    runs: list[RunReport] = field(default_factory=list)

    @property
    def worst_ratio(self) -> float:
        """The slowest run's wall time over the fault-free time."""
        return max((r.finished_seconds / self.baseline_seconds for r in self.runs), default=0.0)

    def ok(self, max_ratio: float) -> bool:
        """Every run met every target."""
        return bool(self.runs) and all(r.ok for r in self.runs) and self.worst_ratio <= max_ratio


def start_hogs(count: int) -> list[subprocess.Popen]:
    """``count`` processes that each keep one core busy until killed."""
    return [subprocess.Popen([sys.executable, '-c', HOG], stdin=subprocess.DEVNULL)
            for _ in range(count)]


def stop_hogs(hogs: list[subprocess.Popen]) -> None:
    for hog in hogs:
        hog.kill()
        hog.wait()


def soak(opts: TeamOptions, fault_free_runs: int, runs: int, kills: int, lease: float,
         seed: int, full_disk: bool, base_dir: Path) -> Soak:
    """``fault_free_runs`` fault-free runs (their median is the fault-free time), then ``runs``
    chaos runs of ``opts``; a line printed per run."""
    name = f'{opts.rules}-{opts.robots}'
    times = []
    for i in range(fault_free_runs):
        log_dir = base_dir / name / f'fault-free{i + 1}'
        baseline = run_team(replace(opts, log_dir=str(log_dir)))
        if not baseline.ok:
            raise TermesInputError(f'a fault-free run of {name} failed: '
                                   f'{baseline.error or "not clean"} (logs in {log_dir})')
        times.append(baseline.finished_seconds)
    result = Soak(opts.rules, opts.robots, statistics.median(times))
    print(f'{name}: fault-free {result.baseline_seconds:.1f} s (median of '
          f'{", ".join(f"{t:.1f}" for t in times)} s)', flush=True)
    for i in range(runs):
        run_dir = base_dir / name / f'run{i + 1}'
        run_dir.mkdir(parents=True, exist_ok=True)
        disk = SmallDisk(run_dir / 'disk', DISK_SIZE) if full_disk else None
        try:
            faults = plan_faults(opts.robots, kills, random.Random(seed + i), full_disk)
            report = ChaosRun(opts, faults, lease, run_dir, disk).run()
        finally:
            if disk is not None:
                disk.unmount()
        result.runs.append(report)
        print(f'{name} run {i + 1}: {run_line(report, result.baseline_seconds)}', flush=True)
        for event in report.events:
            print(f'  - {event}', flush=True)
    return result


def run_line(r: RunReport, baseline: float) -> str:
    """One run in one line."""
    words = [f'{r.faults} faults', 'completed' if r.completed else 'NOT COMPLETED',
             'target' if r.heights_match_target else 'HEIGHTS WRONG',
             f'twice {r.executed_twice}', f'never {r.never_executed}',
             f'finished in {r.finished_seconds:.1f} s ({r.finished_seconds / baseline:.2f}x)']
    words += [f'TRACEBACK in {", ".join(r.tracebacks)}'] if r.tracebacks else []
    words += [f'PROBLEM {p}' for p in r.problems]
    words += [f'ERROR {r.error}'] if r.error else []
    return ', '.join(words)


def format_table(soaks: list[Soak]) -> str:
    """The soak's table, one row per rule set and team size."""
    lines = ['| rules | robots | runs | faults | completed | target heights | executed twice '
             '| never executed | tracebacks | problems | fault-free s | worst / fault-free |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for s in soaks:
        runs = s.runs
        lines.append(
            f'| {s.rules} | {s.robots} | {len(runs)} | {sum(r.faults for r in runs)} '
            f'| {sum(r.completed for r in runs)} | {sum(r.heights_match_target for r in runs)} '
            f'| {sum(r.executed_twice for r in runs)} | {sum(r.never_executed for r in runs)} '
            f'| {sum(len(r.tracebacks) for r in runs)} | {sum(len(r.problems) for r in runs)} '
            f'| {s.baseline_seconds:.1f} | {s.worst_ratio:.2f} |')
    return '\n'.join(lines)


def _run(args: argparse.Namespace) -> int:
    load_structure(args.structure)
    if args.lease <= 0 or min(args.runs, args.fault_free_runs, *args.robots) < 1:
        raise TermesInputError('need --lease > 0, --runs >= 1, --fault-free-runs >= 1 and '
                               '--robots >= 1')
    why_not = private_mounts()  # first: before any thread that starts processes
    base_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='termes-faults-'))
    hogs = start_hogs((os.cpu_count() or 1) if args.hogs is None else args.hogs)
    print(f'chaos runs of {args.structure}: rules {" ".join(args.rules)}, robots '
          f'{" ".join(map(str, args.robots))}, {args.runs} runs each, lease {args.lease:g} s, '
          f'{len(hogs)} CPU hogs, full disk '
          + ('injected' if not why_not else f'not injected ({why_not})')
          + f'; logs in {base_dir}', flush=True)
    soaks = []
    try:
        for rules in args.rules:
            for robots in args.robots:
                opts = TeamOptions(args.structure, robots, rules, tree=args.tree,
                                   domain_id=args.domain_id, move_seconds=args.move_seconds,
                                   pickup_seconds=args.move_seconds,
                                   drop_seconds=args.move_seconds, timeout=args.timeout,
                                   shared_memory=args.shared_memory)
                soaks.append(soak(opts, args.fault_free_runs, args.runs, args.kills,
                                  args.lease, args.seed, not why_not, base_dir))
    finally:
        stop_hogs(hogs)
    print(format_table(soaks))
    return 0 if all(s.ok(args.max_ratio) for s in soaks) else 1


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``bench faults``."""
    parser = benches.add_parser('faults', help='chaos runs of a team under every fault',
                                description=__doc__.splitlines()[0])
    parser.add_argument('--structure', default='castle',
                        help='structure file or built-in name (default: castle)')
    parser.add_argument('--robots', type=int, nargs='+', default=[3],
                        help='team sizes at the start (default: 3)')
    parser.add_argument('--rules', nargs='+', choices=RULES, default=[DAG],
                        help='rule sets (default: dag)')
    parser.add_argument('--runs', type=int, default=1,
                        help='chaos runs per rule set and team size (default: 1)')
    parser.add_argument('--fault-free-runs', type=int, default=3,
                        help='fault-free runs per rule set and team size; their median is the '
                             'fault-free time (default: 3)')
    parser.add_argument('--kills', type=int, default=2,
                        help='agents to SIGKILL per run, at most robots - 1 (default: 2)')
    parser.add_argument('--move-seconds', type=float, default=0.05,
                        help='simulated seconds per move, pickup and drop (default: 0.05)')
    parser.add_argument('--lease', type=float, default=3.0,
                        help='coordinator lease time, s (default: 3)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the first fault schedule')
    parser.add_argument('--hogs', type=int, default=None,
                        help='CPU hog processes (default: one per core)')
    parser.add_argument('--max-ratio', type=float, default=3.0,
                        help='slowest run allowed, in fault-free times (default: 3)')
    add_place_arguments(parser, 50, 300.0, 'the logs and the journals')
    add_transport_argument(parser)
    add_team_tree_argument(parser)
    parser.set_defaults(func=_run)
