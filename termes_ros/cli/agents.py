"""``termes agents``: run the agents of one robot host, each in namespace ``/<robot_id>``.

``termes agents --robots robot4,robot5`` (or ``--count N --prefix robot --first 4``) starts one
agent process per robot id, as ``agents.launch.py`` does (same parameters), and with
``--world`` the world node too (for ``termes central --no-world``), for the central nodes
on this or another host (``termes central``; docs/fleet.md). DDS discovery: ``--domain-id``,
``--discovery-range``, ``--static-peers``, each defaulting to the environment's value, the range to
LOCALHOST when the environment has none. Prints when each robot registers with the coordinator and
when it finishes or fails, and every 5 s while the coordinator cannot be found, with the discovery
variables in force. Ends once every robot has finished (exit code 0) or stopped (1 when one failed
or its process exited; 2 for bad input); Ctrl-C stops the agents.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Optional

from termes_ros.cli.host import add_host_arguments, POLL_SECONDS, running_nodes
from termes_ros.cli.processes import spin_once
from termes_ros.fleet.deployment import (agent_nodes, robot_ids, UNREACHABLE_LOG_SECONDS,
                                         unreachable_message, WORLD)
from termes_ros.planning.errors import TermesInputError

LINGER_SECONDS = 10.0
"""How long the agents stay up once every robot has finished, so that the central host, which
discovers a robot host's state topics by polling, reads their final states before they go (a
reliable topic repairs a lost message only while its writer lives: over a lossy link that takes
seconds)."""


def _news(state, told: set[str]) -> Optional[str]:
    """What is new about one robot since ``told`` (which it extends): registered, finished,
    failed."""
    rid = state.robot_id
    if 'registered' not in told and (state.plan_id or state.mode not in (
            state.MODE_STARTING, state.MODE_WAITING)):
        told.add('registered')
        return f'{rid} registered' + (f' for plan {state.plan_id}' if state.plan_id else '')
    if state.mode == state.MODE_FINISHED and 'finished' not in told:
        told.add('finished')
        return f'{rid} finished: {state.steps_done} steps'
    if state.mode == state.MODE_FAILED and 'failed' not in told:
        told.add('failed')
        return f'{rid} failed: {state.detail}'
    return None


def _ids(args: argparse.Namespace) -> list[str]:
    if args.robots and (args.prefix is not None or args.first is not None):
        raise TermesInputError('--prefix and --first go with --count, not with --robots')
    return robot_ids(args.robots or '', args.count if args.count is not None else 3,
                     'robot' if args.prefix is None else args.prefix,
                     1 if args.first is None else args.first)


def _run(args: argparse.Namespace) -> int:
    from termes_msgs.srv import Heartbeat
    from termes_ros.nodes.common import HEARTBEAT_SERVICE

    ids = _ids(args)
    specs = ([WORLD] if args.world else []) + agent_nodes(ids)
    what = ('the world, ' if args.world else '') + ', '.join(ids)
    with running_nodes(specs, args, f'termes agents: {what}', ids) as (
            processes, observer, executor):
        coordinator = observer.create_client(Heartbeat, HEARTBEAT_SERVICE)
        told: dict[str, set[str]] = {rid: set() for rid in ids}
        seen = warned = time.monotonic()
        ended: Optional[float] = None
        while True:
            spin_once(executor, POLL_SECONDS)
            error = processes.exit_report()
            if error:
                print(f'termes agents: {error}', flush=True)
                return 1
            states = [observer.robot_states.get(rid) for rid in ids]
            for state in filter(None, states):
                news = _news(state, told[state.robot_id])
                if news:
                    print(news, flush=True)
            now = time.monotonic()
            if coordinator.service_is_ready():
                seen = now
            elif now - max(seen, warned) >= UNREACHABLE_LOG_SECONDS:
                warned = now
                print(f'termes agents: {unreachable_message(now - seen, os.environ)}',
                      flush=True)
            if all(s is not None and s.mode in (s.MODE_FINISHED, s.MODE_FAILED) for s in states):
                ended = ended if ended is not None else now
                if now - ended >= LINGER_SECONDS:
                    return 0 if all(s.mode == s.MODE_FINISHED for s in states) else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``agents`` verb."""
    parser = subparsers.add_parser('agents', help='run the agents of one robot host',
                                   description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group()
    which.add_argument('--robots', metavar='IDS',
                       help='robot ids separated by commas, e.g. robot4,robot5')
    which.add_argument('--count', type=int,
                       help='number of agents, ids <prefix><first> ... (default: 3)')
    parser.add_argument('--prefix', help='robot id prefix with --count (default: robot)')
    parser.add_argument('--first', type=int,
                        help='number of the first robot id with --count (default: 1)')
    parser.add_argument('--world', action='store_true',
                        help='also run the world node here (termes central --no-world), so '
                        'that the simulated physics does not cross the network')
    add_host_arguments(parser)
    parser.set_defaults(func=_run)
