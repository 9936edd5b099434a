"""One team build on ROS 2, end to end: its options, its processes' command lines, the run and
its summary (``termes team``, ``termes bench team`` and ``termes bench faults`` run it).

Starts the planner, the coordinator, the world and K agents (namespaces ``/robot1`` ..) as
separate OS processes on localhost-only DDS (:mod:`termes_ros.cli.processes`), watches them with
a :class:`~termes_ros.nodes.observer.TeamObserver` until the coordinator reports the build
finished, and sums up what the observer saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
import tempfile
import time
from typing import Callable, Optional

from termes_ros.cli.processes import (node_command, observed_team, ros_environment, spin_once,
                                      spin_until, TeamProcesses)
from termes_ros.fleet.status import BuildState
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.planner import PlannerOptions, tree_for_team
from termes_ros.planning.schedule import DAG, RULES
from termes_ros.planning.structure import load_structure

DEFAULT_DOMAIN = 42
SETTLE_SECONDS = 30.0
"""Longest wait for a run's last states after the build is reported finished: on a loaded
machine the last robot states can trail the coordinator's progress by several seconds."""


@dataclass
class TeamOptions:
    """Everything a team run needs; the planner's options default as in
    :class:`~termes_ros.planning.planner.PlannerOptions`, but for the tree: '' plans on
    :func:`~termes_ros.planning.planner.tree_for_team` (rays for more than one robot)."""

    structure: str
    robots: int = 3
    rules: str = DAG
    tree: str = ''
    seed: int = PlannerOptions.seed
    search_flips: int = PlannerOptions.search_flips
    domain_id: int = DEFAULT_DOMAIN
    move_seconds: float = 0.0
    pickup_seconds: float = 0.0
    drop_seconds: float = 0.0
    timeout: float = 600.0
    log_dir: Optional[str] = None
    speed_factors: tuple[float, ...] = ()
    pause_probability: float = 0.0
    pause_seconds: float = 0.0
    shared_memory: bool = True
    """False: DDS over loopback UDP only (:func:`~termes_ros.cli.processes.ros_environment`)."""


@dataclass
class TeamSummary:
    """What a team run achieved; ``ok`` when complete and clean."""

    structure: str
    robots: int
    rules: str
    tree: str = ''
    plan_id: str = ''
    steps_total: int = 0
    steps_done: int = 0
    steps_executed: int = 0
    batches: int = 0
    revisions: int = 0
    wall_seconds: float = 0.0
    finished_seconds: float = 0.0
    """From the first process start until the coordinator first reported the build finished."""
    build_seconds: float = 0.0
    refused_actions: int = -1
    collisions_refused: int = -1
    collisions_modelled: bool = True
    collisions_seen: list[str] = field(default_factory=list)
    rule_violations: list[str] = field(default_factory=list)
    count_problems: list[str] = field(default_factory=list)
    heights_match_target: bool = False
    executed_order: list[int] = field(default_factory=list)
    motions_missed: int = 0
    """Accepted world actions whose motion the observer never got: the body check reads that
    stream, so with motions missed its findings may be the observer's own (the rule check
    reads the world's record of the order instead)."""
    final_heights: list[list[int]] = field(default_factory=list)
    error: str = ''

    @property
    def ok(self) -> bool:
        """Complete: every step done once, target reached, nothing refused, rules held, and
        no collision seen when robots have bodies."""
        return (not self.error and self.steps_total == self.steps_done
                and self.heights_match_target and self.refused_actions == 0
                and not self.rule_violations and not self.count_problems
                and not (self.collisions_modelled and self.collisions_seen))

    @property
    def steps_per_second(self) -> float:
        """Steps done per second of building (first claim to last report)."""
        return self.steps_done / self.build_seconds if self.build_seconds > 0 else 0.0


def node_commands(opts: TeamOptions) -> dict[str, list[str]]:
    """The command line of every process of the team by log name, in start order."""
    out = {'world': node_command('world'), 'coordinator': node_command('coordinator'),
           'planner': node_command('planner', f'structure:={opts.structure}',
                                   f'tree:={tree_for_team(opts.tree, opts.robots)}',
                                   f'seed:={opts.seed}',
                                   f'search_flips:={opts.search_flips}',
                                   f'robots:={opts.robots}', f'rules:={opts.rules}')}
    for i in range(1, opts.robots + 1):
        speed = opts.speed_factors[i - 1] if i <= len(opts.speed_factors) else 1.0
        out[f'robot{i}'] = node_command('agent', f'robot_id:=robot{i}',
                                        f'move_seconds:={float(opts.move_seconds)}',
                                        f'pickup_seconds:={float(opts.pickup_seconds)}',
                                        f'drop_seconds:={float(opts.drop_seconds)}',
                                        f'speed_factor:={float(speed)}',
                                        f'pause_probability:={float(opts.pause_probability)}',
                                        f'pause_seconds:={float(opts.pause_seconds)}',
                                        f'pace_seed:={i}', ns=f'robot{i}')
    return out


def run_team(opts: TeamOptions, on_progress: Callable[[object], None] = lambda p: None
             ) -> TeamSummary:
    """Run one team build end to end and return its summary (see the module docstring)."""
    load_structure(opts.structure)
    if opts.rules not in RULES:
        raise TermesInputError(f'rules must be one of {", ".join(RULES)}, got {opts.rules!r}')
    if opts.robots < 1:
        raise TermesInputError(f'robot count must be at least 1, got {opts.robots}')
    opts = replace(opts, tree=tree_for_team(opts.tree, opts.robots))
    env = ros_environment(opts.domain_id, opts.shared_memory)
    robot_ids = [f'robot{i}' for i in range(1, opts.robots + 1)]
    with observed_team(robot_ids, env) as (observer, executor):
        log_dir = Path(opts.log_dir or tempfile.mkdtemp(prefix='termes-team-'))
        log_dir.mkdir(parents=True, exist_ok=True)
        summary = TeamSummary(opts.structure, opts.robots, opts.rules, opts.tree)
        commands = node_commands(opts)
        team = TeamProcesses(commands, env, log_dir)
        start = time.monotonic()
        try:
            for name in commands:
                team.start(name)
            summary.error = _watch(opts, observer, executor, team, start, log_dir, on_progress)
            summary.finished_seconds = time.monotonic() - start
            spin_until(executor, lambda: build_settled(observer), SETTLE_SECONDS)
        finally:
            team.stop()
            fill_summary(summary, observer, time.monotonic() - start)
    return summary


def _watch(opts: TeamOptions, observer, executor, team: TeamProcesses, start: float,
           log_dir: Path, on_progress) -> str:
    """Spin until the coordinator reports the build finished; '' or what went wrong."""
    while True:
        spin_once(executor, 0.1)
        if observer.progress is not None:
            on_progress(observer.progress)
            if observer.progress.state == BuildState.FINISHED:
                return ''
        error = team.exit_report()
        if error:
            return error
        if time.monotonic() - start > opts.timeout:
            team.dump_stacks()
            return (f'timed out after {opts.timeout:.0f} s (logs in {log_dir}, with the stacks '
                    f'of the live processes)')


def build_settled(observer) -> bool:
    """The last world state and robot states arrived: every step seen once, target reached."""
    rules = observer.rule_observer()
    return (rules is not None and not rules.count_problems() and observer.batches_complete
            and observer.heights() == observer.plan.target)


def fill_summary(summary: TeamSummary, observer, wall: float) -> None:
    """Fill ``summary`` from what ``observer`` saw, the run having taken ``wall`` seconds."""
    summary.wall_seconds = wall
    progress = observer.progress
    if progress is not None:
        summary.plan_id = progress.plan_id
        summary.steps_total, summary.steps_done = progress.steps_total, progress.steps_done
        summary.build_seconds = progress.elapsed_seconds
        summary.revisions = progress.revisions
    if observer.batch_count is not None:
        summary.batches = observer.batch_count
    if observer.world is not None:
        summary.refused_actions = observer.world.actions_refused
        summary.collisions_refused = observer.world.collisions_refused
        summary.collisions_modelled = observer.world.collisions_modelled
        summary.final_heights = observer.heights()
        summary.motions_missed = max(0, observer.world.actions_accepted
                                     - len(observer.bodies.motions))
        summary.heights_match_target = (observer.plan is not None
                                        and summary.final_heights == observer.plan.target)
    bodies = observer.bodies.report()
    summary.collisions_seen = bodies.shared_cells + bodies.swaps + bodies.blocked_operations
    rules = observer.rule_observer()
    if rules is not None:
        summary.rule_violations = rules.rule_violations()
        summary.count_problems = rules.count_problems()
        summary.executed_order = rules.order()
        summary.steps_executed = len(rules.executions)
