"""A short chaos run on a real multi-process team (the test-sized ``termes bench faults``).

Three agents, the planner, the coordinator and the world (both journaling to SQLite) run as
separate processes under every fault of :mod:`termes_ros.cli.chaos` but the full disk (root
only: ``test_faults_processes.py`` has it, and the bench): agent kills, a join, a pause past the
lease, coordinator, world and planner restarts, a torn journal, a second planner and a rogue
participant. The build must complete with the structure's heights on the world topic, no step
executed twice by the world's motions, no traceback in any log and no problem.
"""

from __future__ import annotations

import os
from pathlib import Path
import random

import pytest

from termes_ros.cli.bench_faults import run_line
from termes_ros.cli.chaos import (ChaosRun, executions_off_plan, FILL_DISK, JOIN_AGENT,
                                  KILL_AGENT, PAUSE_AGENT, plan_faults, RESTART_AGENT, ROGUE,
                                  SECOND_PLANNER, TEAR_JOURNAL)
from termes_ros.cli.team_run import TeamOptions
from termes_ros.fleet.world import Motion
from termes_ros.planning.planner import make_plan


def test_plan_faults_never_kills_every_robot_and_pauses_a_survivor() -> None:
    for seed in range(20):
        faults = plan_faults(2, 5, random.Random(seed))
        kills = [f.target for f in faults if f.what == KILL_AGENT]
        assert len(kills) == 1 and [f.what for f in faults].count(JOIN_AGENT) == 1
        assert [f.target for f in faults if f.what == RESTART_AGENT] == kills
        assert [f.target for f in faults if f.what == PAUSE_AGENT] != kills
        assert all(0.1 <= f.share <= 0.85 for f in faults)
        assert {TEAR_JOURNAL, FILL_DISK, SECOND_PLANNER, ROGUE} <= {f.what for f in faults}
    assert FILL_DISK not in {f.what for f in plan_faults(3, 1, random.Random(0), False)}


def test_block_operations_beyond_the_plan_count_as_executed_twice() -> None:
    plan = make_plan([[1]])
    add = next(s for s in plan.steps if s.op == 'add')

    def drop(t: float) -> Motion:
        return Motion('r1', 'drop', add.cell, add.cell, t, t)

    ops = [Motion('r1', 'drop' if s.op == 'add' else 'pick_up', s.cell, s.cell, i, i)
           for i, s in enumerate(plan.steps)]
    assert executions_off_plan(plan, ops) == (0, 0)
    assert executions_off_plan(plan, ops + [drop(99.0)]) == (1, 0)
    assert executions_off_plan(plan, ops[1:]) == (0, 1)


@pytest.mark.slow
def test_team_survives_every_fault(ros_env: dict[str, str], tmp_path: Path) -> None:
    opts = TeamOptions('column', robots=3, domain_id=int(os.environ['ROS_DOMAIN_ID']),
                       move_seconds=0.02, pickup_seconds=0.02, drop_seconds=0.02,
                       timeout=240.0)
    faults = plan_faults(3, 1, random.Random(7), full_disk=False)
    report = ChaosRun(opts, faults, 2.0, tmp_path, None).run()
    text = run_line(report, 1.0) + '\n' + '\n'.join(report.events)
    injected = ' | '.join(report.events)
    for what in (KILL_AGENT, RESTART_AGENT, JOIN_AGENT, PAUSE_AGENT, 'resume agent',
                 'kill coordinator', 'restart coordinator', TEAR_JOURNAL, 'kill world',
                 'restart world', 'kill planner', 'restart planner', SECOND_PLANNER, ROGUE):
        assert what in injected, text
    assert report.ok, text
    assert report.completed and report.steps_done == report.steps_total > 0, text
