"""``termes bench peers``: one row measured by the verb's core agrees with the data file."""

from __future__ import annotations

import re

from termes_ros.cli.bench_peers import judge, load_peers, measure_row
from termes_ros.planning.plan import ADD
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import DAG, make_schedule
from termes_ros.planning.simulate import simulate
from termes_ros.planning.site import LAM_SITE
from termes_ros.planning.timing import replay


def test_a_row_is_reramps_figures_beside_refereed_termes_plans():
    data = load_peers()
    row = measure_row(data, 'column', '10x10', seeds=2, flips=0, makespan_flips=20)
    figures = data['results']['entry_time_2']['column']['10x10']
    assert (row.robots, row.reramp_ops, row.reramp_makespan) == (
        figures['robots'], figures['block_operations'], figures['makespan'])
    labels = [c.label for c in row.candidates]
    assert labels[::2] == ['ramps seed 0', 'ramps seed 1', 'rays'] and labels[-1] == 'mst'
    for seed, label in enumerate(labels[1:4:2]):  # the makespan search starts on either tree
        assert re.fullmatch(f'(ramps|rays) seed {seed} makespan 20 flips', label), label
    assert not row.invalid
    site = LAM_SITE.on_grid((10, 10), 0)
    grid = data['grids']['10x10']['column']
    for candidate in row.candidates:
        if candidate.problem is not None:
            assert candidate.problem.startswith('off the lam site')
            continue
        plan = candidate.plan
        assert plan.target == grid and simulate(plan, site).ok
        schedule = make_schedule(plan, row.robots, DAG)
        assert schedule.makespan == candidate.makespan
        assert replay(plan, schedule.timed, row.robots, collisions=True).ok
    best = row.best
    assert best.makespan == min(c.makespan for c in row.candidates if c.problem is None)
    assert sum(s.op == ADD for s in best.plan.steps) - sum(
        s.op != ADD for s in best.plan.steps) == figures['blocks']


def test_a_plan_that_leaves_the_site_drops_out_and_a_broken_one_is_invalid():
    data = load_peers()
    grid = data['grids']['10x10']['four_towers']
    site = LAM_SITE.on_grid((10, 10), 0)
    rays = make_plan(grid, pad=0, tree='rays')
    verdict = judge('rays', rays, site, 4)
    assert not simulate(rays, site).ok  # rays builds on the ring here (docs/peers.md)
    assert verdict.problem.startswith('off the lam site') and not verdict.invalid
    ramps = make_plan(grid, pad=0, site=LAM_SITE)
    broken = make_plan(grid, pad=0, site=LAM_SITE)
    broken.steps = broken.steps[:-1]
    assert judge('ramps', ramps, site, 4).problem is None
    verdict = judge('ramps', broken, site, 4)
    assert verdict.invalid and verdict.problem.startswith('failed the simulator')
