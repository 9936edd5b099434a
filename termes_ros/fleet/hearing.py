"""Whether a node hears a peer that it sees in the graph (ROS-free).

A node can see a peer's publisher (DDS discovery matched it) and yet receive none of its
messages: what a coordinator started right after a SIGKILL and a refused torn journal showed in
three of 120 chaos runs (docs/faults.md), every process idle. A peer that publishes
periodically, seen all along and not heard from for ``deaf_seconds``, means this node is deaf or
the peer hung; either way this node cannot go on as it is, and a fresh process (its supervisor
starts it again) is the way out that a deaf transport leaves.
"""

from __future__ import annotations

from typing import Optional

DEAF_EXIT = 3
"""Exit code of a node that saw a peer it could not hear; its supervisor starts it again."""


class Hearing:
    """Silence of one periodic peer, while it is seen. Each call is O(1).

    ``deaf_seconds`` (> 0): how long the peer may be seen and not heard. Time only counts while
    this node runs: a gap between two :meth:`observe` calls longer than ``max_gap`` (this node
    was stopped or starved of CPU, so it could not have heard anything) starts the count again.
    """

    def __init__(self, deaf_seconds: float, max_gap: float) -> None:
        self.deaf_seconds = deaf_seconds
        self.max_gap = max_gap
        self._since: Optional[float] = None
        """Since when the peer has been seen and not heard (None: not seen)."""
        self._last_observed: Optional[float] = None

    def heard(self, now: float) -> None:
        """A message of the peer arrived at ``now``."""
        if self._since is not None:
            self._since = now

    def observe(self, now: float, seen: bool) -> bool:
        """Whether the peer, ``seen`` in the graph at ``now`` or not, has been seen and not heard
        for ``deaf_seconds``."""
        if self._last_observed is not None and now - self._last_observed > self.max_gap:
            self._since = None
        self._last_observed = now
        if not seen:
            self._since = None
        elif self._since is None:
            self._since = now
        return self._since is not None and now - self._since >= self.deaf_seconds

    def silent_for(self, now: float) -> float:
        """Seconds the peer has been seen and not heard (0 when it is not seen)."""
        return 0.0 if self._since is None else now - self._since
