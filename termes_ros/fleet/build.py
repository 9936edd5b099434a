"""The steps of one build: which are pending, claimed or done, and which may run next (ROS-free).

A :class:`Build` holds one plan under one set of rules; the
:class:`~termes_ros.fleet.coordinator.Coordinator` around it deals with the robots (sessions,
leases, request checks), the journal and the progress figures, and replaces the build as a whole
on a new plan or a reset.

Rules: under ``dag`` nothing is handed out (the robots run the schedule's revisions,
:mod:`termes_ros.fleet.graph_run`); the build keeps the step states the world's record gives.
``paper`` hands out only steps of the current batch of the paper schedule and opens the next
batch when every step of the current one is done (the barrier); a batch is cut for the robots
holding a lease when it opens (the live fleet: robots die and join), the plan's count until
that many robots registered. Inside a batch a step also waits for its physical predecessors
(``dag_predecessors``: an earlier step that writes a cell this one reads or writes, or reads the
cell it writes), because the paper's rules ignore timing: a batch may hold a step on a node and
a later one on its ancestor, and if the later robot raises the ancestor while the earlier robot
still has to walk back over it, the way back can become illegal. The lowest ready step id goes
first, so one robot executes the plan in its sequential order. A claim or a finished step costs
O(log n) plus the step's successors.

A claimed step whose robot vanished is *orphaned*: it stays claimed, without an owner, until it
is reconciled with the world's heights: the block moved -> done, not moved -> pending again.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
from typing import Callable, Optional

from termes_ros.fleet.status import StepState
from termes_ros.planning.dag import dag_predecessors
from termes_ros.planning.plan import ADD, Cell, Plan, plan_id, Step
from termes_ros.planning.schedule import DAG, PAPER, paper_batch_end, paper_batches, plan_index

FleetFn = Callable[[], tuple[int, int]]
"""Returns (robots holding a lease, robots ever registered): what re-cutting batches needs."""


@dataclass(frozen=True)
class StepCounts:
    """How far the build is: step and block counts, batches, time since the first claim.

    ``current_batch`` is 0-based (under dag rules: the lowest batch with unfinished steps);
    ``in_progress`` counts claimed steps, orphans included.
    """

    total: int
    done: int
    in_progress: int
    placed: int
    removed: int
    reclaimed: int
    current_batch: int
    batches_total: int
    elapsed_seconds: float


class Build:
    """Step states of ``plan`` executed under ``rules``, batched for ``robots`` robots.

    ``clock`` dates the first claim and the end; ``fleet`` tells the live fleet when a paper
    batch opens. The caller checks step ids (:meth:`has_step`) and robots; the methods trust
    them.
    """

    def __init__(self, plan: Plan, robots: int, rules: str, clock: Callable[[], float],
                 fleet: FleetFn) -> None:
        self._plan = plan
        self._plan_id = plan_id(plan)
        self._rules = rules
        self._clock = clock
        self._fleet = fleet
        n = len(plan.steps)
        self._index = plan_index(plan)
        self._planned_robots = robots
        self._cut_robots = robots
        self._revision = 0
        self._batches = [list(b) for b in paper_batches(plan, robots, self._index)]
        self._batch_of = [0] * n
        for b, ids in enumerate(self._batches):
            for sid in ids:
                self._batch_of[sid] = b
        self._batch_left = [len(b) for b in self._batches]
        self._current_batch = 0
        self._state = [StepState.PENDING] * n
        self._owner: dict[int, str] = {}
        self._orphaned_since: dict[int, float] = {}
        preds = dag_predecessors(plan)
        self._preds_left = [len(p) for p in preds]
        self._succs: list[list[int]] = [[] for _ in plan.steps]
        for sid, ps in enumerate(preds):
            for p in ps:
                self._succs[p].append(sid)
        self._ready = [sid for sid, left in enumerate(self._preds_left)
                       if left == 0 and self._batch_open(sid)]
        heapq.heapify(self._ready)
        self._done = 0
        self._placed = 0
        self._removed = 0
        self._reclaimed = 0
        self._done_height: dict[Cell, int] = {}
        self._started: Optional[float] = None
        self._finished: Optional[float] = None

    # -- what the build is ---------------------------------------------------------------

    @property
    def plan_id(self) -> str:
        """Content hash of the plan (:func:`~termes_ros.planning.plan.plan_id`)."""
        return self._plan_id

    @property
    def rules(self) -> str:
        """The rules in force (``paper`` or ``dag``)."""
        return self._rules

    @property
    def plan(self) -> Plan:
        """The plan being built."""
        return self._plan

    @property
    def planned_robots(self) -> int:
        """The robot count the batches were first cut for."""
        return self._planned_robots

    @property
    def steps_total(self) -> int:
        """Number of steps in the plan."""
        return len(self._plan.steps)

    @property
    def finished(self) -> bool:
        """True when every step is done."""
        return self._done == self.steps_total

    @property
    def has_ready(self) -> bool:
        """True when a claim would get a step now."""
        return self._first_free() is not None

    def has_step(self, sid: int) -> bool:
        """Whether ``sid`` is a step id of the plan."""
        return 0 <= sid < self.steps_total

    def step(self, sid: int) -> Step:
        """The plan's step ``sid``."""
        return self._plan.steps[sid]

    def state(self, sid: int) -> StepState:
        """Where step ``sid`` stands."""
        return self._state[sid]

    def owner(self, sid: int) -> Optional[str]:
        """The robot holding step ``sid`` (None when pending, done or orphaned)."""
        return self._owner.get(sid)

    def is_orphan(self, sid: int) -> bool:
        """Whether step ``sid`` lost its robot and awaits reconciliation."""
        return sid in self._orphaned_since

    @property
    def batches(self) -> list[list[int]]:
        """The batches in force (lists of step ids, numbered from 0), a copy. O(steps)."""
        return [list(ids) for ids in self._batches]

    @property
    def cut(self) -> tuple[int, int]:
        """(revision, robots) of the batches in force: the revision is 0 for the cut the
        build started with and one more on every re-cut; robots is what the batches from the
        current one on were cut for."""
        return self._revision, self._cut_robots

    def batch_of(self, sid: int) -> int:
        """The (0-based) batch step ``sid`` belongs to in the current cut."""
        return self._batch_of[sid]

    def height_after_done(self, cell: Cell) -> int:
        """The height the done steps give ``cell`` (what the world shows without a step in
        flight on it)."""
        return self._done_height.get(cell, 0)

    def wait_reason(self) -> str:
        """Why nothing is ready now, for the robot told to wait."""
        if self._rules == PAPER:
            return f'batch {self._current_batch} is being finished by other robots'
        return 'dag rules: nothing is claimed'

    def counts(self) -> StepCounts:
        """The build's figures now (see :class:`StepCounts`)."""
        end = self._finished if self._finished is not None else self._clock()
        elapsed = end - self._started if self._started is not None else 0.0
        return StepCounts(self.steps_total, self._done,
                          len(self._owner) + len(self._orphaned_since), self._placed,
                          self._removed, self._reclaimed, self._current_batch,
                          len(self._batches), elapsed)

    # -- claims --------------------------------------------------------------------------

    def begin(self) -> None:
        """The robots start working (the first claim, or the first schedule revision): the
        build's clock starts, unless it already runs."""
        if self._started is None:
            self._started = self._clock()

    def claim(self, robot_id: str) -> Optional[int]:
        """Hand the lowest ready step that may start now (:meth:`_first_free`) to
        ``robot_id``; its id, or None when there is none."""
        sid = self._first_free()
        if sid is None:
            return None
        self._ready.remove(sid)
        heapq.heapify(self._ready)
        self._state[sid] = StepState.CLAIMED
        self._owner[sid] = robot_id
        self.begin()
        return sid

    def restore_claim(self, sid: int, since: float) -> None:
        """A claim recorded before a restart: the step becomes an orphan dated ``since``.

        Ignored unless the step is ready now (an id from a journal is not trusted blindly).
        """
        if not self.has_step(sid) or sid not in self._ready:
            return
        self._ready.remove(sid)
        heapq.heapify(self._ready)
        self._state[sid] = StepState.CLAIMED
        self._orphaned_since[sid] = since

    def orphan(self, sid: int, since: float) -> None:
        """Step ``sid`` lost its robot at ``since``; nothing happens unless it is claimed."""
        if self._state[sid] == StepState.CLAIMED:
            self._owner.pop(sid, None)
            self._orphaned_since[sid] = since

    def orphans_due(self, as_of: float) -> list[int]:
        """Orphans dated ``as_of`` or earlier, by step id: the ones heights from ``as_of`` can
        reconcile."""
        return [sid for sid, since in sorted(self._orphaned_since.items()) if since <= as_of]

    def reconcile(self, sid: int, heights: list[list[int]]) -> StepState:
        """Settle orphan ``sid`` by the world's ``heights``: done if its block moved, else
        pending again. Returns the step's new state."""
        step = self._plan.steps[sid]
        r, c = step.cell
        return self.settle(sid, heights[r][c] == self.height_after_done(step.cell) + step.delta)

    def settle(self, sid: int, moved: bool) -> StepState:
        """Settle orphan ``sid`` by what the world knows: done if its block ``moved``, else
        pending again. Returns the step's new state."""
        self._reclaimed += 1
        if moved:
            self.mark_done(sid)
        else:
            self.release(sid)
        return self._state[sid]

    # -- outcomes ------------------------------------------------------------------------

    def release(self, sid: int) -> None:
        """Step ``sid`` failed or was not executed: pending again, ready at once."""
        self._state[sid] = StepState.PENDING
        self._owner.pop(sid, None)
        self._orphaned_since.pop(sid, None)
        heapq.heappush(self._ready, sid)

    def mark_done(self, sid: int) -> None:
        """Step ``sid`` is done: count it, free its successors, pass a finished batch."""
        step = self._plan.steps[sid]
        was = self._state[sid]
        self._state[sid] = StepState.DONE
        self._owner.pop(sid, None)
        self._orphaned_since.pop(sid, None)
        self._done += 1
        if step.op == ADD:
            self._placed += 1
        else:
            self._removed += 1
        self._done_height[step.cell] = self.height_after_done(step.cell) + step.delta
        if was == StepState.PENDING and sid in self._ready:
            self._ready.remove(sid)
            heapq.heapify(self._ready)
        self._batch_left[self._batch_of[sid]] -= 1
        for nxt in self._succs[sid]:
            self._preds_left[nxt] -= 1
            if (self._preds_left[nxt] == 0 and self._state[nxt] == StepState.PENDING
                    and self._batch_open(nxt)):
                heapq.heappush(self._ready, nxt)
        self._advance_batch()
        if self.finished:
            self._finished = self._clock()

    def _first_free(self) -> Optional[int]:
        """The lowest ready step the rules let start now (none under dag rules). O(1)."""
        if self._rules != PAPER:
            return None
        return self._ready[0] if self._ready else None

    # -- batches -------------------------------------------------------------------------

    def _batch_open(self, sid: int) -> bool:
        """Whether the rules let the step's batch run now (always under dag rules: the step
        counts as ready, though nobody claims it)."""
        return self._rules == DAG or self._batch_of[sid] == self._current_batch

    def _advance_batch(self) -> None:
        """Move the current batch past every finished one (the barrier of the paper rules).

        Under paper rules the next batch's pending steps with no unfinished predecessor become
        ready; steps restored from the journal may lie in later batches, so several batches may
        be passed at once. Under dag rules the current batch is only the lowest unfinished one,
        shown to people.
        """
        moved = False
        while (self._batch_left[self._current_batch] == 0
               and self._current_batch + 1 < len(self._batches)):
            self._current_batch += 1
            moved = True
            self._recut()
        if moved and self._rules == PAPER:
            self._ready = [i for i in self._batches[self._current_batch]
                           if self._state[i] == StepState.PENDING and self._preds_left[i] == 0]
            heapq.heapify(self._ready)

    def _recut(self) -> None:
        """Cut the batches from the one just opened on for the live fleet, if its size changed.

        Paper rules only, and only once as many robots registered as the plan was cut for (a
        team still coming up keeps the planner's batches). The live fleet is the robots holding
        a lease; batches are runs of consecutive steps, so only the boundaries after the opened
        batch's first step move. O(steps left * robots^2), and only on a change.
        """
        robots, registered = self._fleet()
        if (self._rules != PAPER or registered < self._planned_robots or robots < 1
                or robots == self._cut_robots):
            return
        first = self._current_batch
        start, rest = self._batches[first][0], []
        while start < self.steps_total:
            end = paper_batch_end(self._index, start, robots)
            rest.append(list(range(start, end)))
            start = end
        self._batches[first:] = rest
        self._batch_left[first:] = [sum(self._state[i] != StepState.DONE for i in ids)
                                    for ids in rest]
        for b, ids in enumerate(rest, start=first):
            for sid in ids:
                self._batch_of[sid] = b
        self._cut_robots = robots
        self._revision += 1
