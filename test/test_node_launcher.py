"""The test launcher's forked nodes behave as nodes started with ``python -m``: the same exit code
and error line for bad input, a clean exit on SIGINT, the Popen code of a SIGKILL."""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import time

from termes_ros.cli.processes import node_command


def _start(popen, env: dict[str, str], log: Path, name: str, *params: str):
    with open(log, 'w') as out:
        return popen(node_command(name, *params), env=env, stdout=out,
                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _wait_for_line(log: Path, text: str, seconds: float = 30.0) -> None:
    deadline = time.monotonic() + seconds
    while text not in log.read_text():
        assert time.monotonic() < deadline, f'no {text!r} in {log}'
        time.sleep(0.05)


def test_bad_parameters_give_the_same_exit_code_and_line(forked_nodes, ros_env, tmp_path):
    results = []
    for popen, log in ((subprocess.Popen, tmp_path / 'cold.log'),
                       (forked_nodes.popen, tmp_path / 'forked.log')):
        proc = _start(popen, ros_env, log, 'planner', 'robots:=0')
        results.append((proc.wait(timeout=60), log.read_text().strip().splitlines()[-1]))
    assert results[0] == results[1]
    assert results[0] == (2, 'termes: error: planner parameter robots must be a finite number '
                             '>= 1 and <= 1024, got 0')


def test_malformed_ros_arguments_are_a_one_line_error(forked_nodes, ros_env, tmp_path):
    for popen, log in ((subprocess.Popen, tmp_path / 'cold.log'),
                       (forked_nodes.popen, tmp_path / 'forked.log')):
        with open(log, 'w') as out:
            proc = popen(node_command('world') + ['-p'], env=ros_env, stdout=out,
                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        assert proc.wait(timeout=60) == 2
        text = log.read_text()
        assert 'Traceback' not in text, text
        assert text.strip().splitlines()[-1].startswith(
            'termes: error: bad ROS arguments: failed to initialize rcl: '), text


def test_a_forked_node_stops_on_sigint_and_reports_a_kill(forked_nodes, ros_env, tmp_path):
    log = tmp_path / 'planner.log'
    planner = _start(forked_nodes.popen, ros_env, log, 'planner', 'structure:=castle')
    assert planner.poll() is None
    _wait_for_line(log, 'plan ')
    planner.send_signal(signal.SIGINT)
    assert planner.wait(timeout=30) == 0 and planner.poll() == 0
    world = _start(forked_nodes.popen, ros_env, tmp_path / 'world.log', 'world')
    world.kill()
    assert world.wait(timeout=30) == -signal.SIGKILL
    world.kill()  # an exited node: nothing happens, as with Popen
