"""Shared pytest fixtures.

Every test that touches DDS gets a localhost-only discovery range and a ROS domain id of its own,
so tests never talk to each other or to anything off this machine. Set TERMES_TEST_DOMAIN_BASE to
move the whole range (parallel runs on one machine must not share a base).
"""

from __future__ import annotations

import itertools
import os
import sys

import pytest

_DOMAIN_BASE = int(os.environ.get('TERMES_TEST_DOMAIN_BASE', '100'))
_DOMAIN_SLOTS = 30
_next_slot = itertools.count()


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Environment for ROS processes of one test: LOCALHOST discovery, a test-unique domain.

    Also applied to this process (``os.environ``) for the duration of the test, and returned as
    a full environment dict to pass to subprocesses.
    """
    domain = _DOMAIN_BASE + next(_next_slot) % _DOMAIN_SLOTS
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    env = dict(os.environ)
    env['PYTHON'] = sys.executable
    return env
