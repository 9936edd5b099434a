"""One chaos run of a real multi-process team: every fault the build must survive, at random.

The team (planner, coordinator, world, K agents, each its own OS process on localhost-only
DDS; both journals on ``journal_dir``) builds a structure while faults land at random moments
(seeded): each once the build has reached a random share of its steps, plus a random fraction
of a second so that it lands mid-step. The faults (:func:`plan_faults`):

- agents SIGKILLed (never all of them); a fresh robot joins right after the first kill; the
  first one killed comes back later under its own id;
- an agent SIGSTOPped for a second longer than its lease, then SIGCONTed;
- the coordinator SIGKILLed and started again a second later (it resumes from its journal);
- a torn journal: the coordinator SIGKILLed, its journal cut to half its size, the coordinator
  started on it (it must stop with a one-line error and exit code 2), the journal moved aside
  and the coordinator started without it (it rebuilds its books from the world's record);
- the world SIGKILLed and started again a second later (it resumes from its own journal);
- a full disk (when ``disk`` is given): the disk of both journals filled with zeros; every
  node that fails to write must stop with a one-line error and exit code 2; the disk is freed
  and those nodes are started again on their journals;
- the planner SIGKILLed and started again (it republishes the same plan);
- a second planner of another structure, running for a few seconds (its plan must be refused);
- a rogue participant (:mod:`termes_ros.cli.rogue`): fake reports, a flood of forged requests,
  resets without the admin token, malformed requests and messages.

What the run shows (:class:`RunReport`), each from outside the nodes' own books: whether the
coordinator reported the build finished; whether the world's final heights equal the structure
file's, padded (from the world topic); steps executed twice and never (from the world's motion
stream: block operations per cell against the plan); the logs holding a traceback; the one-line
errors that were expected and missing; and when the build was first reported finished.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
import random
import signal
import sys
import time
from typing import Optional

import numpy as np

from termes_ros.cli.private_disk import SmallDisk
from termes_ros.cli.processes import (node_command, observed_team, ros_environment, spin_once,
                                      spin_until, TeamProcesses)
from termes_ros.cli.team_run import node_commands, TeamOptions
from termes_ros.fleet.observer import BLOCK_KINDS
from termes_ros.fleet.status import BuildState
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import ADD, Plan
from termes_ros.planning.structure import load_structure

KILL_AGENT = 'kill agent'
RESTART_AGENT = 'restart agent'
JOIN_AGENT = 'join agent'
PAUSE_AGENT = 'pause agent'
RESUME_AGENT = 'resume agent'
KILL_COORDINATOR = 'kill coordinator'
RESTART_COORDINATOR = 'restart coordinator'
TEAR_JOURNAL = 'tear journal'
KILL_WORLD = 'kill world'
RESTART_WORLD = 'restart world'
FILL_DISK = 'fill disk'
KILL_PLANNER = 'kill planner'
RESTART_PLANNER = 'restart planner'
SECOND_PLANNER = 'second planner'
STOP_SECOND_PLANNER = 'stop second planner'
ROGUE = 'rogue participant'

FOLLOW_UPS = (RESTART_COORDINATOR, RESTART_WORLD, RESTART_PLANNER, RESUME_AGENT,
              STOP_SECOND_PLANNER)
"""What a fault brings about later; not counted as faults."""

RESTART_DELAY = 1.0
"""Seconds a killed coordinator, world or planner stays down before it is started again."""
SECOND_PLANNER_SECONDS = 8.0
"""How long the second planner runs."""
EXIT_WAIT_SECONDS = 20.0
"""Longest wait for a node that must stop (torn journal, full disk) or a rogue to end."""
NEEDS = {TEAR_JOURNAL: ('coordinator',), KILL_COORDINATOR: ('coordinator',),
         KILL_WORLD: ('world',), FILL_DISK: ('world', 'coordinator'),
         KILL_PLANNER: ('planner',)}
"""The processes a fault acts on, which must be running (else it is put off by a second)."""
OTHER_STRUCTURE = {'castle': 'four_towers'}
"""The second planner's structure (castle for any other)."""


@dataclass
class Fault:
    """One planned fault: ``what`` to ``target`` once ``share`` of the steps are done."""

    share: float
    delay: float
    what: str
    target: str


@dataclass
class RunReport:
    """What a chaos run showed; ``ok`` when it meets every target but time."""

    events: list[str] = field(default_factory=list)
    """Every fault injected and every follow-up (restart, resume), in order, with when."""
    faults: int = 0
    """The faults injected (follow-ups not counted)."""
    completed: bool = False
    steps_done: int = 0
    steps_total: int = 0
    heights_match_target: bool = False
    executed_twice: int = 0
    never_executed: int = 0
    tracebacks: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    finished_seconds: float = 0.0
    """From the first process start until the coordinator first reported the build finished
    (0: never)."""
    error: str = ''

    @property
    def ok(self) -> bool:
        """Completed with the target heights, nothing executed twice, no traceback, no
        problem."""
        return (not self.error and self.completed and self.heights_match_target
                and not self.executed_twice and not self.tracebacks and not self.problems)


def plan_faults(robots: int, kills: int, rng: random.Random, full_disk: bool = True
                ) -> list[Fault]:
    """The chaos schedule (see the module docstring), in the order the faults come due.

    Shares of the build are drawn in 0.1..0.8 so every fault lands mid-build; at most
    ``robots - 1`` original agents are killed, so someone (with the joiner) always remains, and
    the agent paused is one that is not killed.
    """
    if robots < 1 or kills < 0:
        raise TermesInputError(f'need robots >= 1 and kills >= 0, got {robots} and {kills}')
    ids = [f'robot{i}' for i in range(1, robots + 1)]
    kills = min(kills, robots - 1)
    victims = rng.sample(ids, kills)

    def share() -> float:
        return rng.uniform(0.1, 0.8)

    def delay() -> float:
        return rng.uniform(0.0, 0.5)

    faults = [Fault(share(), delay(), KILL_AGENT, v) for v in victims]
    if faults:
        first = min(faults, key=lambda f: f.share)
        faults.append(Fault(first.share, first.delay + 0.01, JOIN_AGENT, f'robot{robots + 1}'))
        faults.append(Fault(min(first.share + rng.uniform(0.05, 0.15), 0.85), delay(),
                            RESTART_AGENT, first.target))
    paused = rng.choice([r for r in ids if r not in victims])
    faults.append(Fault(share(), delay(), PAUSE_AGENT, paused))
    whole = [KILL_COORDINATOR, TEAR_JOURNAL, KILL_WORLD, KILL_PLANNER, SECOND_PLANNER, ROGUE]
    whole += [FILL_DISK] if full_disk else []
    faults += [Fault(share(), delay(), what, what.split()[-1]) for what in whole]
    return sorted(faults, key=lambda f: (f.share, f.delay))


def chaos_commands(opts: TeamOptions, joiners: int, journal_dir: Path, lease: float
                   ) -> dict[str, list[str]]:
    """The command line of every process a chaos run may start, by log name: ``termes team``'s
    (the coordinator and the world journaling in ``journal_dir``, a ``lease`` second lease),
    ``joiners`` extra agents, the second planner and the rogue."""
    commands = node_commands(opts)
    if joiners:
        bigger = node_commands(replace(opts, robots=opts.robots + joiners))
        for i in range(opts.robots + 1, opts.robots + joiners + 1):
            commands[f'robot{i}'] = bigger[f'robot{i}']
    commands['coordinator'] = commands['coordinator'] + [
        '-p', f'journal:={journal_dir / "coordinator.sqlite"}',
        '-p', f'lease_seconds:={float(lease)}']
    commands['world'] = commands['world'] + ['-p', f'journal:={journal_dir / "world.sqlite"}']
    other = OTHER_STRUCTURE.get(opts.structure, 'castle')
    commands['planner2'] = node_command('planner', f'structure:={other}',
                                        f'robots:={opts.robots}', f'rules:={opts.rules}')
    commands['rogue'] = [sys.executable, '-m', 'termes_ros.cli.rogue',
                         *[f'robot{i}' for i in range(1, opts.robots + joiners + 1)]]
    return commands


class ChaosRun:
    """Drives one chaos run: starts the team, injects the faults, restarts what must come back,
    and fills a :class:`RunReport`."""

    def __init__(self, opts: TeamOptions, faults: list[Fault], lease: float, log_dir: Path,
                 disk: Optional[SmallDisk]) -> None:
        self.opts = opts
        self.faults = faults
        self.lease = lease
        self.log_dir = log_dir
        self.disk = disk
        self.journal_dir = disk.path if disk is not None else log_dir
        self.report = RunReport()
        self._expected: dict[str, tuple[str, float]] = {}
        """Processes that must end by themselves: name -> (why, by when)."""
        self._timeline: list[tuple[float, Fault]] = []
        """Faults (and their follow-ups) due at a time: (when, fault)."""
        self._tears = 0
        self._disk_stopped: set[str] = set()
        self._main_plan = ''
        """The plan the coordinator builds first: the team's planner's, which the run is
        judged by (progress of any other plan is not this run's build)."""
        self._progress = None
        """The latest progress of the main plan."""

    def run(self) -> RunReport:
        """Build once under the faults and account for it."""
        env = ros_environment(self.opts.domain_id, self.opts.shared_memory)
        joiners = sum(f.what == JOIN_AGENT for f in self.faults)
        commands = chaos_commands(self.opts, joiners, self.journal_dir, self.lease)
        robots = [n for n in commands if n.startswith('robot')]
        initial = ['world', 'coordinator', 'planner'] + robots[:self.opts.robots]
        with observed_team(robots, env) as (observer, executor):
            self.team = TeamProcesses(commands, env, self.log_dir)
            self.observer = observer
            start = time.monotonic()
            try:
                for name in initial:
                    self.team.start(name)
                self.report.error = self._drive(executor, start)
                spin_until(executor, self._settled, 30.0)
            finally:
                self.team.stop()
                self._account()
        if self.report.error:
            self.report.error += f' (logs in {self.log_dir})'
        return self.report

    # -- the faults ----------------------------------------------------------------------

    def _drive(self, executor, start: float) -> str:
        """Spin and inject the faults when they come due, until the build is finished and
        every fault is done; '' or why not."""
        waiting = list(self.faults)
        while True:
            spin_once(executor, 0.05)
            now = time.monotonic()
            heard = self.observer.progress
            if heard is not None and heard.plan_id:
                self._main_plan = self._main_plan or heard.plan_id
                if heard.plan_id == self._main_plan:
                    self._progress = heard
            progress = self._progress
            share = (progress.steps_done / progress.steps_total
                     if progress is not None and progress.steps_total else 0.0)
            for fault in [f for f in waiting if share >= f.share and not (
                    f.what == RESTART_AGENT and f.target in self.team.procs)]:
                waiting.remove(fault)
                self._timeline.append((now + fault.delay, fault))
            for when, fault in sorted([e for e in self._timeline if e[0] <= now],
                                      key=lambda e: e[0]):
                self._timeline.remove((when, fault))
                self._inject(fault, now, share, start)
            error = self._check_processes(now, start)
            if error:
                return error
            finished = progress is not None and progress.state == BuildState.FINISHED
            if finished and not self.report.finished_seconds:
                self.report.finished_seconds = now - start
            if finished and not waiting and not self._timeline and not self._expected:
                return ''
            if now - start > self.opts.timeout:
                self.team.dump_stacks()
                return (f'timed out after {self.opts.timeout:.0f} s (the live processes wrote '
                        f'their stacks to their logs)')

    def _later(self, seconds: float, what: str, target: str) -> None:
        self._timeline.append((time.monotonic() + seconds, Fault(0.0, 0.0, what, target)))

    def _inject(self, fault: Fault, now: float, share: float, start: float) -> None:
        """Do ``fault`` now (or put it off by a second when what it acts on is down)."""
        team, what, target = self.team, fault.what, fault.target
        if any(name not in team.procs or name in self._expected
               for name in NEEDS.get(what, ())):
            self._timeline.append((now + 1.0, fault))
            return
        label = what if target in what else f'{what} {target}'
        self.report.events.append(f'{label} at {100 * share:.0f}% of the steps '
                                  f'({now - start:.1f} s)')
        self.report.faults += what not in FOLLOW_UPS
        if what in (KILL_AGENT, KILL_COORDINATOR, KILL_WORLD, KILL_PLANNER):
            team.kill(target)
            if what != KILL_AGENT:
                self._later(RESTART_DELAY, 'restart ' + target, target)
        elif what in (JOIN_AGENT, RESTART_AGENT, RESTART_COORDINATOR, RESTART_WORLD,
                      RESTART_PLANNER):
            team.start(target)
        elif what == PAUSE_AGENT:
            team.signal(target, signal.SIGSTOP)
            self._later(self.lease + 1.0, RESUME_AGENT, target)
        elif what == RESUME_AGENT:
            team.signal(target, signal.SIGCONT)
        elif what == TEAR_JOURNAL:
            team.kill('coordinator')
            journal = self.journal_dir / 'coordinator.sqlite'
            size = journal.stat().st_size if journal.exists() else 0
            with open(journal, 'r+b') as f:
                f.truncate(size // 2)
            self._expect('coordinator', TEAR_JOURNAL)
            team.start('coordinator')
        elif what == FILL_DISK:
            self.disk.fill()
            for name in NEEDS[FILL_DISK]:
                self._expect(name, FILL_DISK)
        elif what == SECOND_PLANNER:
            team.start('planner2')
            self._later(SECOND_PLANNER_SECONDS, STOP_SECOND_PLANNER, 'planner2')
        elif what == STOP_SECOND_PLANNER:
            code = team.stop_one('planner2')
            if code != 0:
                self.report.problems.append(f'the second planner exited with code {code}')
            refused = any('competing plan' in log.read_text(errors='replace')
                          for log in self.log_dir.glob('coordinator*.log'))
            self.report.events[-1] += (' (its plan refused)' if refused
                                       else ' (its plan not heard by a coordinator)')
        elif what == ROGUE:
            self._expect('rogue', ROGUE)
            team.start('rogue')

    def _expect(self, name: str, why: str) -> None:
        self._expected[name] = (why, time.monotonic() + EXIT_WAIT_SECONDS)

    def _check_processes(self, now: float, start: float) -> str:
        """Handle the processes that ended (expected or not) and the expected ends that did not
        come; '' or the error that ends the run."""
        team = self.team
        for name, (why, deadline) in list(self._expected.items()):
            code = team.exit_code(name)
            if code is None and now < deadline:
                continue
            del self._expected[name]
            if why == ROGUE:
                self._rogue_ended(code)
            elif code is None:  # a node with nothing to write while the disk was full
                if why == TEAR_JOURNAL:
                    self.report.problems.append('the coordinator ran on a torn journal')
            else:
                self._stopped_by_journal(name, code, why)
            if why == FILL_DISK:
                self._free_disk(now)
        exited = team.exited()
        if exited is not None and exited[0] not in self._expected:
            error = team.exit_report()
            if error is None:
                self.report.events.append(f'{exited[0]} heard nothing, started again '
                                          f'({now - start:.1f} s)')
            return error or ''
        return ''

    def _stopped_by_journal(self, name: str, code: int, why: str) -> None:
        """``name`` stopped on a bad journal (``why``): check its last words, recover it."""
        team = self.team
        last = (team.log_tail(name, 1) or [''])[0]
        team.forget(name)
        if code != 2 or not (last.startswith('termes: error: ') and 'journal' in last):
            self.report.problems.append(f'{name} on a {why}: exit code {code}, last line '
                                        f'{last!r}')
        if why == FILL_DISK:
            self._disk_stopped.add(name)
        if why == TEAR_JOURNAL:  # the recovery docs/faults.md gives: move it aside, restart
            self._tears += 1
            for file_name in ('coordinator.sqlite', 'coordinator.sqlite-journal'):
                path = self.journal_dir / file_name
                if path.exists():
                    path.rename(path.with_name(f'{file_name}.torn{self._tears}'))
            team.start(name)

    def _free_disk(self, now: float) -> None:
        """A node stopped on the full disk (or never wrote to it): free it, start again the
        nodes that stopped on it (only those: another fault may have a node down meanwhile,
        and will start it itself), and give the other node two more seconds to fail on a write
        it began before."""
        self.disk.free()
        for node in sorted(self._disk_stopped):
            self.team.start(node)
        self._disk_stopped.clear()
        for node in NEEDS[FILL_DISK]:
            if node in self._expected:
                why, deadline = self._expected[node]
                self._expected[node] = (why, min(deadline, now + 2.0))

    def _rogue_ended(self, code: Optional[int]) -> None:
        team = self.team
        if code is None:
            team.stop_one('rogue')
            self.report.problems.append('the rogue participant did not end')
            return
        said = (team.log_tail('rogue', 1) or [''])[0]
        team.forget('rogue')
        if code != 0 or not said.endswith(' 0 accepted'):
            self.report.problems.append(f'rogue participant: exit code {code}, {said!r}')

    # -- the accounting ------------------------------------------------------------------

    def _target(self) -> Optional[np.ndarray]:
        """The structure file's heights padded to the world's grid (None: no world yet)."""
        heights = self.observer.heights()
        if heights is None:
            return None
        structure = load_structure(self.opts.structure)
        rows, cols = len(heights), len(heights[0]) if heights else 0
        pad_r, pad_c = rows - structure.shape[0], cols - structure.shape[1]
        if pad_r < 0 or pad_c < 0 or pad_r % 2 or pad_c % 2:
            return None
        return np.pad(structure, ((pad_r // 2,) * 2, (pad_c // 2,) * 2))

    def _settled(self) -> bool:
        """The last world state arrived: the target shows with nothing carried."""
        w, target = self.observer.world, self._target()
        return (w is not None and target is not None
                and np.array_equal(np.array(self.observer.heights()), target)
                and not any(r.carrying_block for r in w.robots))

    def _account(self) -> None:
        report, observer = self.report, self.observer
        progress = self._progress
        if progress is not None:
            report.completed = bool(report.finished_seconds)
            report.steps_done, report.steps_total = progress.steps_done, progress.steps_total
        target = self._target()
        report.heights_match_target = target is not None and np.array_equal(
            np.array(observer.heights()), target)
        plan = observer.heard_plan(self._main_plan)
        if plan is not None:
            report.executed_twice, report.never_executed = executions_off_plan(
                plan, observer.bodies.motions)
        report.tracebacks = sorted(p.name for p in self.log_dir.glob('*.log')
                                   if 'Traceback' in p.read_text(errors='replace'))


def executions_off_plan(plan: Plan, motions) -> tuple[int, int]:
    """(block operations beyond the plan's, plan operations missing), per cell and kind, from
    the world's motions: a step executed twice drops (or picks up) one block too many on its
    cell. O(steps + motions)."""
    pick_up, drop = BLOCK_KINDS
    wanted: dict[tuple, int] = {}
    for step in plan.steps:
        key = (drop if step.op == ADD else pick_up, tuple(step.cell))
        wanted[key] = wanted.get(key, 0) + 1
    seen: dict[tuple, int] = {}
    for m in motions:
        if m.kind in BLOCK_KINDS and m.dst is not None:
            key = (m.kind, tuple(m.dst))
            seen[key] = seen.get(key, 0) + 1
    extra = sum(max(0, n - wanted.get(k, 0)) for k, n in seen.items())
    missing = sum(max(0, n - seen.get(k, 0)) for k, n in wanted.items())
    return extra, missing
