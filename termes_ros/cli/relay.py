"""A delay-and-loss relay between two TUN devices: the impaired link of ``termes bench latency``.

``python -m termes_ros.cli.relay NS_A NS_B --device D --delay S --loss P --seed N --queue Q``
creates one TUN device named ``D`` in each of the network namespaces ``NS_A`` and ``NS_B`` (names
under /var/run/netns, as ``ip netns add`` makes them), prints ``ready`` and then carries every IP
packet read from one device into the other after ``S`` seconds, dropping each with probability
``P`` (seeded RNG, one per direction) and every packet that finds ``Q`` packets of its direction
already waiting (a bounded queue: the link never holds more than ``2 Q`` packets). The kernel does
this for netem (``tc qdisc ... netem``), which this kernel lacks. The devices vanish with the
process; on SIGTERM or SIGINT, or once its parent is gone, it prints its counters as one JSON line
and exits. Needs root. :mod:`termes_ros.cli.netns` sets the link up around it.
"""

from __future__ import annotations

import argparse
from collections import deque
from dataclasses import asdict, dataclass
import fcntl
import json
import os
import random
import select
import signal
import struct
import sys
import time
from typing import Callable, Optional

from termes_ros.cli.netns import inside

_TUNSETIFF = 0x400454ca
_IFF_TUN = 0x0001
_IFF_NO_PI = 0x1000
_MAX_PACKET = 65536
_BURST = 64


@dataclass
class Counters:
    """What happened to the packets of one direction: every packet received was lost (the
    loss RNG), overflowed (the queue was full), forwarded after the delay or was still waiting
    when the relay stopped; ``write_errors`` of the forwarded ones the other device refused."""

    received: int = 0
    forwarded: int = 0
    lost: int = 0
    overflowed: int = 0
    write_errors: int = 0
    waiting: int = 0


class DelayLine:
    """One direction of the link: a FIFO of packets, each due ``delay`` seconds after it came
    (a fixed delay keeps them in order), lost with probability ``loss``, refused beyond
    ``queue`` waiting packets. ``offer`` and ``due`` are O(1) per packet."""

    def __init__(self, delay: float, loss: float, queue: int, seed: int) -> None:
        if delay < 0 or not 0 <= loss < 1 or queue < 1:
            raise ValueError('need delay >= 0, 0 <= loss < 1 and queue >= 1')
        self.delay, self.loss, self.queue = delay, loss, queue
        self.counters = Counters()
        self._rng = random.Random(seed)
        self._waiting: deque[tuple[float, bytes]] = deque()

    def offer(self, packet: bytes, now: float) -> None:
        """Take ``packet``, arrived at ``now``: queue it, or count it lost or overflowed."""
        self.counters.received += 1
        if self._rng.random() < self.loss:
            self.counters.lost += 1
        elif len(self._waiting) >= self.queue:
            self.counters.overflowed += 1
        else:
            self._waiting.append((now + self.delay, packet))

    def next_due(self) -> Optional[float]:
        """When the oldest waiting packet is due, or None when none waits."""
        return self._waiting[0][0] if self._waiting else None

    def due(self, now: float) -> list[bytes]:
        """Remove and return the packets due at ``now``, oldest first."""
        out = []
        while self._waiting and self._waiting[0][0] <= now:
            out.append(self._waiting.popleft()[1])
        self.counters.forwarded += len(out)
        return out

    def close(self) -> Counters:
        """Drop the waiting packets, counting them as ``waiting``; the final counters."""
        self.counters.waiting = len(self._waiting)
        self._waiting.clear()
        return self.counters


def open_tun(namespace: str, device: str) -> int:
    """A non-blocking file descriptor of a new TUN device ``device`` (raw IP packets, no
    header) in network namespace ``namespace``; the device lives as long as the descriptor."""
    with inside(namespace):
        fd = os.open('/dev/net/tun', os.O_RDWR | os.O_NONBLOCK)
        fcntl.ioctl(fd, _TUNSETIFF, struct.pack('16sH', device.encode(), _IFF_TUN | _IFF_NO_PI))
    return fd


def pump(fds: tuple[int, int], lines: tuple[DelayLine, DelayLine],
         running: Callable[[], bool]) -> None:
    """Carry packets from ``fds[i]`` through ``lines[i]`` into the other descriptor while
    ``running()`` is true; at most :data:`_BURST` packets are read from one device at a time,
    so neither direction starves the other."""
    poller = select.poll()
    for fd in fds:
        poller.register(fd, select.POLLIN)
    while running():
        dues = [d for d in (line.next_due() for line in lines) if d is not None]
        wait = max(0.0, min(dues) - time.monotonic()) if dues else 0.2
        for fd, _ in poller.poll(min(wait, 0.2) * 1000):
            line = lines[fds.index(fd)]
            for _ in range(_BURST):
                try:
                    packet = os.read(fd, _MAX_PACKET)
                except BlockingIOError:
                    break
                line.offer(packet, time.monotonic())
        now = time.monotonic()
        for i, line in enumerate(lines):
            for packet in line.due(now):
                try:
                    os.write(fds[1 - i], packet)
                except OSError:
                    line.counters.write_errors += 1


def main(argv: Optional[list[str]] = None) -> int:
    """Run the relay until SIGTERM or SIGINT or its parent's end (see the module docstring)."""
    parser = argparse.ArgumentParser(prog='python -m termes_ros.cli.relay',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('ns_a', help='network namespace of the first device')
    parser.add_argument('ns_b', help='network namespace of the second device')
    parser.add_argument('--device', default='tlink0', help='name of both TUN devices')
    parser.add_argument('--delay', type=float, default=0.0, help='one-way delay, s')
    parser.add_argument('--loss', type=float, default=0.0,
                        help='probability that a packet is lost, each direction')
    parser.add_argument('--seed', type=int, default=0, help='seed of the loss RNGs')
    parser.add_argument('--queue', type=int, default=1024,
                        help='most packets waiting in each direction')
    args = parser.parse_args(argv)
    try:
        lines = (DelayLine(args.delay, args.loss, args.queue, args.seed),
                 DelayLine(args.delay, args.loss, args.queue, args.seed + 1))
        fds = (open_tun(args.ns_a, args.device), open_tun(args.ns_b, args.device))
    except (ValueError, OSError) as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(True))
    parent = os.getppid()
    print('ready', flush=True)
    pump(fds, lines, lambda: not stop and os.getppid() == parent)
    print(json.dumps({'a_to_b': asdict(lines[0].close()),
                      'b_to_a': asdict(lines[1].close())}), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
