"""The delayed, lossy link of ``termes bench latency`` delays and drops as configured.

The delay line itself is tested without privileges; the link between two network namespaces
(TUN devices and the relay process) needs root, iproute2 and /dev/net/tun and is skipped with
the reason where one is missing. A UDP echo through it must take at least twice the one-way
delay and lose about the configured share each way; the namespaces must be gone afterwards.
"""

from __future__ import annotations

import subprocess

import pytest

from termes_ros.cli.netns import DelayedLink, missing_support, udp_echo
from termes_ros.cli.relay import DelayLine

DELAY = 0.05
LOSS = 0.2
PROBES = 200


def test_delay_line_holds_packets_for_the_delay_in_order():
    line = DelayLine(0.05, 0.0, 10, seed=0)
    for i in range(3):
        line.offer(bytes([i]), 1.0 + i * 0.01)
    assert line.due(1.049) == []
    assert line.next_due() == pytest.approx(1.05)
    assert line.due(1.065) == [b'\x00', b'\x01']
    assert line.due(2.0) == [b'\x02']
    assert line.next_due() is None
    assert (line.counters.received, line.counters.forwarded) == (3, 3)


def test_delay_line_drops_beyond_its_queue_and_loses_its_share():
    full = DelayLine(1.0, 0.0, 4, seed=0)
    for i in range(10):
        full.offer(b'x', 0.0)
    assert (full.counters.overflowed, len(full.due(1.0))) == (6, 4)
    lossy = DelayLine(0.0, 0.25, 100000, seed=3)
    for i in range(4000):
        lossy.offer(b'x', 0.0)
    assert 0.22 < lossy.counters.lost / 4000 < 0.28
    assert lossy.counters.lost + len(lossy.due(0.0)) == 4000


def test_delay_line_refuses_bad_settings():
    for delay, loss, queue in ((-1, 0, 1), (0, 1.0, 1), (0, -0.1, 1), (0, 0, 0)):
        with pytest.raises(ValueError):
            DelayLine(delay, loss, queue, seed=0)


@pytest.mark.skipif(missing_support() is not None, reason=str(missing_support()))
def test_udp_echo_through_the_link_is_delayed_and_lossy():
    with DelayedLink(DELAY, LOSS, seed=5) as link:
        names = set(link.names.values())
        echo = udp_echo(link, PROBES, interval=0.002, wait=0.5)
        stats = link.stop_relay()
    listed = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    assert not names & {line.split()[0] for line in listed.splitlines() if line.strip()}
    assert echo.rtts and min(echo.rtts) >= 2 * DELAY
    assert sorted(echo.rtts)[len(echo.rtts) // 2] < 2 * DELAY + 0.05
    # 1 - 0.8 ** 2 = 0.36 of the probes lost either way; the bounds are about 5 sigma.
    assert 0.2 < echo.loss < 0.53
    for way in ('a_to_b', 'b_to_a'):
        c = stats[way]
        assert c['received'] >= 0.6 * PROBES
        assert 0.08 < c['lost'] / c['received'] < 0.35
        assert c['lost'] + c['forwarded'] + c['overflowed'] + c['waiting'] == c['received']
        assert c['overflowed'] == c['write_errors'] == 0
