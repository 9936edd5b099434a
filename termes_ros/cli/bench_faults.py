"""``termes bench faults``: a chaos run of a real multi-process team, against a fault-free run.

First the team builds the structure undisturbed (``termes team``'s runner) to time it. Then the
same team (planner, coordinator with a SQLite journal, world, K agents, each its own OS process
on localhost-only DDS) builds it again while faults are injected at random moments (seeded),
each when the build has reached a random share of its steps, plus a random fraction of a second
so that it lands mid-step: ``--kills`` agents are SIGKILLed (never all of them), a fresh robot
joins right after the first kill, the first killed agent is restarted under its own id later
(its old body is still in the world), the coordinator is SIGKILLed once and restarted a second
later (it resumes from its journal, the agents re-register by themselves), and the planner is
SIGKILLed and restarted once (it republishes the same plan, which the coordinator recognises by
its content hash).

Printed: the faults injected, whether the build completed, blocks taken from / returned to the
reservoir, blocks on the grid, blocks held by dead robots (taken off the grid by the world),
blocks lost (taken - returned - on the grid - held by dead or live robots; must be 0), refused
physical actions, whether the final heights equal the target (must be yes) and the time overhead
against the fault-free run. Exit code 0 when the build completed with nothing lost and the
target reached, 1 otherwise.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
from pathlib import Path
import random
import tempfile
import time

from termes_ros.cli.options import add_run_arguments, add_team_tree_argument
from termes_ros.cli.processes import (observed_team, ros_environment, spin_once, spin_until,
                                      TeamProcesses)
from termes_ros.cli.team_run import node_commands, run_team, TeamOptions
from termes_ros.fleet.status import BuildState
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.structure import load_structure

KILL_AGENT = 'kill agent'
RESTART_AGENT = 'restart agent'
JOIN_AGENT = 'join agent'
KILL_COORDINATOR = 'kill coordinator'
RESTART_COORDINATOR = 'restart coordinator'
KILL_PLANNER = 'kill planner'
RESTART_PLANNER = 'restart planner'
RESTART_DELAY = 1.0
"""Seconds a killed coordinator or planner stays down before it is started again."""


@dataclass
class Fault:
    """One planned fault: ``what`` to ``target`` once ``share`` of the steps are done."""

    share: float
    delay: float
    what: str
    target: str


@dataclass
class FaultReport:
    """What a chaos run showed; ``ok`` when complete, nothing lost and the target reached."""

    faults: list[str] = field(default_factory=list)
    completed: bool = False
    steps_done: int = 0
    steps_total: int = 0
    taken: int = 0
    returned: int = 0
    on_grid: int = 0
    held_by_dead: int = 0
    held_by_live: int = 0
    refused_actions: int = -1
    heights_match_target: bool = False
    wall_seconds: float = 0.0
    baseline_seconds: float = 0.0
    error: str = ''

    @property
    def lost(self) -> int:
        """Blocks that left the reservoir and are neither back, on the grid nor held."""
        return self.taken - self.returned - self.on_grid - self.held_by_dead - self.held_by_live

    @property
    def ok(self) -> bool:
        """The build completed with every block accounted for and the target reached."""
        return (not self.error and self.completed and self.lost == 0
                and self.heights_match_target)


def plan_faults(robots: int, kills: int, rng: random.Random) -> list[Fault]:
    """The chaos schedule: agent kills, one joiner, one coordinator and one planner restart.

    Shares of the build are drawn in 0.1..0.85 so every fault lands mid-build; at most
    ``robots - 1`` original agents are killed, so someone (with the joiner) always remains;
    the first one killed comes back later under its own id (its old body is still in the world).
    """
    if robots < 1 or kills < 0:
        raise TermesInputError(f'need robots >= 1 and kills >= 0, got {robots} and {kills}')
    kills = min(kills, robots - 1)
    victims = rng.sample([f'robot{i}' for i in range(1, robots + 1)], kills)
    shares = sorted(rng.uniform(0.1, 0.7) for _ in victims)
    faults = [Fault(s, rng.uniform(0.0, 0.5), KILL_AGENT, v) for s, v in zip(shares, victims)]
    if faults:
        first = faults[0]
        faults.append(Fault(first.share, first.delay + 0.01, JOIN_AGENT, f'robot{robots + 1}'))
        faults.append(Fault(first.share + rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.5),
                            RESTART_AGENT, first.target))
    coordinator = rng.uniform(0.2, 0.6)
    planner = rng.uniform(0.3, 0.8)
    faults.append(Fault(coordinator, rng.uniform(0.0, 0.5), KILL_COORDINATOR, 'coordinator'))
    faults.append(Fault(planner, rng.uniform(0.0, 0.5), KILL_PLANNER, 'planner'))
    return sorted(faults, key=lambda f: (f.share, f.delay))


def chaos_commands(opts: TeamOptions, joiners: int, journal: Path, lease: float
                   ) -> dict[str, list[str]]:
    """``termes team``'s command lines for ``opts`` plus ``joiners`` extra agents, with the
    coordinator journaling to ``journal`` under a ``lease`` second lease."""
    commands = node_commands(opts)
    if joiners:
        bigger = node_commands(replace(opts, robots=opts.robots + joiners))
        for i in range(opts.robots + 1, opts.robots + joiners + 1):
            commands[f'robot{i}'] = bigger[f'robot{i}']
    commands['coordinator'] = commands['coordinator'] + [
        '-p', f'journal:={journal}', '-p', f'lease_seconds:={float(lease)}']
    return commands


def run_chaos(opts: TeamOptions, faults: list[Fault], lease: float) -> FaultReport:
    """Build once under ``faults``; the report's ``baseline_seconds`` is left to the caller."""
    env = ros_environment(opts.domain_id)
    log_dir = Path(opts.log_dir or tempfile.mkdtemp(prefix='termes-faults-'))
    log_dir.mkdir(parents=True, exist_ok=True)
    journal = log_dir / 'journal.sqlite'
    for stale in log_dir.glob('journal.sqlite*'):
        stale.unlink()
    joiners = sum(f.what == JOIN_AGENT for f in faults)
    commands = chaos_commands(opts, joiners, journal, lease)
    robots = [n for n in commands if n.startswith('robot')]
    initial = [n for n in commands if n not in robots[opts.robots:]]
    report = FaultReport()
    with observed_team(robots, env) as (observer, executor):
        team = TeamProcesses(commands, env, log_dir)
        start = time.monotonic()
        try:
            for name in initial:
                team.start(name)
            report.error = _drive(opts, observer, executor, team, faults, report, start)
            spin_until(executor, lambda: _settled(observer))
            report.wall_seconds = time.monotonic() - start
        finally:
            team.stop()
            _account(report, observer)
    if report.error:
        report.error += f' (logs in {log_dir})'
    return report


def _drive(opts: TeamOptions, observer, executor, team: TeamProcesses, faults: list[Fault],
           report: FaultReport, start: float) -> str:
    """Spin, inject the faults when their time comes, until the build finishes; '' or why not.

    A fault becomes due ``delay`` seconds after the build reached its share of the steps (an
    agent restart only once the agent is dead); a killed coordinator or planner is started
    again ``RESTART_DELAY`` seconds after its kill.
    """
    waiting = list(faults)
    timeline: list[tuple[float, Fault]] = []
    while True:
        spin_once(executor, 0.05)
        now = time.monotonic()
        progress = observer.progress
        share = (progress.steps_done / progress.steps_total
                 if progress is not None and progress.steps_total else 0.0)
        for fault in [f for f in waiting if share >= f.share and not (
                f.what == RESTART_AGENT and f.target in team.procs)]:
            waiting.remove(fault)
            timeline.append((now + fault.delay, fault))
        for when, fault in sorted([e for e in timeline if e[0] <= now], key=lambda e: e[0]):
            timeline.remove((when, fault))
            label = fault.what if fault.target in fault.what else f'{fault.what} {fault.target}'
            report.faults.append(f'{label} at {100 * share:.0f}% of the steps '
                                 f'({now - start:.1f} s)')
            if fault.what == KILL_AGENT:
                team.kill(fault.target)
            elif fault.what == RESTART_AGENT:
                team.start(fault.target)
            elif fault.what in (KILL_COORDINATOR, KILL_PLANNER):
                team.kill(fault.target)
                again = RESTART_COORDINATOR if fault.what == KILL_COORDINATOR else RESTART_PLANNER
                timeline.append((now + RESTART_DELAY, Fault(share, 0.0, again, fault.target)))
            else:
                team.start(fault.target)
                if fault.what == RESTART_COORDINATOR:
                    observer.progress = None
        if (progress is not None and progress.state == BuildState.FINISHED and not waiting
                and not timeline):
            return ''
        exited = team.exited()
        if exited is not None:
            return f'{exited[0]} exited with code {exited[1]}'
        if now - start > opts.timeout:
            return f'timed out after {opts.timeout:.0f} s'


def _settled(observer) -> bool:
    """The last world state arrived: the target shows with nothing carried."""
    w = observer.world
    return (w is not None and observer.plan is not None and observer.heights() ==
            observer.plan.target and not any(r.carrying_block for r in w.robots))


def _account(report: FaultReport, observer) -> None:
    """Fill the report's figures from the last progress and world state seen."""
    progress = observer.progress
    if progress is not None:
        report.completed = progress.state == BuildState.FINISHED
        report.steps_done, report.steps_total = progress.steps_done, progress.steps_total
    w = observer.world
    if w is not None:
        report.taken = w.blocks_taken_from_reservoir
        report.returned = w.blocks_returned_to_reservoir
        report.held_by_dead = w.blocks_held_by_retired
        report.held_by_live = sum(r.carrying_block for r in w.robots)
        heights = observer.heights()
        report.on_grid = sum(map(sum, heights))
        report.refused_actions = w.actions_refused
        report.heights_match_target = observer.plan is not None and heights == observer.plan.target


def format_report(r: FaultReport) -> str:
    """The printed figures."""
    overhead = r.wall_seconds - r.baseline_seconds
    pct = f' ({100 * overhead / r.baseline_seconds:+.0f}%)' if r.baseline_seconds > 0 else ''
    lines = [f'faults injected      {len(r.faults)}']
    lines += [f'  - {f}' for f in r.faults]
    lines += [f'build completed      {"yes" if r.completed else "NO"} '
              f'({r.steps_done}/{r.steps_total} steps)',
              f'blocks taken         {r.taken} from the reservoir, {r.returned} returned',
              f'blocks on the grid   {r.on_grid}; held by dead robots {r.held_by_dead}, '
              f'by live robots {r.held_by_live}',
              f'blocks lost          {r.lost}',
              f'refused actions      {r.refused_actions if r.refused_actions >= 0 else "unknown"}',
              'final heights        equal the target: '
              + ('yes' if r.heights_match_target else 'NO'),
              f'time                 {r.wall_seconds:.1f} s with faults, '
              f'{r.baseline_seconds:.1f} s fault-free, overhead {overhead:+.1f} s{pct}']
    if r.error:
        lines.append(f'error                {r.error}')
    return '\n'.join(lines)


def run_bench(opts: TeamOptions, kills: int, lease: float, seed: int) -> FaultReport:
    """The fault-free run, then the chaos run; returns the chaos report with the baseline."""
    load_structure(opts.structure)
    if lease <= 0:
        raise TermesInputError(f'lease must be positive, got {lease}')
    base_dir = Path(opts.log_dir or tempfile.mkdtemp(prefix='termes-faults-'))
    baseline = run_team(replace(opts, log_dir=str(base_dir / 'fault-free')))
    if not baseline.ok:
        raise TermesInputError(f'the fault-free run failed: {baseline.error or "not clean"} '
                               f'(logs in {base_dir / "fault-free"})')
    faults = plan_faults(opts.robots, kills, random.Random(seed))
    report = run_chaos(replace(opts, log_dir=str(base_dir / 'chaos')), faults, lease)
    report.baseline_seconds = baseline.wall_seconds
    return report


def _run(args: argparse.Namespace) -> int:
    opts = TeamOptions(args.structure, args.robots, args.rules, tree=args.tree,
                       domain_id=args.domain_id, move_seconds=args.move_seconds,
                       pickup_seconds=args.move_seconds, drop_seconds=args.move_seconds,
                       timeout=args.timeout, log_dir=args.log_dir)
    report = run_bench(opts, args.kills, args.lease, args.seed)
    print(f'chaos run of {args.structure}: {args.robots} robots, {args.rules} rules, '
          f'lease {args.lease:g} s, seed {args.seed}')
    print(format_report(report))
    return 0 if report.ok else 1


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``bench faults``."""
    parser = benches.add_parser('faults', help='chaos run of a team: kills, restarts, accounting',
                                description=__doc__.splitlines()[0])
    parser.add_argument('--structure', default='castle',
                        help='structure file or built-in name (default: castle)')
    parser.add_argument('--robots', type=int, default=3, help='robots at the start (default: 3)')
    parser.add_argument('--kills', type=int, default=2,
                        help='agents to SIGKILL, at most robots - 1 (default: 2)')
    parser.add_argument('--move-seconds', type=float, default=0.02,
                        help='simulated seconds per move, pickup and drop (default: 0.02)')
    parser.add_argument('--lease', type=float, default=3.0,
                        help='coordinator lease time, s (default: 3)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the fault schedule')
    add_run_arguments(parser, domain_id=50, timeout=300.0, logs='the logs and the journal')
    add_team_tree_argument(parser)
    parser.set_defaults(func=_run)
