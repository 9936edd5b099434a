"""``termes central``: run a fleet's central nodes (world, coordinator, planner) on this host.

``termes central [--structure S] [--robots K] [--rules R] [--no-world]`` starts the world
(unless ``--no-world``: then ``termes agents --world`` runs it), the coordinator and the planner
as processes, as ``central.launch.py`` does (same parameters), for agents on
this or other hosts (``termes agents``; docs/fleet.md). DDS discovery: ``--domain-id``,
``--discovery-range``, ``--static-peers``, each defaulting to the environment's value, the
range to LOCALHOST when the environment has none. It shows the progress, follows every robot
whose ``/<robot_id>/state`` topic appears, and once the build is finished prints the summary of
``termes team`` (and writes it as JSON with ``--summary-json``); the nodes keep serving until
Ctrl-C. Exit code 0 when the build finished complete and clean, 1 when not (or a node
exited), 2 for bad input.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
import json
from pathlib import Path
import time

from termes_ros.cli.host import add_host_arguments, POLL_SECONDS, running_nodes
from termes_ros.cli.processes import spin_once, spin_until
from termes_ros.cli.team import build_progress, format_summary
from termes_ros.cli.team_run import build_settled, fill_summary, TeamSummary
from termes_ros.fleet.deployment import central_nodes
from termes_ros.fleet.status import BuildState
from termes_ros.planning.schedule import DAG, RULES
from termes_ros.planning.structure import load_structure

ROBOT_STATE_TYPE = 'termes_msgs/msg/RobotState'
FOLLOW_SECONDS = 1.0
"""How often the ROS graph is searched for new robots' state topics."""
SETTLE_SECONDS = 15.0
"""Longest wait, once the build is finished, for every robot's last state: the state topics of
robots on other hosts can be discovered seconds late."""


def follow_robots(observer) -> None:
    """Make ``observer`` follow every ``/<robot_id>/state`` topic the graph shows; warn once
    about a robot state topic outside any namespace (an agent started without
    ``-r __ns:=/<robot_id>``)."""
    state = '/state'
    for name, types in observer.get_topic_names_and_types():
        if ROBOT_STATE_TYPE not in types or not name.endswith(state):
            continue
        if name == state:
            if not getattr(observer, 'warned_root_state', False):
                observer.warned_root_state = True
                print('termes central: an agent publishes /state outside any namespace; start '
                      'each agent with -r __ns:=/<robot_id>', flush=True)
            continue
        observer.watch(name[1:-len(state)])


def _settled(observer) -> bool:
    """Every robot's last state and the last world state arrived (robots still being found)."""
    follow_robots(observer)
    return build_settled(observer)


def _summary(args: argparse.Namespace, observer, started: float, error: str) -> TeamSummary:
    summary = TeamSummary(args.structure, args.robots, args.rules, error=error)
    fill_summary(summary, observer, time.monotonic() - started)
    summary.robots = len(observer.robot_states)
    return summary


def _report(summary: TeamSummary, path: str) -> None:
    print(format_summary(summary, None), flush=True)
    if path:
        data = asdict(summary)
        data['ok'] = summary.ok
        data['steps_per_second'] = summary.steps_per_second
        Path(path).write_text(json.dumps(data) + '\n')


def _run(args: argparse.Namespace) -> int:
    from rclpy.executors import ExternalShutdownException

    load_structure(args.structure)
    specs = central_nodes(args.structure, args.robots, args.rules, not args.no_world)
    show = build_progress() if not args.quiet else (lambda p: None)
    summary = None
    what = ('' if args.no_world else 'world, ') + 'coordinator, planner'
    with running_nodes(specs, args, f'termes central: {what}') as (
            processes, observer, executor):
        started = last_follow = time.monotonic()
        try:
            while True:
                spin_once(executor, POLL_SECONDS)
                if time.monotonic() - last_follow >= FOLLOW_SECONDS:
                    follow_robots(observer)
                    last_follow = time.monotonic()
                error = processes.exit_report()
                if error:
                    summary = _summary(args, observer, started, error)
                    break
                progress = observer.progress
                if summary is None and progress is not None:
                    show(progress)
                    if progress.state == BuildState.FINISHED:
                        spin_until(executor, lambda: _settled(observer), SETTLE_SECONDS)
                        summary = _summary(args, observer, started, '')
                        _report(summary, args.summary_json)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        if summary is None:
            summary = _summary(args, observer, started, 'interrupted before the build finished')
        if summary.error:
            _report(summary, args.summary_json)
    return 0 if summary.ok else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``central`` verb."""
    parser = subparsers.add_parser('central', help="run a fleet's central nodes: world, "
                                   'coordinator, planner', description=__doc__.splitlines()[0])
    parser.add_argument('--structure', default='castle',
                        help='structure file or built-in name (default: castle)')
    parser.add_argument('--robots', type=int, default=3,
                        help='robot count the planner cuts batches for (default: 3)')
    parser.add_argument('--rules', choices=RULES, default=DAG,
                        help='synchronization rules (default: %(default)s)')
    parser.add_argument('--no-world', action='store_true',
                        help='leave the world node out: it runs with the agents '
                        '(termes agents --world)')
    add_host_arguments(parser)
    parser.add_argument('--summary-json', default='',
                        help='also write the summary as JSON here once the build is finished')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=_run)
