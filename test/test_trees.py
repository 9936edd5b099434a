"""Spanning trees: every kind spans the grid, is rooted where asked and is seeded."""

import random

import networkx as nx
import numpy as np
import pytest

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.markers import tree_score
from termes_ros.planning.structure import random_structure
from termes_ros.planning.trees import (TREE_KINDS, RootedTree, _sorted_edges, build_tree,
                                       kruskal, orient, prim)
from termes_ros.planning.workspace import Workspace


@pytest.fixture
def ws():
    return Workspace(random_structure(5, 6, 4, 0.3, np.random.default_rng(7)))


@pytest.mark.parametrize('kind', TREE_KINDS)
def test_every_kind_is_a_spanning_tree_of_the_grid(ws, kind):
    tree = build_tree(ws, kind, seed=3)
    g = nx.Graph(tree.edges())
    assert g.number_of_nodes() == ws.n and nx.is_tree(g)
    assert all(ws.graph.has_edge(a, b) for a, b in tree.edges())
    assert tree.root == ws.corner_id() and tree.parent[tree.root] == -1


@pytest.mark.parametrize('kind', TREE_KINDS)
def test_seeded_and_rooted(ws, kind):
    root = (0, 3)
    a = build_tree(ws, kind, seed=5, root=root)
    b = build_tree(ws, kind, seed=5, root=root)
    assert a.parent == b.parent and a.root == ws.cell_id(*root)


def test_mst_minimises_height_differences(ws):
    tree = build_tree(ws, 'mst', seed=1)
    h = ws.target_flat
    weight = sum(abs(h[a] - h[b]) for a, b in tree.edges())
    g = nx.Graph()
    g.add_weighted_edges_from((a, b, abs(h[a] - h[b])) for a, b in ws.edges)
    assert weight == nx.minimum_spanning_tree(g).size(weight='weight')


def test_rbr_rows_hang_off_column_zero():
    ws = Workspace([[1, 2], [3, 4]], pad=1)
    tree = build_tree(ws, 'rbr')
    for v, p in enumerate(tree.parent):
        r, c = ws.cell_of(v)
        if c > 0:
            assert p == ws.cell_id(r, c - 1)
        elif r > 0:
            assert p == ws.cell_id(r - 1, 0)


def test_rmst_is_no_worse_than_its_first_draws(ws):
    edges = _sorted_edges(ws, np.random.default_rng(4), reweight=True)
    kruskal_draw = orient(ws.n, kruskal(ws.n, edges), 0)
    prim_draw = prim(ws, 0, random.Random(4), reweight=True)
    score = tree_score(build_tree(ws, 'rmst', seed=4), ws.target_flat)
    assert score <= tree_score(kruskal_draw, ws.target_flat)
    assert score <= tree_score(prim_draw, ws.target_flat)


def test_rooted_tree_helpers():
    #   0 - 1 - 2
    #       |
    #       3
    tree = RootedTree([-1, 0, 1, 1], 0)
    assert tree.children == [[1], [2, 3], [], []]
    assert tree.depth == [0, 1, 2, 2]
    assert tree.preorder == [0, 1, 2, 3]
    assert tree.path_from_root(3) == [0, 1, 3]
    assert tree.is_ancestor(1, 3) and tree.is_ancestor(0, 2)
    assert not tree.is_ancestor(2, 3) and not tree.is_ancestor(3, 3)


def test_unknown_kind_raises_input_error(ws):
    with pytest.raises(TermesInputError, match='unknown tree kind'):
        build_tree(ws, 'oak')
