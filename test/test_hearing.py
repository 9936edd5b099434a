"""A coordinator that sees the world node but hears none of its diagnostics ends with code 3
and one line, for its supervisor to start it again; one that hears them keeps running
(docs/faults.md, "A deaf coordinator").

The ROS-free count (:class:`termes_ros.fleet.hearing.Hearing`) first, then a real coordinator
process beside a fake world node: one that never publishes (what a deaf coordinator sees) and
one that publishes diagnostics as the world does.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from termes_ros.cli.processes import node_command, TeamProcesses
from termes_ros.fleet.hearing import DEAF_EXIT, Hearing


def test_a_peer_seen_and_not_heard_for_the_deaf_seconds_is_reported() -> None:
    hearing = Hearing(3.0, max_gap=1.0)
    assert not hearing.observe(0.0, seen=True)
    assert not hearing.observe(0.5, seen=True)
    hearing.heard(1.0)
    for now in (1.5, 2.0, 2.5, 3.0, 3.5):
        assert not hearing.observe(now, seen=True)
    assert hearing.observe(4.0, seen=True)
    assert hearing.silent_for(4.0) == 3.0


def test_a_peer_not_seen_or_a_gap_in_the_observing_starts_the_count_again() -> None:
    hearing = Hearing(3.0, max_gap=1.0)
    for now in (0.0, 1.0, 2.0):
        hearing.observe(now, seen=True)
    assert not hearing.observe(2.5, seen=False)  # it left the graph
    assert hearing.silent_for(2.5) == 0.0
    for now in (3.0, 4.0, 5.0):
        assert not hearing.observe(now, seen=True)
    assert not hearing.observe(7.0, seen=True)  # this node did not run for 2 s
    for now in (8.0, 9.0, 9.5):
        assert not hearing.observe(now, seen=True)
    assert hearing.observe(10.0, seen=True)


def _exit_report_when_ended(team: TeamProcesses, name: str):
    """``team.exit_report()`` once the latest start of ``name`` has ended."""
    deadline = time.monotonic() + 20.0
    while team.procs[name].poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return team.exit_report()


def test_a_team_starts_again_a_node_that_ended_deaf_and_reports_any_other_end(tmp_path):
    """The supervisor's part (``termes team``, ``central``, ``agents``, ``bench faults``): a
    node that ended with DEAF_EXIT is started again, its second start logged apart; any
    other end is the team's error."""
    ends = tmp_path / 'ends'
    script = ('import pathlib, sys; p = pathlib.Path(sys.argv[1]); n = len(p.read_text()) '
              'if p.exists() else 0; p.write_text("x" * (n + 1)); '
              f'print("start", n + 1); sys.exit({DEAF_EXIT} if n == 0 else 7)')
    team = TeamProcesses({'node': [sys.executable, '-c', script, str(ends)]}, {}, tmp_path)
    team.start('node')
    assert _exit_report_when_ended(team, 'node') is None
    assert team.log_path('node') == tmp_path / 'node.2.log'
    error = _exit_report_when_ended(team, 'node')
    assert error == 'node exited with code 7: start 2', error
    assert (tmp_path / 'node.log').read_text().strip() == 'start 1'
    team.stop()


def _fake_world(context, publish: bool):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.node import Node

    from termes_ros.nodes import common

    node = Node('world', context=context)
    pub = node.create_publisher(DiagnosticArray, common.DIAGNOSTICS_TOPIC, common.reliable(10))
    if publish:
        node.create_timer(0.5, lambda: pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name='world: requests', hardware_id=node.get_fully_qualified_name())])))
    return node


@pytest.mark.parametrize('publish', [False, True], ids=['silent world', 'world heard'])
def test_a_coordinator_ends_when_it_hears_nothing_from_the_world_it_sees(
        publish, ros_env, tmp_path) -> None:
    import needs_ros  # noqa: F401 - skips without rclpy and termes_msgs
    from spin_thread import SpinThread

    world = SpinThread(lambda context: [_fake_world(context, publish)])
    log = tmp_path / 'coordinator.log'
    try:
        with open(log, 'w') as out:
            proc = subprocess.Popen(node_command('coordinator', 'deaf_seconds:=2.0'),
                                    env=ros_env, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)
        try:
            code = proc.wait(timeout=12.0)
        except subprocess.TimeoutExpired:
            code = None
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=15.0) == 0
    finally:
        world.stop()
    text = log.read_text()
    if publish:
        assert code is None, text
    else:
        assert code == 3, text
        assert text.splitlines()[-1].startswith(
            'termes: error: coordinator hears nothing from the world node'), text
