"""A fleet on three hosts: network namespaces stand in for a central host and two robot hosts.

Each test makes three namespaces of its own, joined by a bridge inside the central one, on
private addresses that exist only inside them; runs ``termes central`` in the central one and
``termes agents`` with distinct robot ids in the two others, over SUBNET discovery (multicast)
or over LOCALHOST plus ROS_STATIC_PEERS; and checks that every agent finished and that the
world's final heights equal the plan's target. Needs root and iproute2 (``ip netns``): skipped
with the reason where either is missing. Every process is killed and every namespace deleted
afterwards, whatever happened.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import secrets
import shutil
import signal
import subprocess
import sys
import time
from typing import Iterator

import pytest

from termes_ros.cli.netns import delete_namespaces, kill_inside
from termes_ros.planning.planner import make_plan
from termes_ros.planning.structure import load_structure

SUBNET = '10.231.7'
"""The /24 of the namespaces' addresses: the central host is .1, the robot hosts .2 and .3."""
STRUCTURE = 'castle'
AGENTS_SECONDS = 60.0
"""Longest wait for a robot host's agents to finish (start-up under load included)."""


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)


def _ip_ok(*args: str) -> None:
    done = _ip(*args)
    assert done.returncode == 0, f'ip {" ".join(args)}: {done.stderr.strip()}'


class Hosts:
    """Three namespaces ``central``, ``a`` and ``b`` on one bridge, and the processes started
    in them (each in a process group of its own)."""

    def __init__(self, tmp_path: Path, env: dict[str, str]) -> None:
        tag = f'termes{os.getpid()}x{secrets.token_hex(3)}'
        self.names = {role: f'{tag}-{role}' for role in ('central', 'a', 'b')}
        self.address = {'central': f'{SUBNET}.1', 'a': f'{SUBNET}.2', 'b': f'{SUBNET}.3'}
        self._tmp = tmp_path
        self._env = env
        self._made: list[str] = []
        self.procs: list[subprocess.Popen] = []

    def make(self) -> None:
        """Create the namespaces, loopback up in each, and the bridge with one veth per robot
        host; the first ``ip netns add`` that fails skips the test."""
        for role, ns in self.names.items():
            done = _ip('netns', 'add', ns)
            if done.returncode != 0:
                pytest.skip(f'ip netns is not allowed here: {done.stderr.strip()}')
            self._made.append(ns)
            _ip_ok('-n', ns, 'link', 'set', 'lo', 'up')
        central = self.names['central']
        _ip_ok('-n', central, 'link', 'add', 'br0', 'type', 'bridge')
        _ip_ok('-n', central, 'addr', 'add', f'{self.address["central"]}/24', 'dev', 'br0')
        _ip_ok('-n', central, 'link', 'set', 'br0', 'up')
        for role in ('a', 'b'):
            ns, port = self.names[role], f'to-{role}'
            _ip_ok('-n', central, 'link', 'add', port, 'type', 'veth', 'peer', 'name', 'eth0',
                   'netns', ns)
            _ip_ok('-n', central, 'link', 'set', port, 'master', 'br0', 'up')
            _ip_ok('-n', ns, 'addr', 'add', f'{self.address[role]}/24', 'dev', 'eth0')
            _ip_ok('-n', ns, 'link', 'set', 'eth0', 'up')

    def termes(self, role: str, *argv: str) -> tuple[subprocess.Popen, Path]:
        """Start ``termes ARGV`` in host ``role``; the process and the file of its output."""
        out = self._tmp / f'{role}.out'
        with open(out, 'w') as f:
            proc = subprocess.Popen(['ip', 'netns', 'exec', self.names[role], sys.executable,
                                     '-m', 'termes_ros.cli.main', *argv, '--log-dir',
                                     str(self._tmp / f'{role}-logs')],
                                    env=self._env, stdout=f, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append(proc)
        return proc, out

    def remove(self) -> None:
        """Kill every process group started, then anything left in the namespaces, then
        delete the namespaces (their veths and bridge go with them)."""
        kill_inside(self.procs, self._made)
        delete_namespaces(self._made)


@pytest.fixture
def hosts(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Hosts]:
    """Three fresh namespaces for one test, removed afterwards even when the test fails."""
    if shutil.which('ip') is None:
        pytest.skip('iproute2 (the ip command) is not installed')
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root')
    made = Hosts(tmp_path, ros_env)
    try:
        made.make()
        yield made
    finally:
        made.remove()


def _tail(path: Path) -> str:
    return ' | '.join(path.read_text().strip().splitlines()[-8:])


def _build_across_hosts(hosts: Hosts, tmp_path: Path, central_discovery: list[str],
                        agent_discovery: list[str]) -> None:
    summary_file = tmp_path / 'summary.json'
    central, central_out = hosts.termes('central', 'central', '--structure', STRUCTURE,
                                        '--robots', '3', '--quiet', '--summary-json',
                                        str(summary_file), *central_discovery)
    agents = [hosts.termes('a', 'agents', '--robots', 'robot1,robot2', *agent_discovery),
              hosts.termes('b', 'agents', '--count', '1', '--first', '3', *agent_discovery)]
    for proc, out in agents:
        try:
            code = proc.wait(timeout=AGENTS_SECONDS)
        except subprocess.TimeoutExpired:
            pytest.fail(f'agents still running after {AGENTS_SECONDS:.0f} s: {_tail(out)}; '
                        f'central: {_tail(central_out)}')
        assert code == 0, _tail(out)
    deadline = time.monotonic() + 15
    while not summary_file.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert summary_file.exists(), f'no summary from central: {_tail(central_out)}'
    central.send_signal(signal.SIGINT)
    assert central.wait(timeout=20) == 0, _tail(central_out)

    finished = {line.split()[0] for _, out in agents for line in out.read_text().splitlines()
                if ' finished: ' in line}
    assert finished == {'robot1', 'robot2', 'robot3'}
    summary = json.loads(summary_file.read_text())
    target = make_plan(load_structure(STRUCTURE)).target
    assert summary['final_heights'] == target
    assert summary['steps_total'] > 0
    assert summary['steps_done'] == summary['steps_executed'] == summary['steps_total']
    assert summary['refused_actions'] == 0
    assert summary['rule_violations'] == [] and summary['count_problems'] == []
    assert summary['ok']


def test_build_over_subnet_discovery(hosts: Hosts, tmp_path: Path) -> None:
    """Multicast discovery on the hosts' shared subnet, no addresses given."""
    subnet = ['--discovery-range', 'SUBNET']
    _build_across_hosts(hosts, tmp_path, subnet, subnet)


def test_build_over_static_peers(hosts: Hosts, tmp_path: Path) -> None:
    """LOCALHOST discovery (no multicast); each robot host names the central host and the other
    robot host (under dag rules robots hear each other's action counts)."""
    _build_across_hosts(hosts, tmp_path, ['--discovery-range', 'LOCALHOST'],
                        ['--discovery-range', 'LOCALHOST', '--static-peers',
                         ';'.join(hosts.address[h] for h in ('central', 'a', 'b'))])
