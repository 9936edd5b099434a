"""Property-based: every plan on every tree kind passes the simulator, score == steps."""

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from termes_ros.planning.markers import TreeDP
from termes_ros.planning.planner import make_plan
from termes_ros.planning.simulate import simulate
from termes_ros.planning.trees import ROOTED_KINDS, TREE_KINDS, build_tree
from termes_ros.planning.workspace import Workspace


@st.composite
def structures(draw, max_side=12, max_height=10):
    rows = draw(st.integers(1, max_side))
    cols = draw(st.integers(1, max_side))
    top = draw(st.integers(0, max_height))
    empty = draw(st.floats(0.0, 0.9))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    heights = rng.integers(0, top + 1, size=(rows, cols))
    return np.where(rng.random((rows, cols)) < empty, 0, heights)


@pytest.mark.parametrize('kind', TREE_KINDS)
@settings(max_examples=20, deadline=None)
@given(structure=structures(), seed=st.integers(0, 1000))
def test_every_plan_is_legal_and_scored(kind, structure, seed):
    plan = make_plan(structure, tree=kind, seed=seed)
    result = simulate(plan)
    assert result.ok, result.error
    assert plan.score == len(plan.steps) == plan.stats()['steps']
    assert np.array_equal(result.heights, np.pad(structure, plan.pad))
    assert len(plan.steps) >= int(np.sum(structure))
    ws = Workspace(structure)
    tree = build_tree(ws, kind, seed=seed)
    markers = TreeDP(ws.target_flat, tree.parent, tree.root).global_markers()
    assert plan.score == sum(abs(m[w] - m[w - 1]) for m in markers for w in range(1, len(m)))


@settings(max_examples=15, deadline=None)
@given(structure=structures(max_side=6, max_height=6), data=st.data())
def test_any_border_root_and_larger_padding(structure, data):
    ws = Workspace(structure)
    pad = ws.pad + data.draw(st.integers(0, 2))
    rows, cols = ws.rows + 2 * (pad - ws.pad), ws.cols + 2 * (pad - ws.pad)
    border = [(r, c) for r in range(rows) for c in range(cols)
              if r in (0, rows - 1) or c in (0, cols - 1)]
    root = data.draw(st.sampled_from(border))
    plan = make_plan(structure, tree=data.draw(st.sampled_from(ROOTED_KINDS)), pad=pad, root=root)
    assert plan.entries == [root]
    assert all(s.path[0] == root if s.path else s.cell == root for s in plan.steps)
    assert simulate(plan).ok


def test_steps_walk_to_the_parent_of_their_cell():
    plan = make_plan([[3, 0, 2], [1, 4, 0]], tree='rbr')
    parent = plan.parent_map()
    for step in plan.steps:
        if step.path:
            assert step.path[-1] == parent[step.cell]
            assert all(parent[b] == a for a, b in zip(step.path, step.path[1:]))


def test_empty_structure_has_an_empty_plan():
    plan = make_plan([[0, 0]])
    assert plan.steps == [] and simulate(plan).ok
