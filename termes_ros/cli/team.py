"""``termes team STRUCTURE --robots K``: build a structure with a team of robots over ROS 2.

Starts the planner, the coordinator, the world and K agents (namespaces ``/robot1`` ..) as
separate OS processes on localhost-only DDS (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, its own
ROS_DOMAIN_ID), watches them with a :class:`~termes_ros.nodes.observer.TeamObserver`, shows a
progress bar, and ends with a summary (steps, batches, wall time, refused actions, rule
violations seen by the observer, final heights equal to the target or not) and a PNG of the
finished structure. Exit code 0 when the build is complete and clean, 1 otherwise.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
import json
from pathlib import Path
from typing import Callable, Optional, TYPE_CHECKING

from termes_ros.cli.options import add_run_arguments, add_team_planner_arguments
from termes_ros.cli.progress import ProgressBar
from termes_ros.cli.team_run import run_team, TeamOptions, TeamSummary
from termes_ros.fleet.status import BuildState
from termes_ros.planning.schedule import DAG, PAPER

if TYPE_CHECKING:
    from termes_ros.fleet.coordinator import Progress

PIPE_INTERVAL = 5.0
"""Seconds between two progress lines when stderr is not a terminal."""


def build_progress() -> Callable[[Progress], None]:
    """Show the coordinator's progress messages on stderr (every few seconds off a terminal)."""
    bar = ProgressBar(pipe_interval=PIPE_INTERVAL)

    def show(p: Progress) -> None:
        last = p.state == BuildState.FINISHED
        if not p.steps_total:
            bar(p.state.replace('_', ' ') + (f': {p.detail}' if p.detail else ''), last=last)
            return
        eta = f'{p.eta_seconds:.1f}s' if p.eta_seconds >= 0 else '?'
        where = (f'schedule revision {p.revisions}' if p.rules == DAG else
                 f'batch {p.current_batch} of 0..{max(p.batches_total - 1, 0)}')
        bar(f'{p.percent_done:5.1f}% {p.steps_done}/{p.steps_total} steps, {where}, '
            f'{p.robots_active} robots, ETA {eta}',
            p.steps_done, p.steps_total, last)
    return show


def format_summary(s: TeamSummary, png: Optional[str]) -> str:
    """The human-readable end-of-run report."""
    once = 'yes' if not s.count_problems else '; '.join(s.count_problems[:3])
    rate = f', {s.steps_per_second:.1f} steps/s' if s.build_seconds > 0 else ''
    ghosts = (' (robots pass through each other, as in the paper)' if s.rules == PAPER else
              ' (robots have bodies; the collision-free schedule runs as an action dependency '
              'graph)')
    lines = [f'team build of {s.structure}: {s.robots} robots, {s.rules} rules{ghosts}, '
             f'tree {s.tree}, plan {s.plan_id}',
             f'  steps            {s.steps_done} / {s.steps_total} done, '
             f'{s.steps_executed} executions seen (each step exactly once: {once})',
             (f'  batches          {s.batches}' if s.rules == PAPER else
              f'  revisions        {s.revisions} of the schedule'),
             f'  wall time        {s.wall_seconds:.1f} s (building {s.build_seconds:.2f} s{rate})',
             f'  refused actions  {s.refused_actions if s.refused_actions >= 0 else "unknown"}'
             + (f' ({s.collisions_refused} collisions)' if s.collisions_refused > 0 else ''),
             f'  collisions seen  {len(s.collisions_seen)} by the observer'
             + ('' if s.collisions_modelled else ' (robots pass through each other)')
             + (f' (first: {s.collisions_seen[0]})' if s.collisions_seen else ''),
             f'  rule violations  {len(s.rule_violations)}'
             + (f' (first: {s.rule_violations[0]})' if s.rule_violations else ''),
             '  final heights    '
             + ('equal the target' if s.heights_match_target else 'DO NOT equal the target')]
    if png:
        lines.append(f'  picture          {png}')
    if s.error:
        lines.append(f'  error            {s.error}')
    return '\n'.join(lines)


def _run(args: argparse.Namespace) -> int:
    opts = TeamOptions(args.structure, args.robots, args.rules, args.tree, args.seed,
                       args.search_flips, args.domain_id, args.move_seconds,
                       args.pickup_seconds, args.drop_seconds, args.timeout, args.log_dir,
                       shared_memory=args.shared_memory)
    summary = run_team(opts, build_progress() if not args.quiet else (lambda p: None))
    png = None
    if summary.final_heights and args.png != '':
        from termes_ros.render import render_structure
        png = args.png or f'out/team_{Path(args.structure).stem}.png'
        Path(png).parent.mkdir(parents=True, exist_ok=True)
        render_structure(summary.final_heights, png,
                         title=f'{args.structure}: built by {args.robots} robots')
    print(format_summary(summary, png))
    if args.summary_json:
        data = asdict(summary)
        data['ok'] = summary.ok
        data['steps_per_second'] = summary.steps_per_second
        Path(args.summary_json).write_text(json.dumps(data) + '\n')
    return 0 if summary.ok else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``team`` verb."""
    parser = subparsers.add_parser('team', help='build a structure with a team of robots on ROS',
                                   description=__doc__.splitlines()[0])
    parser.add_argument('structure', help='structure file or built-in name')
    parser.add_argument('--robots', type=int, default=TeamOptions.robots,
                        help='number of robots (default: %(default)s)')
    add_run_arguments(parser)
    add_team_planner_arguments(parser)
    for action in ('move', 'pickup', 'drop'):
        parser.add_argument(f'--{action}-seconds', type=float,
                            default=getattr(TeamOptions, f'{action}_seconds'),
                            help=f'simulated seconds per {action} (default: %(default)g)')
    parser.add_argument('--png', help='picture of the finished structure '
                        '(default: out/team_<structure>.png; "" for none)')
    parser.add_argument('--summary-json', help='also write the summary as JSON here')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=_run)
