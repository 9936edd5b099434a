"""One robot's side of the graph execution under dag rules (ROS-free).

The coordinator publishes revisions (:mod:`termes_ros.fleet.graph_run`); each robot runs its
part of the running one: its steps' actions in order (the driver calls of
:func:`~termes_ros.fleet.driver.driver_calls`, one per time unit of the schedule), each once
every action it waits for is done, which it learns from the other robots' published counts of
completed actions (:class:`Board`). After each action another robot waits for, it publishes its
own count (and when it stops). Nobody is asked for anything when a robot has nothing to wait
for, and a wait ends on the count that releases it (a condition variable, no polling of a
central node).

A wait is *void* when its action will never happen: the robot that owes it is gone (the
draining revision names it) or stopped short of it. A robot whose next action meets a void wait
stops following the graph and goes home: it walks by the world's current heights to an entry
cell, avoiding the cells other robots stand on (:func:`home_route`), leaves the grid and returns
any block it carries. It never moves a block on a void wait, so a step's block moves only after
every earlier action on its cells, and the done steps stay closed under the plan's dependencies
(what rescheduling needs, :mod:`termes_ros.planning.reschedule`). When a newer revision
appears, the robot finishes the step it is in and stops at the reservoir.

Zero-time robots run a step as one world request when every wait of the step is already
released (the same cells are then free of other robots, so the world's whole-step check and the
graph agree).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import threading
import time
from typing import Callable, Optional

import numpy as np

from termes_ros.fleet.driver import DROP, driver_calls, LEAVE, MOVE, NO_ANSWER, RobotDriver
from termes_ros.fleet.graph_run import Phase, Revision
from termes_ros.fleet.world import Outcome
from termes_ros.planning.plan import Cell, Plan
from termes_ros.planning.simulate import GROUND, move_error

COLLISION = 'collision:'
"""How the world's reason for refusing an action that met another robot begins."""
RETRY_SECONDS = 0.2
"""Pause before trying again an action refused because another robot was in the way."""
RETRIES = 50
"""Tries of an action refused because another robot was in the way, before giving up."""
HOME_SECONDS = 30.0
"""Longest time a robot tries to get home before it gives up (mode failed)."""
REVISIONS_KEPT = 4
"""Revisions whose counts a board keeps per robot."""
WAIT_SAY_SECONDS = 5.0
"""After this long on one wait a robot says what it waits for (then every as long again)."""


@dataclass(frozen=True)
class WorldView:
    """What a robot needs to find its way home: the heights, the entry cells and the cells
    other robots stand on."""

    heights: np.ndarray
    entries: frozenset[Cell]
    occupied: frozenset[Cell]


@dataclass(frozen=True)
class Count:
    """A robot's published count of completed actions of one revision; ``stopped``: it will
    complete no more of them; ``stranded``: it stopped on the grid, unable to get home (its body
    must be taken off); ``world_actions``: the world's count of accepted actions after the
    robot's last one (the coordinator waits for a world state at least that fresh)."""

    robot_id: str
    epoch: str
    number: int
    done: int
    stopped: bool
    stranded: bool = False
    world_actions: int = 0


class Board:
    """What the robot has heard: the latest revision and every robot's latest count.

    Fed by the transport's callbacks (any thread); the robot's loop waits on it.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._revision: Optional[Revision] = None
        self._counts: dict[str, dict[tuple[str, int], Count]] = {}

    def heard_revision(self, revision: Revision) -> None:
        """A revision arrived."""
        with self._cond:
            self._revision = revision
            self._cond.notify_all()

    def heard_count(self, count: Count) -> None:
        """A robot's count arrived: it replaces that robot's count of the same revision; the
        counts of the :data:`REVISIONS_KEPT` revisions heard last are kept per robot, so a late
        copy of an old count, or a count of a revision that does not exist, does not hide the
        count that matters."""
        with self._cond:
            kept = self._counts.setdefault(count.robot_id, {})
            key = (count.epoch, count.number)
            kept.pop(key, None)
            kept[key] = count
            while len(kept) > REVISIONS_KEPT:
                del kept[next(iter(kept))]
            self._cond.notify_all()

    @property
    def revision(self) -> Optional[Revision]:
        """The latest revision heard (None: none yet)."""
        with self._cond:
            return self._revision

    def count(self, robot_id: str, revision: Revision) -> Optional[Count]:
        """``robot_id``'s latest count for ``revision`` (None: none heard)."""
        with self._cond:
            return self._counts.get(robot_id, {}).get((revision.epoch, revision.number))

    def wait(self, seconds: float) -> None:
        """Wait until something new is heard, at most ``seconds``."""
        with self._cond:
            self._cond.wait(seconds)


def home_route(view: WorldView, start: Cell) -> Optional[list[Cell]]:
    """The shortest walk from ``start`` to an entry cell a robot can leave the grid from, by
    the heights now, over cells no other robot stands on; the cells after ``start`` (empty:
    ``start`` is such an entry), or None when there is none. O(grid cells)."""
    heights, entries = view.heights, view.entries
    rows, cols = heights.shape
    parent: dict[Cell, Optional[Cell]] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell in entries and move_error(heights, cell, GROUND, entries) is None:
            route = []
            while cell != start:
                route.append(cell)
                cell = parent[cell]
            return route[::-1]
        r, c = cell
        for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if (0 <= nxt[0] < rows and 0 <= nxt[1] < cols and nxt not in parent
                    and nxt not in view.occupied
                    and move_error(heights, cell, nxt, entries) is None):
                parent[nxt] = cell
                queue.append(nxt)
    return None


class _Void(Exception):
    """The part ends early: the next action waits for one that will never happen, or the world
    refused an action (``block_moved``: a whole step refused after its block moved)."""

    def __init__(self, why: str, block_moved: bool = False) -> None:
        super().__init__(why)
        self.block_moved = block_moved


class Follower:
    """Runs one robot's part of a revision on its driver; see the module docstring.

    ``publish(count)`` sends the robot's count; ``world_view()`` returns the latest
    :class:`WorldView` (None: not known yet); ``track(outcome)`` records where the robot is
    (the agent's state) and returns the refusal or None; ``position()`` says where it is and
    whether it carries a block; ``stopping()`` is true when the robot must stop at once;
    ``sleep`` waits; ``on_step(step, started)`` is told when a step starts and when it ends
    (or was left after its block moved); ``on_wait(why)`` when a wait lasts long ('' once it
    ended).
    """

    def __init__(self, robot_id: str, driver: RobotDriver, board: Board,
                 publish: Callable[[Count], None],
                 world_view: Callable[[], Optional[WorldView]],
                 track: Callable[[Outcome], Optional[str]],
                 position: Callable[[], tuple[Optional[Cell], bool]],
                 stopping: Callable[[], bool],
                 sleep: Callable[[float], None] = time.sleep,
                 on_step: Callable[[int, bool], None] = lambda step, started: None,
                 on_wait: Callable[[str], None] = lambda why: None) -> None:
        self.robot_id = robot_id
        self._driver = driver
        self._board = board
        self._publish = publish
        self._world_view = world_view
        self._track = track
        self._position = position
        self._stopping = stopping
        self._sleep = sleep
        self._on_step = on_step
        self._on_wait = on_wait
        self._unanswered = False
        self.world_actions = 0

    def run(self, plan: Plan, revision: Revision) -> str:
        """Run this robot's part of ``revision`` (of ``plan``); publishes a stopped count at
        the end. Returns why it ended: 'done', 'superseded' (a newer revision came; stopped at
        the reservoir), 'home' (went home on a void wait or a refusal), 'failed' (could not
        get home) or 'stopping' (the robot is being shut down)."""
        slot = revision.robots.index(self.robot_id)
        part = revision.parts.parts[slot]
        waits: dict[int, list[tuple[str, int]]] = {}
        for action, other, index in part.waits:
            waits.setdefault(action, []).append((revision.robots[other], index))
        # the count is published when it passes an action another robot waits for (and at the
        # end): other counts release nobody
        awaited = {index for p in revision.parts.parts for _, other, index in p.waits
                   if other == slot}
        done = 0
        outcome = 'done'
        sid, block_moved = None, False
        self._count(revision, 0, False)  # heard: the coordinator stops sending it often
        try:
            for sid in part.steps:
                if self._superseded(revision):
                    outcome, sid = 'superseded', None
                    break
                step = plan.steps[sid]
                calls, block = driver_calls(step)
                self._on_step(sid, True)
                first, block_moved = done, False
                if self._driver.whole_steps and all(
                        self._released(revision, waits.get(k, ()))
                        for k in range(done, done + len(calls))):
                    block_moved = self._run_whole(step)
                    done += len(calls)
                    if not awaited.isdisjoint(range(done - len(calls), done)):
                        self._count(revision, done, False)
                else:
                    for name, kwargs in calls:
                        self._await(revision, waits.get(done, ()))
                        self._act(name, kwargs)
                        done += 1
                        block_moved = done - first > block
                        if done - 1 in awaited:
                            self._count(revision, done, False)
                self._on_step(sid, False)
                sid = None
        except _Void as void:
            if self._stopping():  # the robot is shut down where it is, not stranded
                outcome = 'stopping'
            else:
                outcome = 'home' if self.go_home() else 'failed'
            if sid is not None and (block_moved or void.block_moved):
                self._on_step(sid, False)
        self._count(revision, done, True, outcome == 'failed')
        return outcome

    # -- waits ---------------------------------------------------------------------------

    def _superseded(self, revision: Revision) -> bool:
        """Whether a newer revision, a drain or the end of the build was heard."""
        latest = self._board.revision
        return self._replaced(revision) or (latest is not None
                                            and latest.phase != Phase.RUNNING)

    def _replaced(self, revision: Revision) -> bool:
        """Whether another revision than ``revision`` was heard (a newer one, or a restarted
        coordinator's, which knows nothing of ``revision``), or the build ended or is stuck:
        every wait in ``revision`` is then void. A drain of ``revision`` is not: its members
        finish the step they are in."""
        latest = self._board.revision
        return latest is not None and (
            (latest.epoch, latest.number) != (revision.epoch, revision.number)
            or latest.phase in (Phase.FINISHED, Phase.STUCK))

    def _wait_state(self, revision: Revision, robot_id: str, index: int) -> Optional[bool]:
        """True: the action is done; False: it will never happen (void); None: not yet."""
        count = self._board.count(robot_id, revision)
        if count is not None and count.done > index:
            return True
        if count is not None and count.stopped:
            return False
        latest = self._board.revision
        if (latest is not None and (latest.epoch, latest.number) == (revision.epoch,
                                                                     revision.number)
                and robot_id in latest.gone):
            return False
        return None

    def _released(self, revision: Revision, waits) -> bool:
        return all(self._wait_state(revision, rid, index) for rid, index in waits)

    def _await(self, revision: Revision, waits) -> None:
        """Block until every wait is released; _Void when one never will be. A long wait is
        told (``on_wait``), with a hint when nothing was ever heard from that robot."""
        for rid, index in waits:
            since = say = time.monotonic()
            while True:
                state = self._wait_state(revision, rid, index)
                if state:
                    break
                if state is False:
                    raise _Void(f'{rid} will not complete its action {index}')
                if self._replaced(revision):
                    raise _Void(f'revision {revision.number} was replaced')
                if self._stopping():
                    raise _Void('stopping')
                if time.monotonic() - say >= WAIT_SAY_SECONDS:
                    say = time.monotonic()
                    hint = ('' if self._board.count(rid, revision) is not None else
                            f' (no count heard from {rid}: does this host discover it? '
                            'docs/fleet.md)')
                    self._on_wait(f'{say - since:.0f} s waiting for {rid} to complete its '
                                  f'action {index}{hint}')
                self._board.wait(0.1)
            if say != since:
                self._on_wait('')

    # -- actions -------------------------------------------------------------------------

    def _act(self, name: str, kwargs: dict) -> None:
        """One driver call; another robot in the way is waited out (the world refused the
        move with a collision), any other refusal ends the part (_Void)."""
        for _ in range(RETRIES):
            out = getattr(self._driver, name)(**kwargs)
            if out.reason == NO_ANSWER:  # where the robot is stays as last known
                raise _Void(f'refused: {NO_ANSWER}')
            self._note(out)
            error = self._track(out)
            if error is None:
                return
            if not error.startswith(COLLISION) or self._stopping():
                raise _Void(f'refused: {error}')
            self._sleep(RETRY_SECONDS)
        raise _Void(f'refused: {error}')

    def _run_whole(self, step) -> bool:
        """The step in one world request; whether its block moved (_Void on a refusal)."""
        out = self._driver.run_step(step)
        self._note(out.last)
        if out.error != NO_ANSWER:
            self._track(out.last)
        if out.error:
            raise _Void(f'refused: {out.error}', out.block_moved)
        return out.block_moved

    def _note(self, out: Outcome) -> None:
        self.world_actions = max(self.world_actions, out.world_actions)

    def _count(self, revision: Revision, done: int, stopped: bool,
               stranded: bool = False) -> None:
        self._publish(Count(self.robot_id, revision.epoch, revision.number, done, stopped,
                            stranded, self.world_actions))

    # -- the way home --------------------------------------------------------------------

    def go_home(self) -> bool:
        """Walk to the reservoir by the world's heights and return any block carried; whether
        the robot got there within :data:`HOME_SECONDS` of the world answering (while the world
        does not answer at all, a restart of it say, the robot keeps trying)."""
        self._unanswered = False
        deadline = time.monotonic() + HOME_SECONDS
        while time.monotonic() < deadline and not self._stopping():
            if self._unanswered:
                deadline, self._unanswered = time.monotonic() + HOME_SECONDS, False
            cell, carrying = self._position()
            if cell is GROUND:
                if not carrying:
                    return True
                self._try(DROP, {'cell': None, 'reservoir': True})
                continue
            view = self._world_view()
            route = None if view is None else home_route(view, cell)
            if route is None:
                self._sleep(RETRY_SECONDS)
                continue
            if all(self._try(MOVE, {'cell': nxt}) for nxt in route):
                self._try(LEAVE, {})
        return False

    def _try(self, name: str, kwargs: dict) -> bool:
        """One driver call on the way home; False (after a pause) when refused."""
        out = getattr(self._driver, name)(**kwargs)
        self._note(out)
        if out.reason == NO_ANSWER:
            self._unanswered = True
        elif self._track(out) is None:
            return True
        self._sleep(RETRY_SECONDS)
        return False
