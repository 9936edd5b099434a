"""What ``termes central`` and ``termes agents`` share: one host's share of a fleet.

Their options for the nodes' DDS discovery (domain, range, static peers) and parameter files,
the nodes' environment (:func:`termes_ros.fleet.deployment.discovery_settings`: the options,
else the environment, else LOCALHOST), the nodes' command lines (the same parameters as the
launch files), and :func:`running_nodes`, which starts them as logged processes beside a
:class:`~termes_ros.nodes.observer.TeamObserver` and stops them all on the way out.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager
import os
from pathlib import Path
import tempfile
from typing import Any, Iterator, Sequence

from termes_ros.cli.processes import node_command, observed_team, TeamProcesses
from termes_ros.fleet.deployment import (describe_discovery, discovery_settings, NodeSpec,
                                         SERVER_VARIABLE)
from termes_ros.planning.errors import TermesInputError

POLL_SECONDS = 0.1
"""How long one spin of the observer waits for work."""


def add_host_arguments(parser: argparse.ArgumentParser) -> None:
    """``--params-file --domain-id --discovery-range --static-peers --log-dir``."""
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file for every node, e.g. config/team.yaml '
                        "(repeatable; later files win; default: the nodes' defaults, which "
                        "are config/team.yaml's)")
    parser.add_argument('--domain-id', type=int,
                        help="ROS_DOMAIN_ID of the nodes (default: the environment's, else 0)")
    parser.add_argument('--discovery-range', metavar='RANGE',
                        help='ROS_AUTOMATIC_DISCOVERY_RANGE of the nodes: OFF, LOCALHOST, '
                        "SUBNET or SYSTEM_DEFAULT (default: the environment's, else LOCALHOST)")
    parser.add_argument('--static-peers', metavar='PEERS',
                        help='ROS_STATIC_PEERS of the nodes: addresses of the other hosts, '
                        "separated by semicolons (default: the environment's)")
    parser.add_argument('--log-dir', help="directory for the nodes' logs "
                        '(default: a new temporary directory)')


def host_settings(args: argparse.Namespace) -> dict[str, str]:
    """The nodes' discovery variables: the options, else this process's environment, else
    ROS_DOMAIN_ID 0 and LOCALHOST (TermesInputError for a bad domain or range)."""
    return discovery_settings(os.environ, args.domain_id, args.discovery_range,
                              args.static_peers)


def node_commands(specs: Sequence[NodeSpec], params_files: Sequence[str]
                  ) -> dict[str, list[str]]:
    """The command line of each node by its label, in start order: the parameter files first,
    then the node's own parameters, as the launch files give them."""
    for f in params_files:
        if not Path(f).is_file():
            raise TermesInputError(f'parameter file {f!r} not found')
    return {s.label: node_command(s.executable, *(f'{k}:={v}' for k, v in s.parameters.items()),
                                  ns=s.namespace, params_files=params_files)
            for s in specs}


@contextmanager
def running_nodes(specs: Sequence[NodeSpec], args: argparse.Namespace, what: str,
                  robot_ids: Sequence[str] = ()) -> Iterator[tuple[TeamProcesses, Any, Any]]:
    """``(processes, observer, executor)``: the nodes of ``specs`` running as processes with
    the options' discovery settings, and a TeamObserver of ``robot_ids`` on the same settings;
    prints one line saying what runs where (``what`` names the nodes). Everything is stopped
    on exit, whatever happened; SIGTERM counts as Ctrl-C (:func:`observed_team`).

    With ROS_DISCOVERY_SERVER set, the observer is a super client (ROS_SUPER_CLIENT), so it
    learns of every robot's topics, not only of those it subscribes to already.
    """
    settings = host_settings(args)
    env = {**os.environ, **settings, 'PYTHONUNBUFFERED': '1'}
    commands = node_commands(specs, args.params_file)
    os.environ.update(settings)
    if settings.get(SERVER_VARIABLE):
        os.environ['ROS_SUPER_CLIENT'] = 'TRUE'
    with observed_team(robot_ids, env) as (observer, executor):
        log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='termes-host-'))
        log_dir.mkdir(parents=True, exist_ok=True)
        processes = TeamProcesses(commands, env, log_dir)
        try:
            for name in commands:
                processes.start(name)
            print(f'{what} running with {describe_discovery(settings)}; logs in {log_dir}; '
                  'Ctrl-C stops them', flush=True)
            yield processes, observer, executor
        finally:
            processes.stop()
