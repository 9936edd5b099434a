"""SIGINT and SIGTERM stop every node kind, and ``termes team``, cleanly (docs/nodes.md,
"Stopping a node"): real processes, signalled while they start, while they run, an agent while
it waits for a coordinator that does not exist and agents in the middle of a build with one.

A node must exit with code 0 and print no traceback; so must ``termes team`` ('termes:
interrupted'), its nodes gone by then, at any moment of a run: it is signalled at random moments
of many short runs, which is how a signal that lands while rclpy converts a message (a
RuntimeError traceback out of ``spin_once`` before signals were only recorded) shows up.
"""

from __future__ import annotations

import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Sequence

import pytest

from node_launcher import NodeLauncher
from termes_ros.cli.processes import (node_command, STOP_GRACE_SECONDS, stop_processes,
                                      wait_until_catching_sigterm)
from termes_ros.nodes.signals import STACK_SIGNAL

SIGNALS = [pytest.param(signal.SIGINT, id='SIGINT'), pytest.param(signal.SIGTERM, id='SIGTERM')]
NODE_KINDS = ('planner', 'coordinator', 'world', 'agent')
START_DELAYS = (0.0, 0.3, 1.0)
"""Seconds after a starting node first catches SIGTERM (its package's first line ran) at which
it is signalled: in its imports, in rclpy.init or while it builds its node (the planner: while
it plans), depending on the machine's load. Before that first line Python's own handling
applies (docs/nodes.md)."""
EXIT_SECONDS = 15.0
WORDS_OF_A_CRASH = ('Traceback', 'RCLError', 'failed to initialize wait set')


class Nodes:
    """Node processes of one test, each logging to its own file in ``log_dir``."""

    def __init__(self, env: dict[str, str], log_dir: Path,
                 popen: Callable[..., subprocess.Popen] = subprocess.Popen) -> None:
        self._env = env
        self._log_dir = log_dir
        self._popen = popen
        self.logs: dict[str, Path] = {}
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, label: str, kind: str, *params: str, ns: str = '') -> None:
        """Start node ``kind`` as ``label``."""
        self.logs[label] = self._log_dir / f'{label}.log'
        with open(self.logs[label], 'w') as log:
            self.procs[label] = self._popen(node_command(kind, *params, ns=ns), env=self._env,
                                            stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)

    def wait_for_log(self, label: str, text: str, seconds: float = 30.0) -> None:
        """Wait until ``label``'s log contains ``text`` (fail after ``seconds``)."""
        deadline = time.monotonic() + seconds
        while text not in self.logs[label].read_text():
            assert self.procs[label].poll() is None, self.logs[label].read_text()
            assert time.monotonic() < deadline, f'{label} never logged {text!r}'
            time.sleep(0.05)

    def signal(self, label: str, number: int) -> None:
        """Send ``number`` to ``label``."""
        self.procs[label].send_signal(number)

    def wait_until_catching_sigterm(self, label: str, seconds: float = 10.0) -> None:
        """Wait until ``label`` catches SIGTERM: the node package's own handlers are in
        place."""
        assert wait_until_catching_sigterm(self.procs[label], seconds), (
            f'{label} never caught SIGTERM')

    def assert_clean_exit(self, labels: Sequence[str]) -> None:
        """Each of ``labels`` exits with code 0, its log free of tracebacks and rclpy errors."""
        for label in labels:
            try:
                code = self.procs[label].wait(timeout=EXIT_SECONDS)
            except subprocess.TimeoutExpired:
                self.signal(label, STACK_SIGNAL)  # where it hangs, for the failure message
                time.sleep(1.0)
                pytest.fail(f'{label} still ran {EXIT_SECONDS} s after the signal (exit code '
                            f'{self.procs[label].poll()} after SIGUSR1):\n'
                            f'{self.logs[label].read_text()}')
            text = self.logs[label].read_text()
            assert code == 0, f'{label} exited with {code}:\n{text}'
            for word in WORDS_OF_A_CRASH:
                assert word not in text, f'{label}:\n{text}'


@pytest.fixture
def launcher(ros_env, tmp_path) -> NodeLauncher:
    """Nodes forked from one interpreter that imported the planning and fleet code once."""
    forked = NodeLauncher(ros_env, tmp_path / 'node_launcher.log')
    yield forked
    forked.close()


@pytest.mark.parametrize('number', SIGNALS)
def test_a_node_signalled_while_it_starts_exits_cleanly(number, ros_env, tmp_path):
    nodes = Nodes(ros_env, tmp_path)  # real ``python -m`` starts: the imports are the window
    labels = []
    for kind in NODE_KINDS:
        for delay in START_DELAYS:
            labels.append(f'{kind}-{delay}')
            nodes.start(labels[-1], kind, ns=f'n{len(labels)}')
    for label in labels:
        nodes.wait_until_catching_sigterm(label)
        time.sleep(float(label.rpartition('-')[2]))
        nodes.signal(label, number)
    nodes.assert_clean_exit(labels)


@pytest.mark.parametrize('number', SIGNALS)
def test_agents_waiting_for_a_coordinator_that_does_not_exist_stop_cleanly(
        number, ros_env, tmp_path, launcher):
    nodes = Nodes(ros_env, tmp_path, launcher.popen)
    nodes.start('world', 'world')
    agents = [f'robot{i}' for i in range(1, 4)]
    for robot in agents:
        nodes.start(robot, 'agent', ns=robot)
    for pause, robot in zip((0.0, 0.35, 0.8), agents):  # at different points of its waits
        nodes.wait_for_log(robot, 'waiting for the service /termes/coordinator/register')
        time.sleep(pause)
        nodes.signal(robot, number)
    nodes.assert_clean_exit(agents)
    nodes.signal('world', number)
    nodes.assert_clean_exit(['world'])


def test_a_node_stopped_by_termes_as_it_starts_exits_cleanly(ros_env, tmp_path):
    # what ``termes`` does to a node it has just started (a chaos run restarted the planner
    # as the build finished: SIGINT in its interpreter's start-up was a traceback)
    for attempt in range(3):
        log = tmp_path / f'world{attempt}.log'
        with open(log, 'w') as out:
            proc = subprocess.Popen(node_command('world'), env=ros_env, stdout=out,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        stop_processes([proc])
        text = log.read_text()
        assert proc.returncode == 0, text
        for word in WORDS_OF_A_CRASH + ('Fatal Python error',):
            assert word not in text, text


def test_sigusr1_writes_the_stacks_of_a_waiting_agent_which_then_stops_cleanly(ros_env, tmp_path):
    nodes = Nodes(ros_env, tmp_path)
    nodes.start('robot1', 'agent', ns='robot1')
    nodes.wait_for_log('robot1', 'waiting for the service /termes/coordinator/register')
    nodes.signal('robot1', STACK_SIGNAL)
    nodes.wait_for_log('robot1', 'in _wait_for_service')  # the worker thread, where it waits
    assert 'most recent call first' in nodes.logs['robot1'].read_text()
    nodes.signal('robot1', signal.SIGINT)
    nodes.assert_clean_exit(['robot1'])


HANGING_CLEANUP = """
import time
from rclpy.node import Node
from termes_ros.nodes import common

class HangsInCleanup(Node):
    def __init__(self):
        super().__init__('hangs_in_cleanup')
        print('spinning', flush=True)

    def destroy_node(self):
        time.sleep(600)

common.CLEANUP_SECONDS = 1.0
common.run(HangsInCleanup)
"""


def test_a_node_whose_cleanup_hangs_writes_its_stacks_and_ends(ros_env, tmp_path):
    log = tmp_path / 'hangs.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([sys.executable, '-c', HANGING_CLEANUP], env=ros_env,
                                stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 30.0
    while 'spinning' not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    try:
        code = proc.wait(timeout=EXIT_SECONDS)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail('a clean-up that hangs was not bounded')
    text = log.read_text()
    assert code == 1, text
    assert 'in destroy_node' in text, text  # its stack says where it hung


@pytest.mark.parametrize('number', SIGNALS)
def test_every_node_of_a_team_in_mid_build_stops_cleanly(number, ros_env, tmp_path, launcher):
    nodes = Nodes(ros_env, tmp_path, launcher.popen)
    agents = [f'robot{i}' for i in range(1, 4)]
    nodes.start('planner', 'planner', 'robots:=3', 'structure:=castle')
    nodes.start('world', 'world')
    nodes.start('coordinator', 'coordinator')
    for robot in agents:
        nodes.start(robot, 'agent', 'move_seconds:=0.05', 'claim_wait:=0.5', ns=robot)
    for robot in agents:
        nodes.wait_for_log('coordinator', f'robot {robot} registered')
    for robot in agents:  # each in a claim, a world request or a move, whatever comes
        time.sleep(0.3)
        nodes.signal(robot, number)
    nodes.assert_clean_exit(agents)
    for label in ('coordinator', 'world', 'planner'):
        nodes.signal(label, number)
    nodes.assert_clean_exit(['coordinator', 'world', 'planner'])
    for robot in agents:
        assert f'{robot} stopped: shutting down' in nodes.logs[robot].read_text()


def _children(pid: int) -> list[int]:
    return [int(child) for child in
            Path(f'/proc/{pid}/task/{pid}/children').read_text().split()]


@pytest.mark.parametrize('number', SIGNALS)
def test_termes_team_interrupted_stops_its_nodes_without_a_traceback(number, ros_env, tmp_path):
    log_dir = tmp_path / 'team'
    termes = subprocess.Popen(
        [sys.executable, '-m', 'termes_ros.cli.main', 'team', 'castle', '--robots', '2',
         '--move-seconds', '0.2', '--pickup-seconds', '0.2', '--drop-seconds', '0.2',
         '--quiet', '--png', '', '--log-dir', str(log_dir)],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    coordinator_log = log_dir / 'coordinator.log'
    deadline = time.monotonic() + 40.0
    while not (coordinator_log.exists() and 'robot robot2 registered'
               in coordinator_log.read_text()):
        assert termes.poll() is None, termes.stdout.read()
        assert time.monotonic() < deadline, 'the team never started'
        time.sleep(0.1)
    nodes = _children(termes.pid)
    assert len(nodes) == 5  # planner, world, coordinator, robot1, robot2
    signalled = time.monotonic()
    termes.send_signal(number)
    output = termes.communicate(timeout=STOP_GRACE_SECONDS + EXIT_SECONDS)[0]
    assert termes.returncode == 0, output
    assert 'termes: interrupted' in output and 'Traceback' not in output, output
    assert time.monotonic() - signalled < STOP_GRACE_SECONDS  # no node had to be killed
    assert not [pid for pid in nodes if os.path.exists(f'/proc/{pid}')]
    for log in log_dir.glob('*.log'):
        for word in WORDS_OF_A_CRASH:
            assert word not in log.read_text(), f'{log.name}:\n{log.read_text()}'


RANDOM_STOPS = 20
"""``termes team`` runs each stopped by a signal at a random moment of its build."""
STOP_LANES = 2
"""Runs at a time, each lane on a domain of its own."""
STOP_AFTER = (0.5, 3.0)
"""Seconds after its first robot registered at which a run is signalled: while its observer is
busy converting robot states, world states and motions, and its nodes are busy building."""
BUILDING = 'robot robot1 registered'


def _stopped_team_run(number: int, wait: float, env: dict[str, str], logs: Path) -> str:
    """Start a 1-robot castle team, send it ``number`` ``wait`` seconds into its build; what
    went wrong ('' for a clean stop, 'finished' when the build ended first)."""
    termes = subprocess.Popen(
        [sys.executable, '-m', 'termes_ros.cli.main', 'team', 'castle', '--robots', '1',
         '--move-seconds', '0.02', '--quiet', '--png', '', '--log-dir', str(logs),
         '--domain-id', env['ROS_DOMAIN_ID']],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    coordinator_log = logs / 'coordinator.log'
    deadline = time.monotonic() + 60.0
    while termes.poll() is None and time.monotonic() < deadline and not (
            coordinator_log.exists() and BUILDING in coordinator_log.read_text()):
        time.sleep(0.02)
    time.sleep(wait)
    termes.send_signal(number)
    try:
        errors = termes.communicate(timeout=STOP_GRACE_SECONDS + EXIT_SECONDS)[1]
    except subprocess.TimeoutExpired:
        termes.kill()
        errors = termes.communicate()[1]
    texts = [errors] + [log.read_text() for log in sorted(logs.glob('*.log'))]
    if termes.returncode != 0 or any(word in text for text in texts
                                     for word in WORDS_OF_A_CRASH):
        return f'{number.name} after {wait:.2f} s: exit code {termes.returncode}:\n' + \
            '\n'.join(texts)
    return '' if 'termes: interrupted' in errors else 'finished'


@pytest.mark.slow  # 20 team starts
def test_termes_team_stopped_at_random_moments_of_its_build_exits_cleanly_every_time(
        ros_env, ros_domains, tmp_path):
    pick = random.Random(14)
    runs = [((signal.SIGTERM, signal.SIGINT)[i % 2], pick.uniform(*STOP_AFTER))
            for i in range(RANDOM_STOPS)]
    outcomes: list[str] = []

    def lane(env: dict[str, str], share: list) -> None:
        for i, (number, wait) in share:
            outcomes.append(_stopped_team_run(number, wait, env, tmp_path / f'run{i}'))

    lanes = [threading.Thread(target=lane, args=(
        dict(ros_env, ROS_DOMAIN_ID=str(ros_domains()) if k else ros_env['ROS_DOMAIN_ID']),
        list(enumerate(runs))[k::STOP_LANES])) for k in range(STOP_LANES)]
    for thread in lanes:
        thread.start()
    for thread in lanes:
        thread.join()
    failures = [o for o in outcomes if o not in ('', 'finished')]
    assert not failures, f'{len(failures)} of {RANDOM_STOPS} stops failed; the first:\n' + \
        failures[0]
    assert outcomes.count('') >= RANDOM_STOPS // 2, outcomes  # most landed in the build
