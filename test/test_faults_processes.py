"""Faults of issue 14 with real node processes (docs/faults.md): two planners started at the same
moment, and the journals of the coordinator and the world on a disk that fills during a build.

What the tests read comes from the world's state topic (the ground truth), the coordinator's
progress topic and the nodes' logs, never from the nodes' own books.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import signal
import subprocess
import time
from typing import Optional

import pytest
import rclpy
from termes_msgs.msg import Plan as PlanMsg, PlanProgress, WorldState

from node_launcher import NodeLauncher
from spin_thread import SpinThread
from termes_ros.cli.processes import node_command
from termes_ros.nodes import common
from termes_ros.nodes.convert import matrix_of, verified_plan_of
from test_shutdown import Nodes

BUILD_SECONDS = 120.0
ROBOTS = ('robot1', 'robot2')


class Watch:
    """The plans, the coordinator's progress and the world's state, heard in a context of its
    own spun in a thread."""

    def __init__(self) -> None:
        self.plans: dict[str, list[list[int]]] = {}
        self.progress: list[PlanProgress] = []
        self.world: Optional[WorldState] = None
        self._spin = SpinThread(lambda context: [self._make_node(context)])

    def _make_node(self, context):
        node = rclpy.create_node('faults_watch', context=context)
        node.create_subscription(PlanMsg, common.PLAN_TOPIC, self._on_plan, common.latched(4))
        node.create_subscription(PlanProgress, common.PROGRESS_TOPIC, self.progress.append,
                                 common.reliable(100))
        node.create_subscription(WorldState, common.WORLD_STATE_TOPIC, self._on_world,
                                 common.latched(1))
        return node

    def _on_plan(self, msg: PlanMsg) -> None:
        self.plans[msg.plan_id] = verified_plan_of(msg).target

    def _on_world(self, msg: WorldState) -> None:
        self.world = msg

    def finished(self) -> Optional[PlanProgress]:
        """The first progress message that says the build finished, or None."""
        return next((p for p in self.progress if p.state == PlanProgress.STATE_FINISHED), None)

    def wait(self, condition, seconds: float = BUILD_SECONDS) -> None:
        """Wait until ``condition()`` holds (fail after ``seconds``)."""
        deadline = time.monotonic() + seconds
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            time.sleep(0.05)

    def built(self, pid: str) -> bool:
        """Whether the world's last state shows plan ``pid``'s target."""
        w = self.world
        return (w is not None and w.plan_id == pid and pid in self.plans
                and matrix_of(w.heights) == self.plans[pid])

    def close(self) -> None:
        self._spin.stop()


@pytest.fixture
def watch(ros_env):
    heard = Watch()
    yield heard
    heard.close()


@pytest.fixture
def launcher(ros_env, tmp_path) -> NodeLauncher:
    forked = NodeLauncher(ros_env, tmp_path / 'node_launcher.log')
    yield forked
    forked.close()


def _stop(nodes: Nodes) -> None:
    """SIGINT every node still running (Nodes.assert_clean_exit then waits for each)."""
    for proc in nodes.procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)


def test_two_planners_started_together_give_one_plan_and_a_reported_refusal(
        ros_env, tmp_path, launcher, watch):
    nodes = Nodes(ros_env, tmp_path, launcher.popen)
    try:
        nodes.start('world', 'world')
        nodes.start('coordinator', 'coordinator')
        for robot in ROBOTS:  # timed robots: the build lasts long enough to watch its progress
            nodes.start(robot, 'agent', 'move_seconds:=0.01', ns=robot)
        nodes.start('castle', 'planner', 'structure:=castle', f'robots:={len(ROBOTS)}')
        nodes.start('towers', 'planner', 'structure:=four_towers', f'robots:={len(ROBOTS)}')
        watch.wait(lambda: len(watch.plans) == 2 and watch.finished() is not None)
        accepted = watch.finished().plan_id
        other = next(pid for pid in watch.plans if pid != accepted)
        watch.wait(lambda: watch.built(accepted), 15.0)  # the world holds the accepted plan
        assert len(set(watch.world.done_steps)) == len(watch.world.done_steps)
        assert watch.world.actions_refused == 0
        refused = [p for p in watch.progress if p.state == PlanProgress.STATE_REFUSED_PLAN]
        assert refused and all(other in p.detail and p.plan_id == accepted for p in refused)
        assert f'competing plan {other} refused' in nodes.logs['coordinator'].read_text()
    finally:
        _stop(nodes)
    nodes.assert_clean_exit(list(nodes.procs))


DISK_SIZE = '256k'
"""The private tmpfs that holds both journals; filled up in mid-build by a file of zeros."""
FULL_AT = 8
"""Steps the world shows done when the disk is filled."""
FULL_DISK = """
mount -t tmpfs -o size={size} termes-journals "$MOUNT" || exit 97
"$PYTHON" -m termes_ros.nodes.world --ros-args -p journal:="$MOUNT/world.sqlite" \
    > "$OUT/world.log" 2>&1 &
world=$!
"$PYTHON" -m termes_ros.nodes.coordinator --ros-args -p journal:="$MOUNT/coordinator.sqlite" \
    > "$OUT/coordinator.log" 2>&1 &
coordinator=$!
while [ ! -e "$OUT/fill" ]; do sleep 0.05; done
cat /dev/zero > "$MOUNT/filler" 2> /dev/null
# The first to write stops: the coordinator on a claim, or the world on an action.
wait -n -p first $world $coordinator; echo $? > "$OUT/first.rc"
if [ "$first" = "$world" ]; then echo world; else echo coordinator; fi > "$OUT/first"
other=$(( first == world ? coordinator : world ))
sleep 2  # the other fails on its next write; one with nothing to write is stopped
kill -INT $other 2> /dev/null
wait $other; echo $? > "$OUT/other.rc"
rm "$MOUNT/filler"
cp -a "$MOUNT/." "$OUT/journals/"
"""
# Run in a private mount namespace (``unshare -m``): the tmpfs is mounted only there and goes
# with the namespace when its last process ends; the journals are copied out first.


def _private_mounts_allowed() -> str:
    """Why a private mount namespace with a tmpfs cannot be made here ('' when it can)."""
    if os.geteuid() != 0:
        return 'needs root (a tmpfs mount in a private mount namespace)'
    if shutil.which('unshare') is None:
        return 'no unshare command'
    probe = subprocess.run(['unshare', '-m', '--propagation', 'private', 'sh', '-c',
                            'mount -t tmpfs -o size=4k probe /mnt'], capture_output=True,
                           text=True)
    return '' if probe.returncode == 0 else f'unshare -m refused: {probe.stderr.strip()}'


def _one_line_error(log: Path) -> None:
    text = log.read_text()
    assert 'Traceback' not in text, text
    last = text.strip().splitlines()[-1]
    assert last.startswith('termes: error: journal ') and 'disk is full' in last, text


@pytest.mark.parametrize('rules', ['dag', 'paper'])
def test_journals_on_a_disk_that_fills_stop_the_nodes_and_a_restart_resumes(
        rules, ros_env, tmp_path, launcher, watch):
    why_not = _private_mounts_allowed()
    if why_not:
        pytest.skip(why_not)
    out, mount = tmp_path / 'full', tmp_path / 'mount'
    (out / 'journals').mkdir(parents=True)
    mount.mkdir()
    env = dict(ros_env, MOUNT=str(mount), OUT=str(out), PYTHON=node_command('world')[0])
    full = subprocess.Popen(['unshare', '-m', '--propagation', 'private', 'bash', '-c',
                             FULL_DISK.format(size=DISK_SIZE)], env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    nodes = Nodes(ros_env, tmp_path, launcher.popen)
    try:
        nodes.start('planner', 'planner', 'structure:=castle', f'robots:={len(ROBOTS)}',
                    f'rules:={rules}')
        for robot in ROBOTS:
            nodes.start(robot, 'agent', 'move_seconds:=0.05', ns=robot)
        watch.wait(lambda: watch.world is not None and len(watch.world.done_steps) >= FULL_AT)
        (out / 'fill').touch()
        assert full.wait(timeout=90.0) == 0, full.stdout.read()
        first = (out / 'first').read_text().strip()
        assert (out / 'first.rc').read_text().strip() == '2', first
        _one_line_error(out / f'{first}.log')
        other = 'coordinator' if first == 'world' else 'world'
        if (out / 'other.rc').read_text().strip() != '0':  # it had something to write
            assert (out / 'other.rc').read_text().strip() == '2', other
            _one_line_error(out / f'{other}.log')
        assert str(mount) not in Path('/proc/mounts').read_text()
        nodes.start('world', 'world', f'journal:={out}/journals/world.sqlite')
        nodes.start('coordinator', 'coordinator',
                    f'journal:={out}/journals/coordinator.sqlite')
        pid = next(iter(watch.plans))
        watch.wait(lambda: any('stopped: failed' in nodes.logs[r].read_text() for r in ROBOTS)
                   or watch.built(pid) and any(p.state == PlanProgress.STATE_FINISHED
                                               and p.plan_id == pid for p in watch.progress))
        assert watch.built(pid), [nodes.logs[r].read_text() for r in ROBOTS]
        done = list(watch.world.done_steps)
        assert sorted(done) == list(range(len(done))) and len(done) == watch.finished(
            ).steps_total  # every step once: no double execution
        log = nodes.logs['coordinator'].read_text()
        assert f'plan {pid} from the journal: resumed: ' in log, log
        assert 'resumed plan' in nodes.logs['world'].read_text()
    finally:
        if full.poll() is None:  # the namespace, its tmpfs and its nodes go with the group
            os.killpg(full.pid, signal.SIGKILL)
        full.wait()
        _stop(nodes)
    nodes.assert_clean_exit(list(nodes.procs))
