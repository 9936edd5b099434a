"""``config/fastdds_udp_localhost.xml`` (docs/security.md): DDS on loopback UDP only, no shared
memory.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps always adds its shared-memory
transport, so the profile is used with ``SYSTEM_DEFAULT``, which would otherwise announce on
every interface. The check therefore runs inside a private network namespace whose default route
(multicast included) leads through the counting relay of :mod:`termes_ros.cli.netns` into a
second private namespace: with the profile a talker and a listener still talk, the listener maps
no shared-memory segment and no packet enters the link; without it (the control, which shows
the count can see a leak) packets do, and shared memory is mapped (each process here has a
/dev/shm of its own, so whether the control's pair still talks is not asked). ``termes team
--no-shared-memory`` uses the profile: its build completes in such a namespace with no
shared-memory file in its /dev/shm and nothing sent through the link (without the flag, the
files are there).
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
import time

import needs_ros  # noqa: F401 - skips this module without rclpy and termes_msgs
import pytest

from termes_ros.cli.netns import DelayedLink, missing_support
from termes_ros.cli.processes import ros_environment
from termes_ros.package_files import LOOPBACK_PROFILE

SECONDS = 8.0
CHAT = """
import os, sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node(sys.argv[1])
got = []
if sys.argv[1] == 'talker':
    pub = node.create_publisher(String, 'chatter', 10)
else:
    node.create_subscription(String, 'chatter', got.append, 10)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end and not got:
    if sys.argv[1] == 'talker':
        pub.publish(String(data='hello'))
    rclpy.spin_once(node, timeout_sec=0.1)
maps = open(f'/proc/{os.getpid()}/maps').read()
print('heard', len(got), 'shm', sum('/dev/shm/fastrtps' in line for line in maps.splitlines()))
"""


def _chat(env: dict[str, str], tmp_path: Path, profile: str) -> tuple[str, int]:
    """(the listener's last line, packets that entered the link) of one talker/listener run in
    the namespace ``central``, with the Fast DDS profile file ``profile`` ('': none)."""
    env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='SYSTEM_DEFAULT')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    with DelayedLink(0.0, 0.0) as link:
        talker = link.start('central', [sys.executable, '-c', CHAT, 'talker', str(SECONDS)],
                            tmp_path / 'talker.log', env)
        listener = link.start('central', [sys.executable, '-c', CHAT, 'listener',
                                          str(SECONDS)], tmp_path / 'listener.log', env)
        deadline = time.monotonic() + SECONDS + 20
        while (talker.poll() is None or listener.poll() is None) and time.monotonic() < deadline:
            time.sleep(0.1)
        entered = link.stop_relay()['a_to_b']['received']
    lines = (tmp_path / 'listener.log').read_text().strip().splitlines()
    return (lines[-1] if lines else ''), entered


@pytest.mark.skipif(missing_support() is not None, reason=str(missing_support()))
def test_the_loopback_profile_talks_without_shared_memory_and_sends_nothing_out(
        ros_env, tmp_path):
    said, entered = _chat(ros_env, tmp_path, str(LOOPBACK_PROFILE))
    assert said.startswith('heard 1 ') and said.endswith(' shm 0'), said
    assert entered == 0
    control = tmp_path / 'control'
    control.mkdir()
    said, entered = _chat(ros_env, control, '')
    assert said.startswith('heard ') and not said.endswith(' shm 0'), said
    assert entered > 0


def test_ros_environment_without_shared_memory_names_the_profile():
    env = ros_environment(5, shared_memory=False)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(LOOPBACK_PROFILE)
    assert ros_environment(5)['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


WATCH_SHM = """
"$@" & team=$!
most=0
while kill -0 $team 2>/dev/null; do
    now=$(ls /dev/shm | grep -c -e '^fastrtps_' -e '^fast_datasharing')
    [ "$now" -gt "$most" ] && most=$now
    sleep 0.2
done
wait $team; code=$?
echo "most shared-memory files: $most"
exit $code
"""


def _team(env: dict[str, str], tmp_path: Path, *flags: str) -> tuple[dict, str, int]:
    """(summary, the last log line, packets that entered the link) of ``termes team column``
    run in the namespace ``central``, its /dev/shm watched meanwhile."""
    summary = tmp_path / 'summary.json'
    with DelayedLink(0.0, 0.0) as link:
        team = link.start('central', ['sh', '-c', WATCH_SHM, 'sh', sys.executable, '-m',
                                      'termes_ros.cli.main', 'team', 'column', '--robots', '2',
                                      '--quiet', '--png', '', '--timeout', '120',
                                      '--summary-json', str(summary), *flags],
                          tmp_path / 'team.log', env)
        assert team.wait(timeout=180) == 0, (tmp_path / 'team.log').read_text()
        entered = link.stop_relay()['a_to_b']['received']
    last = (tmp_path / 'team.log').read_text().strip().splitlines()[-1]
    return json.loads(summary.read_text()), last, entered


@pytest.mark.skipif(missing_support() is not None, reason=str(missing_support()))
def test_a_team_without_shared_memory_builds_on_loopback_udp_alone(ros_env, tmp_path):
    summary, last, entered = _team(ros_env, tmp_path, '--no-shared-memory')
    assert summary['ok'] and last == 'most shared-memory files: 0' and entered == 0
    control = tmp_path / 'control'
    control.mkdir()
    summary, last, _ = _team(ros_env, control)
    assert summary['ok'] and last != 'most shared-memory files: 0', last
