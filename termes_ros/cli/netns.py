"""Two network namespaces joined by a delayed, lossy point-to-point link, for benchmarks.

:class:`DelayedLink` makes two namespaces of its own (``central`` and ``robots``), starts the
relay of :mod:`termes_ros.cli.relay` between them (one TUN device in each, a fixed one-way delay,
seeded loss, a bounded queue) and gives each device one private address, the other as its
point-to-point peer, and the default route, so unicast and multicast both take the link.
Processes start inside a namespace, with a /dev/shm of their own, with
:meth:`DelayedLink.start`; :func:`udp_echo` measures
the link's round trip and loss. Everything made (processes, relay, namespaces, devices) is
removed on exit, whatever happened. Needs root, iproute2 and /dev/net/tun
(:func:`missing_support` says which is missing).
"""

from __future__ import annotations

from contextlib import contextmanager
import ctypes
from dataclasses import dataclass
import json
import os
from pathlib import Path
import secrets
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Any, Iterator, Optional, Sequence

_CLONE_NEWNET = 0x40000000
_NETNS_DIR = Path('/var/run/netns')
ROLES = ('central', 'robots')
SUBNET = '10.231.9'
"""Private addresses of the link, inside its namespaces only: central .1, robots .2."""
DEVICE = 'tlink0'
"""The name of the link's TUN device in each namespace."""
READY_SECONDS = 10.0
"""Longest wait for the relay to create its devices."""


def missing_support() -> Optional[str]:
    """Why this host cannot make a delayed link (not root, no ``ip``, no /dev/net/tun), or None."""
    if os.geteuid() != 0:
        return 'network namespaces and TUN devices need root'
    if shutil.which('ip') is None:
        return 'iproute2 (the ip command) is not installed'
    if not os.path.exists('/dev/net/tun'):
        return '/dev/net/tun is missing (no TUN support)'
    return None


def _setns(fd: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, _CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f'setns: {os.strerror(err)}')


@contextmanager
def inside(namespace: str) -> Iterator[None]:
    """Run the block with the calling thread in network namespace ``namespace`` (as made by
    ``ip netns add``); sockets and devices created there stay there. Back home on exit."""
    home = os.open('/proc/thread-self/ns/net', os.O_RDONLY)
    try:
        target = os.open(_NETNS_DIR / namespace, os.O_RDONLY)
        try:
            _setns(target)
        finally:
            os.close(target)
        try:
            yield
        finally:
            _setns(home)
    finally:
        os.close(home)


def _ip(*args: str) -> None:
    done = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)
    if done.returncode != 0:
        raise RuntimeError(f'ip {" ".join(args)}: {done.stderr.strip()}')


class DelayedLink:
    """Namespaces ``central`` and ``robots`` joined through the relay (see the module
    docstring); a context manager. ``address[role]`` is each side's address."""

    def __init__(self, delay: float, loss: float, seed: int = 0, queue: int = 1024) -> None:
        tag = f'termes{os.getpid()}x{secrets.token_hex(3)}'
        self.names = {role: f'{tag}-{role}' for role in ROLES}
        self.address = {'central': f'{SUBNET}.1', 'robots': f'{SUBNET}.2'}
        self.stats: dict[str, Any] = {}
        self._relay_args = [f'--delay={delay}', f'--loss={loss}', f'--seed={seed}',
                            f'--queue={queue}']
        self._made: list[str] = []
        self._relay: Optional[subprocess.Popen] = None
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> 'DelayedLink':
        try:
            self._make()
        except BaseException:
            self._remove()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._remove()

    def _make(self) -> None:
        for ns in self.names.values():
            _ip('netns', 'add', ns)
            self._made.append(ns)
            for scope in ('all', 'default'):  # IPv4 only: no neighbour discovery on the link
                _ip('netns', 'exec', ns, 'sysctl', '-qw',
                    f'net.ipv6.conf.{scope}.disable_ipv6=1')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        self._relay = subprocess.Popen(
            [sys.executable, '-m', 'termes_ros.cli.relay', self.names['central'],
             self.names['robots'], f'--device={DEVICE}', *self._relay_args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
            start_new_session=True)
        ready, _, _ = select.select([self._relay.stdout], [], [], READY_SECONDS)
        line = self._relay.stdout.readline().strip() if ready else ''
        if line != 'ready':
            self._relay.kill()
            why = line or self._relay.communicate()[1].strip() or 'no answer'
            raise RuntimeError(f'the relay did not start: {why}')
        for role, peer in zip(ROLES, reversed(ROLES)):
            ns = self.names[role]
            _ip('-n', ns, 'addr', 'add', self.address[role], 'peer', self.address[peer],
                'dev', DEVICE)
            _ip('-n', ns, 'link', 'set', DEVICE, 'up')
            _ip('-n', ns, 'route', 'add', 'default', 'dev', DEVICE)

    def start(self, role: str, argv: Sequence[str], out: Path,
              env: Optional[dict[str, str]] = None) -> subprocess.Popen:
        """Start ``argv`` in namespace ``role`` in a process group of its own, its output to
        ``out``; stopped on exit if still running. Each start has a /dev/shm of its own (in the
        mount namespace ``ip netns exec`` makes), as a separate host would: DDS shared memory
        must not join the two sides past the link."""
        private_shm = 'mount -t tmpfs tmpfs /dev/shm && exec "$@"'
        with open(out, 'w') as f:
            proc = subprocess.Popen(['ip', 'netns', 'exec', self.names[role], 'sh', '-c',
                                     private_shm, 'sh', *argv], env=env,
                                    stdout=f, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append(proc)
        return proc

    def stop_relay(self) -> dict[str, Any]:
        """Stop the relay (the link goes down) and return its counters by direction,
        ``a_to_b`` being central to robots; also kept in ``stats``."""
        relay, self._relay = self._relay, None
        if relay is None:
            return self.stats
        relay.send_signal(signal.SIGTERM)
        try:
            out, _ = relay.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            relay.kill()
            out, _ = relay.communicate()
        lines = out.strip().splitlines()
        try:
            self.stats = json.loads(lines[-1]) if lines else {}
        except ValueError:
            self.stats = {}
        return self.stats

    def _remove(self) -> None:
        kill_inside(self.procs, self._made)
        self.stop_relay()
        delete_namespaces(self._made)
        self._made = []


def kill_inside(procs: Sequence[subprocess.Popen], namespaces: Sequence[str]) -> None:
    """Kill the process group of every process in ``procs`` still running, then any process
    left in ``namespaces`` (nothing a test or bench started outlives its hosts)."""
    for proc in procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
    for ns in namespaces:
        pids = subprocess.run(['ip', 'netns', 'pids', ns], capture_output=True,
                              text=True).stdout.split()
        for pid in pids:
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass


def delete_namespaces(namespaces: Sequence[str]) -> None:
    """Delete ``namespaces`` (their veths and devices go with them); a missing one is fine."""
    for ns in namespaces:
        subprocess.run(['ip', 'netns', 'delete', ns], capture_output=True)


@dataclass
class EchoResult:
    """A UDP echo through the link: probes sent, their round trips in seconds (one per probe
    answered)."""

    sent: int
    rtts: list[float]

    @property
    def loss(self) -> float:
        """Share of probes not answered (lost either way)."""
        return 1 - len(self.rtts) / self.sent if self.sent else 0.0


def udp_echo(link: DelayedLink, count: int = 200, interval: float = 0.005,
             wait: float = 1.0) -> EchoResult:
    """Send ``count`` numbered UDP probes every ``interval`` seconds from the central side to an
    echo on the robots side, and wait ``wait`` seconds after the last for late answers."""
    with inside(link.names['robots']):
        server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with inside(link.names['central']):
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with server, client:
        server.bind((link.address['robots'], 0))
        server.settimeout(0.2)
        client.bind((link.address['central'], 0))
        done = threading.Event()

        def echo() -> None:
            while not done.is_set():
                try:
                    data, peer = server.recvfrom(64)
                except socket.timeout:
                    continue
                server.sendto(data, peer)

        thread = threading.Thread(target=echo, daemon=True)
        thread.start()
        target = server.getsockname()
        sent_at: list[float] = []
        answered: dict[int, float] = {}
        start = time.monotonic()
        end = start + count * interval + wait
        while (now := time.monotonic()) < end:
            if len(sent_at) < count and now >= start + len(sent_at) * interval:
                client.sendto(str(len(sent_at)).encode(), target)
                sent_at.append(now)
            ready, _, _ = select.select([client], [], [], interval / 2)
            if ready:
                seq = int(client.recv(64))
                answered.setdefault(seq, time.monotonic() - sent_at[seq])
        done.set()
        thread.join()
    return EchoResult(count, sorted(answered.values()))
