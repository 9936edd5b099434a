"""Independent checks of a team build: the rules (from the robots' reports and the world's
record) and the bodies (from the world's motions).

:class:`RuleObserver` checks that the rules held, independently of the coordinator: it is fed
(robot, step, start, end) from the robots' published states, the world's record of the steps
whose block it moved, in the order it moved them, and the batches / dependencies from the
planner's plan. Rules checked:

- ``paper``: two steps whose executions overlap in time belong to the same batch;
- both: the world moved every step's block after those of the steps that last wrote a cell it
  walks over or writes (``block_predecessors``: the graph execution lets steps overlap, but a
  cell never sees a later step before the one that gives it its height; the paper batches keep
  that order too); every step of the plan executed exactly once. A step that only walks over a
  cell a later step writes may do its own block operation after that write (it has passed the
  cell by then): such pairs are not checked, since the record holds block operations only.

The order comes from the world's own record (the latest world state holds all of it), not from
its motion stream, so a motion a busy observer missed cannot hide or fake a violation.

Sweep over executions sorted by start: O(n log n + overlapping pairs) for paper; the order
check is O(steps + edges).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from termes_ros.fleet.world import Motion, RETIRE
from termes_ros.planning.plan import Cell
from termes_ros.planning.schedule import DAG, PAPER

MOVES = ('move', 'leave')
"""The motion kinds that take a robot from one place to another."""
BLOCK_KINDS = ('pick_up', 'drop')
"""The motion kinds that move a block (on the grid when the motion's ``dst`` is a cell)."""


@dataclass(frozen=True)
class Execution:
    """One robot's execution of one step, by its own clock (seconds)."""

    step_id: int
    robot_id: str
    started: float
    finished: float


class RuleObserver:
    """Collects executions and lists the rule violations among them."""

    def __init__(self, rules: str, steps_total: int, batch_of: Sequence[int],
                 predecessors: Sequence[Sequence[int]]) -> None:
        if rules not in (PAPER, DAG):
            raise ValueError(f'unknown rules {rules!r}')
        self.rules = rules
        self.steps_total = steps_total
        self._batch_of = list(batch_of)
        self._preds = predecessors
        self._seen: set[tuple[str, int, float]] = set()
        self.executions: list[Execution] = []
        self._world_order: list[int] = []

    def record_world_order(self, done_steps: Sequence[int]) -> None:
        """The world's record: the steps whose block it moved, in the order it moved them
        (replaces the record given before; the latest holds every earlier one)."""
        self._world_order = list(done_steps)

    def record(self, execution: Execution) -> None:
        """Add an execution (the same one seen again, e.g. a re-sent state, counts once)."""
        key = (execution.robot_id, execution.step_id, execution.started)
        if key not in self._seen:
            self._seen.add(key)
            self.executions.append(execution)

    def order(self) -> list[int]:
        """Step ids in order of their start."""
        return [e.step_id for e in sorted(self.executions, key=lambda e: e.started)]

    def count_problems(self) -> list[str]:
        """Steps executed more than once, never, or not in the plan."""
        counts: dict[int, int] = {}
        for e in self.executions:
            counts[e.step_id] = counts.get(e.step_id, 0) + 1
        out = [f'step {s} executed {n} times' for s, n in sorted(counts.items()) if n > 1]
        out += [f'step {s} is not in the plan' for s in counts if not 0 <= s < self.steps_total]
        missing = self.steps_total - sum(1 for s in counts if 0 <= s < self.steps_total)
        if missing:
            out.append(f'{missing} steps never executed')
        return out

    def rule_violations(self) -> list[str]:
        """Pairs of executions that break the rules in force, and steps the world did before a
        predecessor."""
        out = self._paper_violations() if self.rules == PAPER else []
        return out + self._order_violations()

    def _paper_violations(self) -> list[str]:
        out = []
        active: list[Execution] = []
        for e in sorted(self.executions, key=lambda x: x.started):
            active = [a for a in active if a.finished > e.started]
            for a in active:
                if self._batch_of[a.step_id] != self._batch_of[e.step_id]:
                    out.append(f'steps {a.step_id} (batch {self._batch_of[a.step_id]}) and '
                               f'{e.step_id} (batch {self._batch_of[e.step_id]}) overlapped')
            active.append(e)
        return out

    def _order_violations(self) -> list[str]:
        """Every step in the world's order after each of its block predecessors."""
        done: set[int] = set()
        out = []
        for sid in self._world_order:
            if not 0 <= sid < self.steps_total:
                out.append(f'the world moved a block for step {sid}, which is not in the plan')
                continue
            out += [f'step {sid} moved its block before its predecessor {p} did'
                    for p in self._preds[sid] if p not in done]
            done.add(sid)
        return out


@dataclass(frozen=True)
class BodyReport:
    """What :class:`BodyObserver` found: one line per pair of robots on one cell, per swap and
    per block operation on a cell a robot stood on."""

    shared_cells: list[str]
    swaps: list[str]
    blocked_operations: list[str]

    @property
    def total(self) -> int:
        """All collisions found."""
        return len(self.shared_cells) + len(self.swaps) + len(self.blocked_operations)


class BodyObserver:
    """Checks, from the world's motions alone, that robots never collided.

    A robot is *on* a cell from the end of the move that enters it to the end of the move that
    leaves it (at the reservoir, which holds any number, it is on no cell); a robot the world
    took away left its cell then (a retire motion), or, if that motion is missing, when its next
    motion started. Found:
    two robots on one cell at once; two moves along one edge in opposite directions at
    overlapping times (the ground-entry edge included); a block operation on a cell another
    robot is on during the operation. O(m log m + collisions) for m motions.
    """

    def __init__(self) -> None:
        self.motions: list[Motion] = []

    def record(self, motion: Motion) -> None:
        """Add one motion of the world (any order)."""
        self.motions.append(motion)

    def report(self) -> BodyReport:
        """The collisions among the motions recorded so far."""
        stays = self._stays()
        return BodyReport(self._shared(stays), self._swaps(), self._blocked(stays))

    def _stays(self) -> dict[Cell, list[tuple[float, float, str]]]:
        """Per cell, the (from, until, robot) intervals robots were on it."""
        by_robot: dict[str, list[Motion]] = {}
        for m in self.motions:
            by_robot.setdefault(m.robot_id, []).append(m)
        stays: dict[Cell, list[tuple[float, float, str]]] = {}
        for rid, motions in by_robot.items():
            here, since = None, 0.0
            for m in sorted(motions, key=lambda m: (m.start, m.end)):
                if m.src != here:
                    if here is not None:
                        stays.setdefault(here, []).append((since, m.start, rid))
                    here, since = m.src, m.start
                if m.kind in MOVES or m.kind == RETIRE:
                    if here is not None:
                        stays.setdefault(here, []).append((since, m.end, rid))
                    here, since = m.dst, m.end
            if here is not None:
                stays.setdefault(here, []).append((since, float('inf'), rid))
        return stays

    @staticmethod
    def _shared(stays: dict[Cell, list[tuple[float, float, str]]]) -> list[str]:
        out = []
        for cell, spans in sorted(stays.items()):
            active: list[tuple[float, float, str]] = []
            for start, end, rid in sorted(spans):
                active = [a for a in active if a[1] > start]
                out += [f'robots {a[2]} and {rid} both on {list(cell)} at {start:.3f}'
                        for a in active if a[2] != rid and start < end]
                active.append((start, end, rid))
        return out

    def _swaps(self) -> list[str]:
        edges: dict[tuple, list[Motion]] = {}
        for m in self.motions:
            if m.kind in MOVES:
                edges.setdefault((m.src, m.dst), []).append(m)
        out = []
        for (src, dst), forward in edges.items():
            if (src is None, src) > (dst is None, dst):
                continue
            for a in forward:
                out += [f'robots {a.robot_id} and {b.robot_id} swapped between {src} and {dst}'
                        for b in edges.get((dst, src), ())
                        if a.start < b.end and b.start < a.end]
        return out

    def _blocked(self, stays: dict[Cell, list[tuple[float, float, str]]]) -> list[str]:
        out = []
        for m in self.motions:
            if m.kind in MOVES or m.dst is None:
                continue
            for start, end, rid in stays.get(m.dst, ()):
                if rid != m.robot_id and (start < m.end or start <= m.start) and m.start < end:
                    out.append(f'robot {m.robot_id} did {m.kind} on {list(m.dst)} at '
                               f'{m.start:.3f} while robot {rid} was on it')
        return out
