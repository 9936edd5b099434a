"""The flags several verbs share, each written once.

Planner flags (:func:`add_planner_arguments`) map one to one onto the fields of
:class:`~termes_ros.planning.planner.PlannerOptions` and take their defaults from it, so a new
planner option is one field there plus one entry in :data:`PLANNER_FLAGS`. The objective's
flags (:func:`add_objective_arguments`: ``--objective --robots --steps-weight``) are kept apart,
since team runs have a ``--robots`` of their own. Team-run flags
(:func:`add_run_arguments`) take theirs from
:class:`~termes_ros.cli.team_run.TeamOptions`.
"""

from __future__ import annotations

import argparse
from dataclasses import fields
import os
from typing import Any, Callable

from termes_ros.cli.team_run import TeamOptions
from termes_ros.planning.expand import ORDERS
from termes_ros.planning.makespan import OBJECTIVES
from termes_ros.planning.planner import PlannerOptions
from termes_ros.planning.schedule import PAPER, RULES
from termes_ros.planning.search import ENTRIES
from termes_ros.planning.structure import MAX_HEIGHT
from termes_ros.planning.trees import TREE_KINDS


def bounded_int(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]`` (no upper bound when ``high`` is None)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
        if value < low or (high is not None and value > high):
            bounds = f'at least {low}' if high is None else f'between {low} and {high}'
            raise argparse.ArgumentTypeError(f'{value} is not {bounds}')
        return value
    return parse


def nonneg_float(text: str) -> float:
    """An argparse type: a finite number at least 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not 0 <= value < float('inf'):
        raise argparse.ArgumentTypeError(f'{text} is not a finite number at least 0')
    return value


TRIPS = ('short', 'tree')
"""``--trips`` values: ``short`` is ``PlannerOptions.short_trips`` true."""
PLANNER_FLAGS: dict[str, tuple[str, dict[str, Any]]] = {
    'tree': ('--tree', dict(choices=TREE_KINDS,
                            help='spanning tree the planner works on (default: mst; ramps on '
                                 'a site)')),
    'pad': ('--pad', dict(type=bounded_int(0, MAX_HEIGHT), metavar='P',
                          help='rings of zeros around the structure (default: its max height)')),
    'seed': ('--seed', dict(type=bounded_int(0), metavar='S',
                            help='seed of every random choice (default: %(default)s)')),
    'order': ('--order', dict(choices=ORDERS,
                              help='step order within a wave: level by level, depth-first, or '
                                   'in rounds (same steps; default: %(default)s)')),
    'short_trips': ('--trips', dict(choices=TRIPS,
                                    help='short: robots take the shortest way over the cells no '
                                         'step builds on (same steps); tree: they walk the '
                                         'planning tree as it is, as in the paper '
                                         '(default: %(default)s)')),
    'search_flips': ('--search-flips', dict(type=int, metavar='N',
                                            help='improve the tree by N flips of local search '
                                                 '(default: %(default)s)')),
    'cycle_filter': ('--cycle-filter', dict(type=int, metavar='C',
                                            help='local search: only add edges whose ends are '
                                                 'closer than C in the tree (default: no '
                                                 'filter)')),
    'entries': ('--entries', dict(choices=ENTRIES,
                                  help='corner: one entry, the root; border: the local search '
                                       'may use any border cell as an entry (default: '
                                       '%(default)s)')),
}
"""Per field of PlannerOptions that a flag sets: the flag and its argparse keywords."""
TEAM_PLANNER_FIELDS = tuple(f.name for f in fields(TeamOptions) if f.name in PLANNER_FLAGS)
"""The planner options a team run passes on to the planner node (TeamOptions has them)."""


def add_planner_arguments(parser: argparse.ArgumentParser, *names: str) -> None:
    """The flags of the PlannerOptions fields ``names`` (none given: every one of
    :data:`PLANNER_FLAGS`), each stored under its field's name, defaults from PlannerOptions."""
    defaults = PlannerOptions()
    for name in names or PLANNER_FLAGS:
        flag, keywords = PLANNER_FLAGS[name]
        default = getattr(defaults, name)
        if name == 'short_trips':
            default = TRIPS[0] if default else TRIPS[1]
        parser.add_argument(flag, dest=name, default=default, **keywords)


OBJECTIVE_FIELDS = ('objective', 'robots', 'steps_weight')
"""The PlannerOptions fields of :func:`add_objective_arguments`."""


def add_objective_arguments(parser: argparse.ArgumentParser) -> None:
    """``--objective --robots --steps-weight``: what the local search minimises (defaults from
    PlannerOptions)."""
    defaults = PlannerOptions()
    parser.add_argument('--objective', choices=OBJECTIVES, default=defaults.objective,
                        help='steps: the fewest steps (the paper); makespan: the shortest '
                             'collision-free schedule for --robots robots, by a makespan '
                             'search of --search-flips tried flips (default tree rays, ramps '
                             'on a site; docs/planning.md) (default: %(default)s)')
    parser.add_argument('--robots', type=bounded_int(1), metavar='K', default=defaults.robots,
                        help='makespan objective: the team size K (default: %(default)s)')
    parser.add_argument('--steps-weight', type=nonneg_float, metavar='W',
                        default=defaults.steps_weight,
                        help='makespan objective: time units one step costs, added to the '
                             'makespan (default: %(default)s)')


def add_team_tree_argument(parser: argparse.ArgumentParser) -> None:
    """``--tree`` of a team run: defaults to '', which plans on
    :func:`~termes_ros.planning.planner.tree_for_team`."""
    flag, keywords = PLANNER_FLAGS['tree']
    parser.add_argument(flag, dest='tree', default=TeamOptions.tree,
                        **{**keywords, 'help': 'spanning tree the planner works on (default: '
                           'rays for more than one robot, mst for one)'})


def add_team_planner_arguments(parser: argparse.ArgumentParser) -> None:
    """The planner flags of a team run (:data:`TEAM_PLANNER_FIELDS`), the tree's as
    :func:`add_team_tree_argument`."""
    add_planner_arguments(parser, *(name for name in TEAM_PLANNER_FIELDS if name != 'tree'))
    add_team_tree_argument(parser)


def planner_options(args: argparse.Namespace) -> PlannerOptions:
    """The PlannerOptions of the planner flags in ``args`` (:func:`add_planner_arguments`, and
    :func:`add_objective_arguments` if given; the fields without a flag default)."""
    chosen = {name: getattr(args, name) for name in PLANNER_FLAGS if hasattr(args, name)}
    if hasattr(args, 'objective'):  # add_objective_arguments
        chosen.update({name: getattr(args, name) for name in OBJECTIVE_FIELDS})
    if 'short_trips' in chosen:
        chosen['short_trips'] = chosen['short_trips'] == TRIPS[0]
    return PlannerOptions(**chosen)


def describe_options(options: PlannerOptions, hide: tuple[str, ...] = (), **shown: object
                     ) -> str:
    """``tree mst, pad None, ...``: the options a flag sets but those in ``hide``, ``shown``
    replacing or adding some values."""
    values = {f.name: getattr(options, f.name) for f in fields(options)
              if f.name in PLANNER_FLAGS and f.name not in hide}
    return ', '.join(f'{name} {value}' for name, value in {**values, **shown}.items())


def add_rules_argument(parser: argparse.ArgumentParser,
                       detail: str = "paper: the paper's batches and barrier; dag: the "
                                     'dependency DAG', default: str = PAPER) -> None:
    """``--rules paper|dag``: the synchronization rules of a schedule or a team run;
    ``detail`` says what they mean there."""
    parser.add_argument('--rules', choices=RULES, default=default,
                        help=f'{detail} (default: %(default)s)')


def env_domain(fallback: int) -> int:
    """ROS_DOMAIN_ID from the environment when it is a number, else ``fallback``."""
    value = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(value) if value.isdigit() else fallback


def add_run_arguments(parser: argparse.ArgumentParser, domain_id: int = TeamOptions.domain_id,
                      timeout: float = TeamOptions.timeout,
                      logs: str = "the processes' logs") -> None:
    """``--rules --domain-id --timeout --log-dir --no-shared-memory``: how any team run
    (``termes team``, ``bench team``) is held, with the defaults given."""
    add_rules_argument(parser, "paper: the paper's model, robots pass through each other; dag: "
                               'robots have bodies and run the collision-free schedule as an '
                               'action dependency graph', TeamOptions.rules)
    add_place_arguments(parser, domain_id, timeout, logs)
    add_transport_argument(parser)


def add_transport_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-shared-memory``: the team's DDS traffic over UDP on 127.0.0.1 only."""
    parser.add_argument('--no-shared-memory', dest='shared_memory', action='store_false',
                        help='DDS over UDP on 127.0.0.1 only, no shared memory (discovery '
                        'range SYSTEM_DEFAULT with config/fastdds_udp_localhost.xml; '
                        'docs/security.md)')


def add_place_arguments(parser: argparse.ArgumentParser, domain_id: int, timeout: float,
                        logs: str, temporary: str = 'a new temporary directory') -> None:
    """``--domain-id --timeout --log-dir``: where a run of real processes is held (its ROS
    domain, how long it may take, where its logs go: else ``temporary``), with the defaults
    given."""
    parser.add_argument('--domain-id', type=int, default=env_domain(domain_id),
                        help=f'ROS_DOMAIN_ID of the runs (default: $ROS_DOMAIN_ID, else '
                        f'{domain_id})')
    parser.add_argument('--timeout', type=float, default=timeout,
                        help='give up a run after this many seconds (default: %(default)g)')
    parser.add_argument('--log-dir', help=f'directory for {logs} (default: {temporary})')
