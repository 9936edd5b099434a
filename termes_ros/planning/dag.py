"""DAG rules: the dependencies physics needs, and a physics-aware, collision-free list schedule.

Dependencies. Step ``i`` *reads* the cells of its path (it walks on them, and its action depends
on the height of the last one) and *writes* its target. Two steps conflict when one writes a cell
the other reads or writes; :func:`dag_predecessors` lists, for every step, the earlier steps it
conflicts with (per cell only the last writer and the readers since it, so the lists stay short
while their transitive closure is every conflicting pair). A step may *start* only once all its
predecessors have started; the wave barrier of the paper rules is gone.

Timing. Conflicting steps may still overlap in time when the heights make it legal: the
scheduler keeps the timeline of everything it has placed (every block operation at its time unit,
every robot's cell at every time, every edge crossing) and places step ``i`` at time ``t`` only if

- its rigid trajectory (:mod:`termes_ros.planning.timing`, no waiting inside a step) has no
  vertex or swap conflict with the robots already placed, it is never on a cell in the time unit
  another robot changes that cell, and nobody stands on its target when it changes it;
- each of its moves and its block operation is legal by the heights the timeline gives for that
  time unit (the simulator's own :func:`move_error` / :func:`action_error` decide);
- its block operation breaks none of the actions already placed after it that involve its
  target.

These checks do not depend on the order in which steps are placed, so a step may be slotted in
before steps placed earlier (backfilling). With ``collisions=False`` the first group is skipped:
robots are ghosts to each other, as in the paper.

List scheduling. Steps are placed one by one, always the ready step (all predecessors placed) of
highest priority: its *bottom level* (the longest chain of durations from it to the end of the
conflict DAG: critical-path priority), or its plan order; :func:`dag_schedule` keeps the better
of the two. Each step goes at the earliest time, from the latest start of
its predecessors on, at which a robot is free and the checks pass. Such a time always exists:
once everything placed is done, the cells the step uses hold exactly their sequential heights
(every step that writes them earlier in the plan is placed, none later is), so it is legal then.

Speeds. With robots of known, uneven speeds (``ticks`` per action per robot, the tick rules of
:mod:`termes_ros.planning.timing`) every step is tried with its trajectory stretched to each pace
present, and goes to the robot that finishes it first.
"""

from __future__ import annotations

from collections import Counter
import bisect
import heapq
from typing import Mapping, Sequence

from termes_ros.planning.plan import Cell, Plan, Step
from termes_ros.planning.simulate import GROUND, action_error, move_error
from termes_ros.planning.timing import (
    BLOCK, MOVE, RESERVOIR, Action, Heights, Timed, actions, duration, makespan, occupancy)


def dag_predecessors(plan: Plan) -> list[list[int]]:
    """For every step, the earlier steps it must wait for (sorted ids): its
    :func:`block_predecessors` and the steps that walked over its target since that cell was
    last written. O(total path length)."""
    readers: dict = {}
    preds: list[list[int]] = []
    for i, (step, writers) in enumerate(zip(plan.steps, block_predecessors(plan))):
        for cell in step.path:
            readers.setdefault(cell, []).append(i)
        mine = set(writers).union(readers.pop(step.cell, ()))
        mine.discard(i)
        preds.append(sorted(mine))
    return preds


def block_predecessors(plan: Plan) -> list[list[int]]:
    """For every step, the earlier steps whose block operation must come before its own (sorted
    ids): the last step to write each cell of its path and its target. Its other predecessors
    (:func:`dag_predecessors`) only walk over the cell it writes, and need only have passed it
    by then; their own block operation may come later. O(total path length)."""
    last_writer: dict = {}
    preds: list[list[int]] = []
    for i, step in enumerate(plan.steps):
        preds.append(sorted({last_writer[c] for c in (*step.path, step.cell)
                             if c in last_writer}))
        last_writer[step.cell] = i
    return preds


def bottom_levels(plan: Plan, preds: list[list[int]]) -> list[int]:
    """Longest chain of step durations from each step to a sink, the step included. O(V + E)."""
    level = [duration(s) for s in plan.steps]
    for i in range(len(plan.steps) - 1, -1, -1):
        for p in preds[i]:
            level[p] = max(level[p], duration(plan.steps[p]) + level[i])
    return level


def lower_bound(plan: Plan, robots: int) -> dict[str, int]:
    """Lower bounds on the makespan of any schedule the DAG rules can produce, in time units.

    ``work``: total duration over ``robots`` robots (rounded up); ``entry``: every step with a
    path puts a robot on its entry cell at two distinct times (in and out), one robot at a time,
    so the busiest entry cell needs twice its number of trips; ``longest``: the longest step.
    ``bound`` is their maximum. The critical path of the conflict DAG is *not* a bound here,
    because conflicting steps may overlap when physics allows (it is ``critical_path`` in the
    result, for comparison). O(V + E).
    """
    durations = [duration(s) for s in plan.steps]
    work = -(-sum(durations) // robots)
    trips = Counter(s.path[0] for s in plan.steps if s.path)
    entry = 2 * max(trips.values(), default=0)
    longest = max(durations, default=0)
    critical = max(bottom_levels(plan, dag_predecessors(plan)), default=0)
    return {'work': work, 'entry': entry, 'longest': longest,
            'bound': max(work, entry, longest), 'critical_path': critical}


class _HeightsAt:
    """The scheduled heights at the start of one time unit, shaped like a heights array.

    Lets the scheduler ask :func:`~termes_ros.planning.simulate.move_error` and
    :func:`~termes_ros.planning.simulate.action_error` about a future moment.
    """

    def __init__(self, timeline: '_Timeline', slot: int) -> None:
        self.timeline = timeline
        self.slot = slot
        self.shape = timeline.shape

    def __getitem__(self, cell: Cell) -> int:
        return self.timeline.height(cell, self.slot)


CHUNK = 1024
"""Time units per chunk of a :class:`_Masks` mask, and per window of start times."""
_FULL = (1 << CHUNK) - 1


class _Masks:
    """Bit masks over time (bit ``t``: time ``t``), one per key, stored in chunks of
    :data:`CHUNK` bits.

    One int per key would grow with the makespan, and each booking would copy it: O(makespan)
    per cell a step visits. Chunks make a booking O(its length) and a window read O(1) chunks.
    """

    def __init__(self) -> None:
        self.chunks: dict[object, dict[int, int]] = {}

    def add(self, key: object, at: int, bits: int) -> None:
        """Set bit ``at + k`` of ``key``'s mask for every set bit ``k`` of ``bits``."""
        q, r = divmod(at, CHUNK)
        bits <<= r
        chunks = self.chunks.setdefault(key, {})
        while bits:
            chunks[q] = chunks.get(q, 0) | (bits & _FULL)
            bits >>= CHUNK
            q += 1

    def window(self, key: object, at: int) -> int:
        """Bits ``at .. at + CHUNK - 1`` of ``key``'s mask as bits ``0 .. CHUNK - 1``."""
        chunks = self.chunks.get(key)
        if chunks is None:
            return 0
        q, r = divmod(at, CHUNK)
        bits = chunks.get(q, 0) >> r
        if r:
            bits |= (chunks.get(q + 1, 0) << (CHUNK - r)) & _FULL
        return bits

    def spread(self, key: object, at: int, run: int) -> int:
        """Bit ``j`` (``0 .. CHUNK - 1``) set when any of bits ``at + j .. at + j + run - 1`` of
        ``key``'s mask is: :meth:`window` for a run of ``run`` consecutive offsets in one read
        (``run`` at most :data:`CHUNK`)."""
        if run == 1:
            return self.window(key, at)
        chunks = self.chunks.get(key)
        if chunks is None:
            return 0
        q, r = divmod(at, CHUNK)
        bits = (chunks.get(q, 0) | chunks.get(q + 1, 0) << CHUNK
                | chunks.get(q + 2, 0) << 2 * CHUNK) >> r
        cover = 1
        while cover < run:  # after this, bit j holds the OR of bits j .. j + cover - 1
            shift = min(cover, run - cover)
            bits |= bits >> shift
            cover += shift
        return bits & _FULL


def _runs(where: list[tuple[int, Cell]]) -> list[tuple[int, int, Cell]]:
    """``where`` as runs ``(first offset, length, cell)`` of consecutive offsets on one cell."""
    open_runs: dict[Cell, list[int]] = {}
    runs: list[list] = []
    for k, cell in where:
        run = open_runs.get(cell)
        if run is not None and run[0] + run[1] == k:
            run[1] += 1
        else:
            run = open_runs[cell] = [k, 1, cell]
            runs.append(run)
    return [(k, n, cell) for k, n, cell in runs]


class _Timeline:
    """Everything scheduled so far: block operations per cell, robot positions, edge crossings.

    Positions, block operations and crossings are bit masks over time per cell or directed
    edge (:class:`_Masks`), so :meth:`conflicts` finds every start time in a window at which a
    step would collide in one pass over its trajectory, O(L) window reads, instead of one try
    per start. Per cell, the slots of its block operations are kept sorted with the height
    after each, so a height is one binary search.
    """

    def __init__(self, plan: Plan, collisions: bool, start: Heights | None = None) -> None:
        self.plan = plan
        self.collisions = collisions
        self.shape = plan.shape
        self.entries = set(plan.entries)
        # per cell, the sorted slots of its block operations and its height after each
        self.writes: dict[Cell, tuple[list[int], list[int]]] = {}
        for r, row in enumerate(() if start is None else start):
            for c, h in enumerate(row):
                if h:  # a height from before time 0: a write at slot -1
                    self.writes[(r, c)] = ([-1], [int(h)])
        self.written = _Masks()  # bit t: a block operation on the cell during t
        self.occupied = _Masks()  # bit t: a robot on the cell at time t (target cells only)
        self.blocked = _Masks()  # bit t: nobody else may stand on the cell at t
        self.crossings = _Masks()  # bit t: a robot moves src -> dst during t (key: the edge)
        self.targets = {step.cell for step in plan.steps}
        self.flat: dict[tuple, bool] = {}  # per move, whether it is legal between two 0 cells
        # per target cell, the placed actions on or from it, sorted: what its changes may break
        self.touches: dict[Cell, list[tuple[int, int, Action]]] = {}

    def height(self, cell: Cell, slot: int) -> int:
        """Height of ``cell`` at the start of ``slot``. O(log block operations on the cell)."""
        writes = self.writes.get(cell)
        if writes is None:
            return 0
        k = bisect.bisect_left(writes[0], slot)
        return writes[1][k - 1] if k else 0

    def legal(self, step_id: int, act: Action, slot: int) -> bool:
        """Whether one action of a step is legal at ``slot`` by the scheduled heights."""
        if act.kind == MOVE:
            writes = self.writes
            if act.src in writes or act.dst in writes:
                return move_error(_HeightsAt(self, slot), act.src, act.dst, self.entries) is None
            # both ends at height 0 whatever the slot: the answer is the move's own
            edge = (act.src, act.dst)
            flat = self.flat.get(edge)
            if flat is None:
                flat = self.flat[edge] = move_error(_HeightsAt(self, slot), act.src, act.dst,
                                                    self.entries) is None
            return flat
        if act.kind == BLOCK:
            op = self.plan.steps[step_id].op
            return action_error(_HeightsAt(self, slot), op, act.src, act.dst,
                                self.entries) is None
        return True

    def conflicts(self, where: list[tuple[int, Cell]], acts: list[Action], t0: int,
                  ticks: int = 1) -> int:
        """The start times ``t0 .. t0 + CHUNK - 1`` at which a step cannot go whatever the
        heights, as a bit mask (bit ``j``: start ``t0 + j``): a second block operation on its
        target at once and, with collisions, a vertex or swap conflict, a robot on a cell
        while it changes, or anybody on the target while its block operation changes it.
        ``ticks``: per action of the robot (on the grid a swap of moves of more than one tick is
        also a vertex conflict, so only a move to or from the ground, which holds any number of
        robots, checks every tick of its crossing). O(L) window reads, one per run of ticks on a
        cell (:meth:`_Masks.spread`).
        """
        block = next(a for a in acts if a.kind == BLOCK)
        target, slot = block.dst, t0 + block.offset
        bad = self.written.spread(target, slot, ticks)
        if self.collisions:
            blocked, crossings, occupied = self.blocked, self.crossings, self.occupied
            if ticks == 1:  # runs are short: one read per position is cheaper
                for k, cell in where:
                    bad |= blocked.window(cell, t0 + k)
            else:
                for k, run, cell in _runs(where):
                    bad |= blocked.spread(cell, t0 + k, run)
            for act in acts:
                if act.kind != MOVE:
                    continue
                if ticks > 1 and (act.src is GROUND or act.dst is GROUND):
                    bad |= crossings.spread((act.dst, act.src), t0 + act.offset, ticks)
                else:
                    bad |= crossings.window((act.dst, act.src), t0 + act.offset)
            bad |= occupied.spread(target, slot, ticks + 1)
        return bad

    def fits(self, i: int, start: int, acts: list[Action], ticks: int = 1) -> bool:
        """Whether step ``i``'s actions are legal by the heights if it starts at ``start``, and
        its block operation (its cell changing in its last tick) breaks no already scheduled
        action (:meth:`conflicts` did the rest).
        """
        block = next(a for a in acts if a.kind == BLOCK)
        step = self.plan.steps[i]
        slot = start + block.offset + ticks - 1
        target = block.dst
        self._write(target, slot, step.delta)
        ok = (all(self.legal(i, a, start + a.offset) for a in acts)
              and all(self.legal(j, a, s) for s, j, a in self._touches_after(target, slot)))
        self._write(target, slot, step.delta, undo=True)
        return ok

    def _touches_after(self, cell: Cell, slot: int) -> list[tuple[int, int, Action]]:
        """The placed actions on or from ``cell`` after ``slot`` (kept sorted by slot)."""
        touches = self.touches.get(cell, [])
        return touches[bisect.bisect_right(touches, (slot, len(self.plan.steps))):]

    def _write(self, cell: Cell, slot: int, delta: int, undo: bool = False) -> None:
        """Record a block operation of ``delta`` on ``cell`` at ``slot`` (every later height
        moves by ``delta``), or with ``undo`` take that record back. O(block operations on the
        cell)."""
        slots, heights = self.writes.setdefault(cell, ([], []))
        k = bisect.bisect_left(slots, slot)
        if undo:
            del slots[k], heights[k]
            delta = -delta
        else:
            slots.insert(k, slot)
            heights.insert(k, heights[k - 1] if k else 0)
        for j in range(k, len(heights)):
            heights[j] += delta

    def book(self, i: int, start: int, where: list, acts: list[Action], ticks: int = 1) -> None:
        """Record step ``i`` started at ``start``, ``ticks`` per action (after :meth:`fits` said
        yes)."""
        occupied, blocked = self.occupied, self.blocked
        visits: dict[Cell, int] = {}
        for k, cell in where:
            visits[cell] = visits.get(cell, 0) | 1 << k
        for cell, bits in visits.items():
            if cell in self.targets:  # only a block operation's target reads it
                occupied.add(cell, start, bits)
            blocked.add(cell, start, bits)
        for act in acts:
            slot = start + act.offset
            if act.kind == RESERVOIR:
                continue
            if act.kind == MOVE:
                self.crossings.add((act.src, act.dst), slot, (1 << ticks) - 1)
            else:
                self._write(act.dst, slot + ticks - 1, self.plan.steps[i].delta)
                self.written.add(act.dst, slot, (1 << ticks) - 1)
                blocked.add(act.dst, slot, (1 << ticks + 1) - 1)
            for cell in (act.src, act.dst):
                if cell in self.targets:
                    bisect.insort(self.touches.setdefault(cell, []), (slot, i, act))


def _on_grid(step: Step, ticks: int = 1) -> list[tuple[int, Cell]]:
    """The step's ``(offset, cell)`` positions on the grid, ``ticks`` per action."""
    return occupancy(step, ticks)


def _first_clear(mask: int, j: int) -> int:
    """The lowest clear bit of ``mask`` at ``j`` or above."""
    free = ~(mask >> j)
    return j + (free & -free).bit_length() - 1


def _free_robot(busy: list[list[tuple[int, int]]], start: int, end: int,
                robots: Sequence[int] | None = None) -> tuple[int | None, int]:
    """A robot (of ``robots``, default all) with nothing to do during ``[start, end)``, and
    ``start``; if there is none, None and the soonest later start at which one may be.
    O(robots log steps).

    For each robot the first busy span that meets ``[start, end)`` still meets the window
    shifted by less than the time to its end, so no start before the soonest of those ends can
    find a robot free: the caller may skip to it.
    """
    soonest = None
    for robot, spans in (enumerate(busy) if robots is None
                         else ((r, busy[r]) for r in robots)):
        k = bisect.bisect_left(spans, (start, start))
        if k and spans[k - 1][1] > start:
            blocked_until = spans[k - 1][1]
        elif k < len(spans) and spans[k][0] < end:
            blocked_until = spans[k][1]
        else:
            return robot, start
        soonest = blocked_until if soonest is None else min(soonest, blocked_until)
    return None, soonest  # type: ignore[return-value]


Trajectory = tuple[list[Action], list[tuple[int, Cell]], int]
"""A step's actions, its positions on the grid (:func:`_on_grid`) and its duration."""


def step_trajectories(plan: Plan, ticks: int = 1) -> list[Trajectory]:
    """Every step's :data:`Trajectory` at ``ticks`` per action, by step id. O(total path length
    times ticks)."""
    return [(actions(s, ticks), _on_grid(s, ticks), duration(s, ticks)) for s in plan.steps]


def _earliest(timeline: _Timeline, i: int, trajectory: Trajectory, ticks: int, base: int,
              busy: list[list[tuple[int, int]]], robots: Sequence[int] | None, horizon: int,
              finish_before: int | None) -> tuple[int, int] | None:
    """The earliest start from ``base`` on at which one of ``robots`` is free and the timeline
    accepts step ``i`` with ``trajectory``, and that robot; None if it cannot finish before
    ``finish_before``."""
    acts, where, length = trajectory
    t = base
    bad = timeline.conflicts(where, acts, base, ticks)  # starts base .. base + CHUNK - 1
    while True:
        j = _first_clear(bad, t - base)
        if j >= CHUNK:  # no start left in this window: read the next one
            t = base = base + j
            bad = timeline.conflicts(where, acts, base, ticks)
            continue
        t = base + j
        if finish_before is not None and t + length >= finish_before:
            return None
        robot, free_at = _free_robot(busy, t, t + length, robots)
        if robot is not None and timeline.fits(i, t, acts, ticks):
            return t, robot
        if t > horizon:
            raise RuntimeError(f'step {i} fits nowhere up to time {t}')
        t = t + 1 if robot is not None else free_at


def list_schedule(plan: Plan, robots: int, preds: list[list[int]] | None = None,
                  collisions: bool = True, priority: list[int] | None = None,
                  trajectories: Mapping[int, list[Trajectory]] | None = None,
                  start: Heights | None = None,
                  ticks: Sequence[int] | None = None) -> list[Timed]:
    """Schedule the plan on ``robots`` robots under the DAG rules (module docstring).

    Returns one :class:`Timed` per step, indexed by step id. Steps are placed one at a time in
    list order (the ready step of highest ``priority`` first, default its bottom level; ties in
    plan order), each at the earliest time from
    its predecessors' latest start on at which a robot is free and the timeline accepts it.
    Per step and window of :data:`CHUNK` starts, one pass of O(L) window reads over a path of
    L cells rules out every start that collides (:meth:`_Timeline.conflicts`); each remaining
    try costs O(L log W) physics checks for W block operations per cell. With
    ``collisions=False`` robots are ghosts to each other (the paper's model): only the heights
    are checked. ``trajectories``: the plan's :func:`step_trajectories` by ticks per action,
    if known. ``start``: the heights at time 0 (default all 0), for the rest of a build begun
    earlier. ``ticks``: each robot's ticks per action (:func:`~termes_ros.planning.timing.
    action_ticks`; times are then ticks): a step goes to the robot that finishes it first,
    found per group of robots of one pace, fastest first (a slower group is searched only up
    to the best finish so far), so the cost grows with the number of paces and the ticks.
    """
    n = len(plan.steps)
    if preds is None:
        preds = dag_predecessors(plan)
    level = bottom_levels(plan, preds) if priority is None else priority
    succs: list[list[int]] = [[] for _ in range(n)]
    waiting = [len(p) for p in preds]
    for i, ps in enumerate(preds):
        for p in ps:
            succs[p].append(i)
    ready = [(-level[i], i) for i in range(n) if not waiting[i]]
    heapq.heapify(ready)
    paces: list[tuple[int, Sequence[int] | None]] = [(1, None)]
    if ticks is not None:
        paces = [(d, [r for r in range(robots) if ticks[r] == d]) for d in sorted(set(ticks))]
    if trajectories is None:
        trajectories = {}
    trajectories = {d: trajectories.get(d) or step_trajectories(plan, d) for d, _ in paces}
    timeline = _Timeline(plan, collisions, start)
    busy: list[list[tuple[int, int]]] = [[] for _ in range(robots)]
    out: list[Timed | None] = [None] * n
    horizon = 0
    while ready:
        i = heapq.heappop(ready)[1]
        base = max((out[p].start for p in preds[i]), default=0)
        best: tuple[int, int, int, int] | None = None  # finish, start, robot, ticks
        for d, members in paces:
            if best is not None and base + trajectories[d][i][2] >= best[0]:
                continue  # this pace cannot finish first
            found = _earliest(timeline, i, trajectories[d][i], d, base, busy, members, horizon,
                              None if best is None else best[0])
            if found is not None:
                best = (found[0] + trajectories[d][i][2], found[0], found[1], d)
        assert best is not None  # the first pace has no finish to beat
        finish, t, robot, d = best
        acts, where, length = trajectories[d][i]
        timeline.book(i, t, where, acts, d)
        bisect.insort(busy[robot], (t, finish))
        out[i] = Timed(i, robot, t)
        horizon = max(horizon, finish)
        for s in succs[i]:
            waiting[s] -= 1
            if not waiting[s]:
                heapq.heappush(ready, (-level[s], s))
    return out  # type: ignore[return-value]


def dag_schedule(plan: Plan, robots: int, collisions: bool = True,
                 start: Heights | None = None,
                 ticks: Sequence[int] | None = None) -> list[Timed]:
    """The shorter of two list schedules: critical-path priority, and plan order (from the
    heights ``start``, default all 0; ``ticks``: each robot's ticks per action, see
    :func:`list_schedule`).

    Neither priority wins everywhere (list scheduling has anomalies); trying both costs twice
    the time and gains a few percent on the building models.
    """
    preds = dag_predecessors(plan)
    paces = {1} if ticks is None else set(ticks)
    trajectories = {d: step_trajectories(plan, d) for d in paces}
    plan_order = [-i for i in range(len(plan.steps))]
    options = [list_schedule(plan, robots, preds, collisions, priority, trajectories, start,
                             ticks)
               for priority in (None, plan_order)]
    return min(options, key=lambda timed: makespan(plan, timed, ticks))
