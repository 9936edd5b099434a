"""Where a fleet's nodes run: the central host's nodes, one robot host's agents, and the DDS
discovery settings they run with (ROS-free).

The launch files (``launch/*.launch.py``, through :mod:`termes_ros.fleet_launch`) and the
``termes central`` / ``termes agents`` verbs start the nodes these functions list, with the
parameters they give, so the two ways in cannot drift apart. docs/fleet.md shows a fleet on
several hosts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import re
from typing import Any, Mapping, Optional, Sequence, Union

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.schedule import RULES

DISCOVERY_RANGES = ('OFF', 'LOCALHOST', 'SUBNET', 'SYSTEM_DEFAULT')
"""The values of ROS_AUTOMATIC_DISCOVERY_RANGE that Jazzy knows."""
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'
"""The range when neither the caller nor the environment names one: DDS stays on this machine
until the user says otherwise (Jazzy's own default would be SUBNET)."""
MAX_DOMAIN_ID = 232
"""The highest ROS_DOMAIN_ID Fast DDS accepts."""
DOMAIN_VARIABLE = 'ROS_DOMAIN_ID'
RANGE_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PEERS_VARIABLE = 'ROS_STATIC_PEERS'
SERVER_VARIABLE = 'ROS_DISCOVERY_SERVER'
LOCALHOST_ONLY_VARIABLE = 'ROS_LOCALHOST_ONLY'
DISCOVERY_VARIABLES = (DOMAIN_VARIABLE, RANGE_VARIABLE, PEERS_VARIABLE, SERVER_VARIABLE)
"""Every variable that decides whom a node discovers, in the order they are reported."""
UNREACHABLE_LOG_SECONDS = 5.0
"""How often an agent that cannot find the coordinator says so."""

_ROBOT_ID = re.compile(r'[A-Za-z][A-Za-z0-9_]*')


@dataclass(frozen=True)
class NodeSpec:
    """One node to start: its process name (log file, launch output), the package executable,
    its namespace ('' for the root), the parameters that override the parameter file, and
    whether a launch starts it again when it ends by itself (the coordinator: one that hears
    nothing ends so, docs/faults.md)."""

    label: str
    executable: str
    namespace: str = ''
    parameters: Mapping[str, Any] = field(default_factory=dict)
    respawn: bool = False


WORLD = NodeSpec('world', 'world')
"""The world node: with the central nodes by default, with the agents where physics should not
cross the network (``termes agents --world``, docs/latency.md)."""


def central_nodes(structure: str, robots: int, rules: str, world: bool = True
                  ) -> list[NodeSpec]:
    """The central host's nodes in start order: the world (unless ``world`` is false),
    coordinator, and the planner planning ``structure`` (file or built-in name) in batches for
    ``robots`` robots under ``rules``.

    Raises TermesInputError for unknown rules or fewer than one robot.
    """
    if rules not in RULES:
        raise TermesInputError(f'rules must be paper or dag, got {rules!r}')
    if robots < 1:
        raise TermesInputError(f'robot count must be at least 1, got {robots}')
    planner = NodeSpec('planner', 'planner',
                       parameters={'structure': structure, 'robots': robots, 'rules': rules})
    coordinator = NodeSpec('coordinator', 'coordinator', respawn=True)
    return ([WORLD] if world else []) + [coordinator, planner]


def agent_nodes(robot_ids: Sequence[str]) -> list[NodeSpec]:
    """One agent per robot id, in namespace ``/<robot_id>`` (so it publishes
    ``/<robot_id>/state``) and with that ``robot_id`` parameter."""
    return [NodeSpec(rid, 'agent', rid, {'robot_id': rid}) for rid in robot_ids]


def robot_ids(names: Union[str, Sequence[str]] = '', count: int = 3, prefix: str = 'robot',
              first: int = 1) -> list[str]:
    """The robot ids of one host: ``names`` (a list, or one string separated by commas or
    spaces) when given, else ``count`` ids ``<prefix><first>``, ``<prefix><first + 1>``, ...

    Each id names a ROS namespace, so it must be a letter followed by letters, digits or
    underscores; ids must be unique. Raises TermesInputError otherwise.
    """
    ids = names.replace(',', ' ').split() if isinstance(names, str) else list(names)
    if not ids:
        if count < 1:
            raise TermesInputError(f'robot count must be at least 1, got {count}')
        if first < 0:
            raise TermesInputError(f'first robot number must be at least 0, got {first}')
        ids = [f'{prefix}{n}' for n in range(first, first + count)]
    for rid in ids:
        if not _ROBOT_ID.fullmatch(rid):
            raise TermesInputError(f'robot id {rid!r} is no ROS namespace: use a letter, then '
                                   'letters, digits or underscores')
    repeated = sorted({rid for rid in ids if ids.count(rid) > 1})
    if repeated:
        raise TermesInputError(f'robot ids must be unique, repeated: {", ".join(repeated)}')
    return ids


def discovery_settings(environ: Mapping[str, str], domain_id: Union[int, str, None] = None,
                       discovery_range: Optional[str] = None,
                       static_peers: Optional[str] = None) -> dict[str, str]:
    """The discovery variables a fleet's nodes run with, by name.

    Each comes from its argument when given (not None and not ''), else from ``environ``:
    ``ROS_DOMAIN_ID`` (ROS's default 0 when neither has one), ``ROS_AUTOMATIC_DISCOVERY_RANGE``
    (:data:`DEFAULT_DISCOVERY_RANGE`, LOCALHOST, when neither has one), ``ROS_STATIC_PEERS``
    (semicolon-separated addresses; left out when neither has any). ``ROS_DISCOVERY_SERVER`` is
    passed on from ``environ`` as it is. Raises TermesInputError for a domain outside
    0..232 or an unknown range.
    """
    def pick(given, name: str) -> str:
        return str(given).strip() if given not in (None, '') else environ.get(name, '').strip()

    domain = pick(domain_id, DOMAIN_VARIABLE) or '0'
    if not domain.isdigit() or int(domain) > MAX_DOMAIN_ID:
        raise TermesInputError(f'ROS domain id must be in 0..{MAX_DOMAIN_ID}, got {domain!r}')
    scope = (pick(discovery_range, RANGE_VARIABLE) or DEFAULT_DISCOVERY_RANGE).upper()
    if scope not in DISCOVERY_RANGES:
        raise TermesInputError(f'discovery range must be one of {", ".join(DISCOVERY_RANGES)}, '
                               f'got {scope!r}')
    out = {DOMAIN_VARIABLE: str(int(domain)), RANGE_VARIABLE: scope}
    peers = pick(static_peers, PEERS_VARIABLE)
    if peers:
        out[PEERS_VARIABLE] = peers
    if environ.get(SERVER_VARIABLE):
        out[SERVER_VARIABLE] = environ[SERVER_VARIABLE]
    return out


def describe_discovery(environ: Mapping[str, str]) -> str:
    """One line naming every discovery variable of ``environ`` and its value (or 'unset'), and
    the deprecated ROS_LOCALHOST_ONLY when set (it overrides the others), for logs that must say
    why nodes on other hosts are not found."""
    names = DISCOVERY_VARIABLES + ((LOCALHOST_ONLY_VARIABLE,)
                                   if environ.get(LOCALHOST_ONLY_VARIABLE) else ())
    return ', '.join(f'{name}={environ[name]}' if environ.get(name) else f'{name} unset'
                     for name in names)


def unreachable_message(seconds: float, environ: Mapping[str, str]) -> str:
    """What an agent (or ``termes agents``) logs while no coordinator answers: for how long, the
    discovery variables in force, and what to check."""
    return (f'cannot reach the coordinator for {seconds:.0f} s ({describe_discovery(environ)}): '
            'is it running on the same ROS_DOMAIN_ID, and can DDS discovery cross between the '
            'hosts (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, ROS_STATIC_PEERS or '
            'ROS_DISCOVERY_SERVER; see docs/fleet.md)?')
