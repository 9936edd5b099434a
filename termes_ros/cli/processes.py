"""Process control of a team run (:mod:`termes_ros.cli.team_run`, ``termes bench faults``).

A team is a set of named OS processes (the nodes) on localhost-only DDS: this module makes that
environment, the nodes' command lines and their logged processes, stops them, and opens (and
spins) the in-process :class:`~termes_ros.nodes.observer.TeamObserver` that watches them.
"""

from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Iterator, Optional, Sequence

from termes_ros.fleet.hearing import DEAF_EXIT
from termes_ros.nodes.signals import STACK_SIGNAL
from termes_ros.package_files import LOOPBACK_PROFILE
from termes_ros.planning.errors import TermesInputError

STOP_GRACE_SECONDS = 5.0
"""How long stopped children get to exit after SIGINT before they are killed."""
START_GRACE_SECONDS = 3.0
"""How long a child still starting may take to set up its signal handling before it is
stopped anyway (a process that never does, like the rogue, waits that long once)."""
PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
"""The environment variable that names Fast DDS's default XML profile file."""
STACK_DUMP_SECONDS = 1.0
"""How long :meth:`TeamProcesses.dump_stacks` gives the processes to write their stacks."""


def ros_environment(domain_id: int, shared_memory: bool = True) -> dict[str, str]:
    """This process's environment made localhost-only on ``domain_id``: discovery range
    LOCALHOST (rmw_fastrtps then talks over shared memory and loopback UDP), or without
    ``shared_memory`` the range SYSTEM_DEFAULT with the Fast DDS profile that binds UDP to
    127.0.0.1 and nothing else (:data:`~termes_ros.package_files.LOOPBACK_PROFILE`)."""
    if not 0 <= domain_id <= 232:
        raise TermesInputError(f'ROS domain id must be in 0..232, got {domain_id}')
    env = dict(os.environ)
    if shared_memory:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        if not LOOPBACK_PROFILE.is_file():
            raise TermesInputError(f'the loopback DDS profile {LOOPBACK_PROFILE} is missing')
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
        env[PROFILE_VARIABLE] = str(LOOPBACK_PROFILE)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_command(name: str, *params: str, ns: str = '',
                 params_files: Sequence[str] = ()) -> list[str]:
    """The command line of node ``termes_ros.nodes.<name>`` with ``-p`` parameters ``params``
    (``key:=value``) under namespace ``/ns`` when given, reading ``params_files`` first (the
    ``-p`` parameters override them)."""
    cmd = [sys.executable, '-m', f'termes_ros.nodes.{name}', '--ros-args']
    if ns:
        cmd += ['-r', f'__ns:=/{ns}']
    for f in params_files:
        cmd += ['--params-file', f]
    for p in params:
        cmd += ['-p', p]
    return cmd


def catches_sigterm(pid: int) -> bool:
    """Whether process ``pid`` has a handler for SIGTERM (the SigCgt mask of
    /proc/PID/status), which Python does not install by itself: a node process has it once its
    package's signal handling is in place (:mod:`termes_ros.nodes.signals`). False for a
    process that is gone."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    for line in status.splitlines():
        if line.startswith('SigCgt:'):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def wait_until_catching_sigterm(proc: subprocess.Popen, seconds: float) -> bool:
    """Wait up to ``seconds`` until ``proc`` catches SIGTERM (:func:`catches_sigterm`) or
    ends; whether it catches it."""
    deadline = time.monotonic() + seconds
    while proc.poll() is None:
        if catches_sigterm(proc.pid):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return False


def stop_processes(procs: Sequence[subprocess.Popen]) -> None:
    """SIGINT every child (the nodes' shutdown idiom), then kill what is left after 5 s. A
    child still starting gets up to :data:`START_GRACE_SECONDS` to set up its signal handling
    first: Python's own, before it, turns SIGINT into a KeyboardInterrupt traceback of the
    interpreter's start-up ("Fatal Python error: init_import_site")."""
    for p in procs:
        if p.poll() is None:
            wait_until_catching_sigterm(p, START_GRACE_SECONDS)
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_GRACE_SECONDS
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class TeamProcesses:
    """A team's processes by name, each started from its command line with its own log file."""

    def __init__(self, commands: dict[str, list[str]], env: dict[str, str],
                 log_dir: Path) -> None:
        self._commands = commands
        self._env = env
        self._log_dir = log_dir
        self._starts: dict[str, int] = {}
        self.procs: dict[str, subprocess.Popen] = {}
        self._all: list[subprocess.Popen] = []

    def log_path(self, name: str) -> Path:
        """The log of ``name``'s latest start (``name.log``, then ``name.2.log`` ...)."""
        n = self._starts.get(name, 1)
        return self._log_dir / (f'{name}.log' if n == 1 else f'{name}.{n}.log')

    def log_tail(self, name: str, lines: int) -> list[str]:
        """The last ``lines`` lines of ``name``'s latest log (fewer when it is shorter)."""
        return self.log_path(name).read_text(errors='replace').strip().splitlines()[-lines:]

    def start(self, name: str) -> None:
        """Start (or restart) ``name``, which must not be running; each start logs to its own
        file."""
        running = self.procs.get(name)
        if running is not None and running.poll() is None:
            raise RuntimeError(f'{name} is running already')
        self._starts[name] = self._starts.get(name, 0) + 1
        with open(self.log_path(name), 'w') as log:
            proc = subprocess.Popen(self._commands[name], env=self._env, stdout=log,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[name] = proc
        self._all.append(proc)

    def kill(self, name: str) -> None:
        """SIGKILL ``name`` (no clean shutdown: the crash a fault stands for)."""
        proc = self.procs.pop(name)
        proc.send_signal(signal.SIGKILL)
        proc.wait()

    def signal(self, name: str, number: int) -> None:
        """Send signal ``number`` to ``name`` (SIGSTOP, SIGCONT: a frozen process)."""
        self.procs[name].send_signal(number)

    def dump_stacks(self) -> None:
        """Have every live process write its threads' stacks to its log (SIGUSR1, see
        :mod:`termes_ros.nodes.signals`) and give them a second to do it: what a run that
        timed out leaves to read."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(STACK_SIGNAL)
        time.sleep(STACK_DUMP_SECONDS)

    def exit_code(self, name: str) -> Optional[int]:
        """``name``'s exit code once it ended by itself (None: running, or never started)."""
        proc = self.procs.get(name)
        return None if proc is None else proc.poll()

    def forget(self, name: str) -> None:
        """Stop watching ``name``, which ended (an end that was expected)."""
        self.procs.pop(name, None)

    def stop_one(self, name: str) -> int:
        """Stop ``name`` as :meth:`stop` does and return its exit code."""
        proc = self.procs.pop(name)
        stop_processes([proc])
        return proc.returncode

    def exit_report(self) -> Optional[str]:
        """'<name> exited with code N: <its last log lines>' for the first node that exited by
        itself, or None while all run. A node that ended with
        :data:`~termes_ros.fleet.hearing.DEAF_EXIT` (it saw a peer it could not hear, and a
        fresh process may: docs/faults.md) is started again instead, as a supervisor would."""
        exited = self.exited()
        if exited is None:
            return None
        name, code = exited
        if code == DEAF_EXIT:
            self.forget(name)
            self.start(name)
            return None
        return f'{name} exited with code {code}: ' + ' | '.join(self.log_tail(name, 3))

    def exited(self) -> Optional[tuple[str, int]]:
        """The first live process (in start order) that exited by itself and its code, or
        None."""
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                return name, proc.returncode
        return None

    def stop(self) -> None:
        """Stop everything ever started that still runs (SIGINT, then SIGKILL)."""
        stop_processes(self._all)


def spin_once(executor: Any, timeout_sec: float) -> None:
    """One ``spin_once`` of an :func:`observed_team` executor, then KeyboardInterrupt if a stop
    signal came meanwhile: the signal is only recorded while rclpy runs (an exception raised
    inside it, while it converts a message, comes out as a RuntimeError traceback), and is
    acted on here, between two spins."""
    from termes_ros.nodes import signals
    executor.spin_once(timeout_sec=timeout_sec)
    if signals.received():
        raise KeyboardInterrupt


def spin_until(executor: Any, done: Callable[[], bool], seconds: float = 5.0) -> bool:
    """Spin ``executor`` (:func:`spin_once`) until ``done()`` holds after a spin, at most
    ``seconds``; whether it held (a run's last states arriving after the build is reported
    finished)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        spin_once(executor, 0.05)
        if done():
            return True
    return False


@contextmanager
def observed_team(robot_ids: Sequence[str], env: dict[str, str]
                  ) -> Iterator[tuple[Any, Any]]:
    """``(observer, executor)``: a :class:`~termes_ros.nodes.observer.TeamObserver` of
    ``robot_ids`` in an rclpy context of its own, this process first joining the localhost-only
    domain of ``env`` (from :func:`ros_environment`); all shut down on exit.

    Meanwhile SIGINT and SIGTERM are only recorded, and rclpy installs no signal handlers: the
    caller spins with :func:`spin_once`, which raises KeyboardInterrupt between two spins, so a
    signal interrupts the caller, which stops its nodes, and never lands inside rclpy nor shuts
    the observer's context down under a spin."""
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID',
                                           PROFILE_VARIABLE) if k in env})
    from termes_ros.nodes import signals
    previous = {number: signal.getsignal(number) for number in signals.STOP_SIGNALS}
    signals.record_signals()
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from termes_ros.nodes.observer import TeamObserver

        context = rclpy.Context()
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        observer = TeamObserver(list(robot_ids), context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(observer)
        try:
            yield observer, executor
        finally:
            executor.shutdown()
            observer.destroy_node()
            rclpy.try_shutdown(context=context)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
