"""How a node process treats SIGINT and SIGTERM: both stop it cleanly, exit code 0; and
SIGUSR1, which writes every thread's stack to stderr.

From the moment the package is imported by a process that starts a node (``python -m
termes_ros.nodes.NAME`` or the console script ``NAME``) until :func:`interrupt_on_signals`,
both signals end the process at once with exit code 0 (nothing runs yet that needs stopping;
an exception could be lost in an import's bare ``except:``). Before the package's first line,
Python's own handling applies: a signal in the first tenth of a second of a start is not ours.
While the node is built both raise KeyboardInterrupt in the main thread (nothing spins yet);
once it spins, :func:`record_signals` makes them only record the signal, and the spin loop
(``common.run``) checks :func:`received` between two ``spin_once`` calls: a signal never
raises inside rclpy (an exception raised while rclpy converts a message comes out of
``take_message`` as a RuntimeError, a traceback). Once the node is stopping,
:func:`ignore_signals` makes further signals wait for the clean-up to end.
"""

from __future__ import annotations

import faulthandler
import os
import pkgutil
import signal
import sys
from types import FrameType
from typing import Optional, Sequence

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STACK_SIGNAL = signal.SIGUSR1
"""Writes every thread's Python stack to stderr (a node's log): how a hung process is read."""


def starts_a_node(program: str, package_path: Sequence[str]) -> bool:
    """Whether a process whose ``sys.argv[0]`` is ``program`` starts a node of the package at
    ``package_path``: ``-m`` while Python locates the module of ``python -m``, or a console
    script named after a module of the package."""
    return program == '-m' or os.path.basename(program) in {
        module.name for module in pkgutil.iter_modules(package_path)}


_received: list[int] = []
"""The stop signals :func:`interrupt` and :func:`record` received."""


def _exit_now(signum: int, frame: Optional[FrameType]) -> None:
    # Nothing runs yet that needs stopping, and an exception raised here could be swallowed by
    # a bare ``except:`` in some module being imported: the process ends at once.
    os._exit(0)


def interrupt(signum: int, frame: Optional[FrameType]) -> None:
    """A signal handler that raises KeyboardInterrupt (the signal counts as Ctrl-C) and
    remembers the signal for :func:`received`."""
    _received.append(signum)
    raise KeyboardInterrupt


def record(signum: int, frame: Optional[FrameType]) -> None:
    """A signal handler that only remembers the signal for :func:`received` (safe wherever
    the main thread is, inside rclpy included)."""
    _received.append(signum)


def received() -> bool:
    """Whether :func:`interrupt` or :func:`record` received a signal (even one whose
    KeyboardInterrupt some code caught)."""
    return bool(_received)


def exit_on_signals() -> None:
    """SIGINT and SIGTERM exit with code 0 (while the node's modules are imported)."""
    for number in STOP_SIGNALS:
        signal.signal(number, _exit_now)


def interrupt_on_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt (call before :func:`rclpy.init`, which chains
    its handlers to these)."""
    for number in STOP_SIGNALS:
        signal.signal(number, interrupt)


def record_signals() -> None:
    """SIGINT and SIGTERM only :func:`record` (while a loop that checks :func:`received`
    between two spins runs)."""
    for number in STOP_SIGNALS:
        signal.signal(number, record)


def ignore_signals() -> None:
    """SIGINT and SIGTERM do nothing (while a stopping node cleans up; SIGKILL still works)."""
    for number in STOP_SIGNALS:
        signal.signal(number, signal.SIG_IGN)


def install_for(package_path: Sequence[str]) -> None:
    """:func:`exit_on_signals` if this process starts a node of the package at
    ``package_path`` (nothing for any other importer: the ``termes`` CLI, tests); in every
    importer, :data:`STACK_SIGNAL` dumps the stacks (C-level, so even a thread blocked inside
    rclpy is shown where it called in)."""
    faulthandler.register(STACK_SIGNAL, all_threads=True)
    if sys.argv and starts_a_node(sys.argv[0], package_path):
        exit_on_signals()
