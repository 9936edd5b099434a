"""Shared pytest fixtures, and the ``ros`` marker derived from what a test uses.

Every test that touches DDS gets a localhost-only discovery range and a ROS domain id of its own,
so tests never talk to each other or to anything off this machine. Set TERMES_TEST_DOMAIN_BASE to
move the whole range (parallel runs on one machine must not share a base). ROS log files of a test
go to its temporary directory, not ~/.ros.

A test is marked ``ros`` when it uses a ROS fixture (``ros_env``, ``ros_module_env`` or one
built on them) or its module imports rclpy, termes_msgs or ``needs_ros``; nobody has to remember
the marker. The other way round is enforced: a test not marked ``ros`` that imports rclpy or
termes_msgs while it runs fails with an ImportError saying so, so ``-m "not ros"`` stays ROS-free
and no test reaches DDS without a domain of its own.
"""

from __future__ import annotations

from importlib.abc import MetaPathFinder
import itertools
import os
from pathlib import Path
import subprocess
import sys
import types
from typing import Callable, Iterator

import pytest

from node_launcher import NodeLauncher, ROS_PACKAGES

_DOMAIN_BASE = int(os.environ.get('TERMES_TEST_DOMAIN_BASE', '100'))
_DOMAIN_SLOTS = 30
_DOMAIN_BASE_MAX = 232 - _DOMAIN_SLOTS + 1  # 232 is the highest ROS_DOMAIN_ID Fast DDS accepts
if not 0 <= _DOMAIN_BASE <= _DOMAIN_BASE_MAX:
    raise pytest.UsageError(f'TERMES_TEST_DOMAIN_BASE must be in 0..{_DOMAIN_BASE_MAX}')
_next_slot = itertools.count()

ROS_FIXTURES = frozenset({'ros_env', 'ros_module_env'})

# Safety net for a test that touches DDS without ros_env: the whole session stays on localhost
# and inside the range.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN_BASE)


def _join_domain(mp: pytest.MonkeyPatch, log_dir: Path) -> dict[str, str]:
    """Skip without rclpy and termes_msgs; else move this process to a domain of its own
    (LOCALHOST discovery, ROS logs in ``log_dir``) through ``mp`` and return the full
    environment for subprocesses."""
    import needs_ros  # noqa: F401 - skips the test or module without rclpy and termes_msgs
    domain = _DOMAIN_BASE + next(_next_slot) % _DOMAIN_SLOTS
    mp.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    mp.setenv('ROS_DOMAIN_ID', str(domain))
    mp.setenv('ROS_LOG_DIR', str(log_dir))
    mp.setenv('PYTHONUNBUFFERED', '1')
    env = dict(os.environ)
    env['PYTHON'] = sys.executable
    return env


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> dict[str, str]:
    """Environment for ROS processes of one test: LOCALHOST discovery, a test-unique domain.

    Also applied to this process (``os.environ``) for the duration of the test, and returned as
    a full environment dict to pass to subprocesses. Skips the test without rclpy and
    termes_msgs.
    """
    return _join_domain(monkeypatch, tmp_path / 'ros_log')


@pytest.fixture
def ros_domains(ros_env: dict[str, str]) -> Callable[[], int]:
    """For a test that runs several graphs at once, beside the one of :func:`ros_env`: each
    call returns one more domain id of the range, taken as ``ros_env`` takes its own."""
    return lambda: _DOMAIN_BASE + next(_next_slot) % _DOMAIN_SLOTS


@pytest.fixture(scope='module')
def ros_module_env(request: pytest.FixtureRequest,
                   tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """:func:`ros_env` for a whole test module (one domain and ROS_LOG_DIR per module), for
    what the module's tests share; a test's own ``ros_env`` still moves it to a domain of its
    own."""
    base = tmp_path_factory.mktemp(request.module.__name__.rpartition('.')[2])
    with pytest.MonkeyPatch.context() as mp:
        yield _join_domain(mp, base / 'ros_log')


@pytest.fixture(scope='module')
def forked_nodes(ros_module_env: dict[str, str]) -> Iterator[NodeLauncher]:
    """Team nodes that this module's tests start (``termes_ros.cli.processes``) are forked from
    one interpreter that imported the planning and fleet code once (test/node_launcher.py):
    still one OS process per node, with the team's environment, arguments and log file, minus
    most of each start's imports. Other commands start as usual."""
    from termes_ros.cli import processes
    launcher = NodeLauncher(ros_module_env,
                            Path(ros_module_env['ROS_LOG_DIR']).parent / 'node_launcher.log')
    forking = types.SimpleNamespace(**vars(subprocess))
    forking.Popen = launcher.popen
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(processes, 'subprocess', forking)
            yield launcher
    finally:
        launcher.close()


def _is_ros_name(name: object) -> bool:
    return isinstance(name, str) and name.partition('.')[0] in ROS_PACKAGES


def _imports_ros(module: types.ModuleType) -> bool:
    """Whether a module-level name of ``module`` is rclpy, termes_msgs or needs_ros, or comes
    from them."""
    for value in vars(module).values():
        name = value.__name__ if isinstance(value, types.ModuleType) else getattr(
            value, '__module__', None)
        if name == 'needs_ros' or _is_ros_name(name):
            return True
    return False


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``ros`` every test that uses a ROS fixture or whose module imports ROS."""
    for item in items:
        module = getattr(item, 'module', None)
        if (ROS_FIXTURES.intersection(getattr(item, 'fixturenames', ()))
                or (module is not None and _imports_ros(module))):
            item.add_marker(pytest.mark.ros)


class _RosImportRefused(MetaPathFinder):
    """Refuses to import rclpy and termes_msgs, saying which marker is missing."""

    def find_spec(self, name, path=None, target=None):
        if _is_ros_name(name):
            raise ImportError(f'{name} imported by a test not marked ros: give it the ros_env '
                              'fixture (test/conftest.py)', name=name)
        return None


@pytest.fixture(autouse=True)
def _ros_only_when_marked(request: pytest.FixtureRequest,
                          monkeypatch: pytest.MonkeyPatch) -> None:
    """For a test not marked ``ros``: rclpy and termes_msgs cannot be imported while it runs
    (modules imported earlier are taken out of ``sys.modules`` meanwhile, then put back)."""
    if request.node.get_closest_marker('ros') is not None:
        return
    for name in [n for n in sys.modules if _is_ros_name(n)]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, 'meta_path', [_RosImportRefused(), *sys.meta_path])
