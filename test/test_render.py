"""Pictures: the PNG files are written, are PNGs, and bad requests are one-line input errors."""

from __future__ import annotations

import numpy as np
import pytest

from termes_ros.cli.main import main
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import write_plan
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import make_schedule, schedule_to_plan
from termes_ros.planning.structure import load_structure
from termes_ros.render import render, render_structure

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def is_png(path) -> bool:
    return path.read_bytes()[:8] == PNG_MAGIC and path.stat().st_size > 5000


def test_render_structure_writes_a_png(tmp_path):
    out = tmp_path / 'castle.png'
    render_structure(load_structure('castle'), out, title='castle')
    assert is_png(out)


def test_render_structure_of_an_empty_grid_and_bad_heights(tmp_path):
    render_structure(np.zeros((3, 4), dtype=int), tmp_path / 'empty.png')
    assert is_png(tmp_path / 'empty.png')
    with pytest.raises(TermesInputError):
        render_structure([1, 2, 3], tmp_path / 'bad.png')


def test_render_tree_and_gantt(tmp_path):
    plan = make_plan(load_structure('cross'))
    sched = schedule_to_plan(plan, make_schedule(plan, 3, 'paper'))
    out = tmp_path / 'all.png'
    render(out, plan.structure, plan=plan, tree=True, gantt=sched, title='cross')
    assert is_png(out)
    with pytest.raises(TermesInputError, match='no schedule'):
        render(tmp_path / 'x.png', plan.structure, gantt=plan)
    with pytest.raises(TermesInputError, match='needs a plan'):
        render(tmp_path / 'x.png', plan.structure, tree=True)


def test_render_cli(tmp_path, capsys):
    plan = make_plan(load_structure('column'))
    plan_file, sched_file = tmp_path / 'p.json', tmp_path / 's.json'
    write_plan(plan, plan_file)
    write_plan(schedule_to_plan(plan, make_schedule(plan, 2, 'dag')), sched_file)
    out = tmp_path / 'out.png'
    assert main(['render', str(plan_file), '--tree', '--gantt', str(sched_file),
                 '-o', str(out)]) == 0
    assert is_png(out)
    assert main(['render', 'column', '-o', str(tmp_path / 'c.png')]) == 0
    assert is_png(tmp_path / 'c.png')
    capsys.readouterr()
    assert main(['render', 'column', '--tree', '-o', str(tmp_path / 'd.png')]) == 2
    assert main(['render', 'column', '-o', str(tmp_path / 'd.jpg')]) == 2
    assert main(['render', 'column', '-o', str(tmp_path / 'no' / 'such' / 'd.png')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith('termes: error: ') for line in err)
