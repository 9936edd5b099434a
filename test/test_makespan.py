"""The makespan objective (planning/makespan.py, ``termes plan --objective makespan``)."""

from __future__ import annotations

import pytest

from termes_ros.cli.bench_peers import load_peers
from termes_ros.cli.main import main
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.makespan import MAKESPAN, rays_on_site
from termes_ros.planning.planner import make_plan
from termes_ros.planning.schedule import DAG, make_schedule
from termes_ros.planning.simulate import simulate
from termes_ros.planning.site import LAM_SITE
from termes_ros.planning.structure import load_structure
from termes_ros.planning.timing import replay
from termes_ros.planning.workspace import Workspace

ROBOTS = 4


def refereed_makespan(plan, robots):
    """The DAG schedule's makespan, after the simulator and the referee said yes."""
    assert simulate(plan).ok
    schedule = make_schedule(plan, robots, DAG)
    assert replay(plan, schedule.timed, robots, collisions=True).ok
    return schedule.makespan


@pytest.fixture(scope='module')
def four_towers():
    """The four towers in ReRamp's 10x10 grid, where the step search's ramps plan is slow."""
    return load_peers()['grids']['10x10']['four_towers']


def test_the_makespan_objective_shortens_the_schedule_and_keeps_the_site(four_towers):
    steps = make_plan(four_towers, pad=0, site=LAM_SITE, search_flips=100)
    fast = make_plan(four_towers, pad=0, site=LAM_SITE, search_flips=100, objective=MAKESPAN,
                     robots=ROBOTS)
    site = LAM_SITE.on_grid((10, 10), 0)
    assert simulate(fast, site).ok
    before, after = refereed_makespan(steps, ROBOTS), refereed_makespan(fast, ROBOTS)
    assert after < before
    search = fast.extra['search']
    assert search['objective'] == MAKESPAN and search['robots'] == ROBOTS
    # the proxy is one of the two list schedules the real scheduler keeps the shorter of
    assert after <= search['best_proxy'] <= search['initial_proxy']


def test_a_heavy_steps_weight_never_adds_steps(four_towers):
    start = make_plan(four_towers, pad=0, site=LAM_SITE)
    heavy = make_plan(four_towers, pad=0, site=LAM_SITE, search_flips=60, objective=MAKESPAN,
                      robots=ROBOTS, steps_weight=1000.0)
    assert len(heavy.steps) <= len(start.steps)
    assert refereed_makespan(heavy, ROBOTS) <= heavy.extra['search']['best_proxy']


def test_open_ground_plans_on_rays_by_default():
    plan = make_plan(load_structure('column'), search_flips=20, objective=MAKESPAN, robots=2)
    assert plan.extra['tree'] == 'rays'
    refereed_makespan(plan, 2)


def test_bad_objective_input_is_one_line(capsys):
    with pytest.raises(TermesInputError, match='objective must be one of'):
        make_plan(load_structure('column'), objective='speed')
    with pytest.raises(TermesInputError, match='steps weight'):
        make_plan(load_structure('column'), objective=MAKESPAN, steps_weight=-1.0)
    for flags in (['--steps-weight', '-1'], ['--robots', '0'], ['--objective', 'speed']):
        with pytest.raises(SystemExit) as exit_info:
            main(['plan', 'column', '--objective', MAKESPAN, *flags])
        assert exit_info.value.code != 0
    assert 'Traceback' not in capsys.readouterr().err


def test_rays_starts_the_search_only_where_it_keeps_the_site():
    grids = load_peers()['grids']
    wide = Workspace(grids['12x12']['castle'], 0, LAM_SITE)
    tight = Workspace(grids['10x10']['four_towers'], 0, LAM_SITE)
    tree = rays_on_site(wide)
    assert tree is not None and tree.root == wide.n
    assert rays_on_site(tight) is None  # a tower next to the ring's cap-0 cells reaches 2
