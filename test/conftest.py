"""Shared pytest fixtures.

Every test that touches DDS gets a localhost-only discovery range and a ROS domain id of its own,
so tests never talk to each other or to anything off this machine. Set TERMES_TEST_DOMAIN_BASE to
move the whole range (parallel runs on one machine must not share a base). ROS log files of a test
go to its temporary directory, not ~/.ros.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path
import sys

import pytest

_DOMAIN_BASE = int(os.environ.get('TERMES_TEST_DOMAIN_BASE', '100'))
_DOMAIN_SLOTS = 30
_DOMAIN_BASE_MAX = 232 - _DOMAIN_SLOTS + 1  # 232 is the highest ROS_DOMAIN_ID Fast DDS accepts
if not 0 <= _DOMAIN_BASE <= _DOMAIN_BASE_MAX:
    raise pytest.UsageError(f'TERMES_TEST_DOMAIN_BASE must be in 0..{_DOMAIN_BASE_MAX}')
_next_slot = itertools.count()

# Safety net for a test that touches DDS without ros_env: the whole session stays on localhost
# and inside the range.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN_BASE)


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> dict[str, str]:
    """Environment for ROS processes of one test: LOCALHOST discovery, a test-unique domain.

    Also applied to this process (``os.environ``) for the duration of the test, and returned as
    a full environment dict to pass to subprocesses.
    """
    domain = _DOMAIN_BASE + next(_next_slot) % _DOMAIN_SLOTS
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    env = dict(os.environ)
    env['PYTHON'] = sys.executable
    return env
