"""Durable record of a build's progress in SQLite, so a restarted coordinator resumes.

The journal keeps the plan id being built, whether the build finished, the ids of the steps
done and the steps claimed with their robots. It runs in WAL mode with ``synchronous=FULL``: a
claim or a report acknowledged is on disk before the acknowledgement goes out, and survives a
crash of the coordinator or the machine. After a restart a claimed step still belongs to its
robot: the robot registers again and reports it, or its lease lapses and the step is reconciled
with the world.
"""

from __future__ import annotations

from pathlib import Path
import sqlite3

from termes_ros.planning.errors import TermesInputError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS build (
    key INTEGER PRIMARY KEY CHECK (key = 0),
    plan_id TEXT NOT NULL,
    steps INTEGER NOT NULL,
    finished INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS done (step_id INTEGER PRIMARY KEY);
CREATE TABLE IF NOT EXISTS claimed (step_id INTEGER PRIMARY KEY, robot_id TEXT NOT NULL);
"""


class Journal:
    """SQLite journal at ``path`` (created if missing); one build at a time."""

    def __init__(self, path: str | Path) -> None:
        try:
            self._db = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
            self._db.execute('PRAGMA journal_mode=WAL')
            self._db.execute('PRAGMA synchronous=FULL')
            self._db.executescript(_SCHEMA)
        except sqlite3.Error as exc:
            raise TermesInputError(f'cannot open journal {path}: {exc}') from None

    def plan_id(self) -> str:
        """Plan id of the journaled build ('' when none)."""
        row = self._db.execute('SELECT plan_id FROM build WHERE key = 0').fetchone()
        return row[0] if row else ''

    def finished(self) -> bool:
        """True when the journaled build finished (or there is none)."""
        row = self._db.execute('SELECT finished FROM build WHERE key = 0').fetchone()
        return bool(row[0]) if row else True

    def done_steps(self) -> set[int]:
        """Ids of the steps recorded done."""
        return {r[0] for r in self._db.execute('SELECT step_id FROM done')}

    def claimed_steps(self) -> dict[int, str]:
        """Step id -> robot id of the steps recorded claimed."""
        return dict(self._db.execute('SELECT step_id, robot_id FROM claimed'))

    def start(self, plan_id: str, steps: int) -> None:
        """Begin a new build of ``plan_id`` (forgetting any previous one)."""
        with self._db:
            self._db.execute('BEGIN')
            self._db.execute('DELETE FROM done')
            self._db.execute('DELETE FROM claimed')
            self._db.execute('INSERT OR REPLACE INTO build VALUES (0, ?, ?, 0)', (plan_id, steps))

    def record_claim(self, step_id: int, robot_id: str) -> None:
        """Record that ``robot_id`` claimed the step (durable on return)."""
        self._db.execute('INSERT OR REPLACE INTO claimed VALUES (?, ?)', (step_id, robot_id))

    def record_release(self, step_id: int) -> None:
        """Record that the step went back to the pool."""
        self._db.execute('DELETE FROM claimed WHERE step_id = ?', (step_id,))

    def record_done(self, step_id: int) -> None:
        """Record one step done (durable on return)."""
        with self._db:
            self._db.execute('BEGIN')
            self._db.execute('DELETE FROM claimed WHERE step_id = ?', (step_id,))
            self._db.execute('INSERT OR IGNORE INTO done VALUES (?)', (step_id,))

    def mark_finished(self) -> None:
        """Record that every step is done."""
        self._db.execute('UPDATE build SET finished = 1 WHERE key = 0')

    def close(self) -> None:
        """Close the database."""
        self._db.close()
