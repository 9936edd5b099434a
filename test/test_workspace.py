"""Workspace: padding, ids, neighbours, border and root checks."""

import networkx as nx
import numpy as np
import pytest

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.workspace import Workspace, default_pad


def test_default_pad_is_max_height():
    assert default_pad(np.array([[0, 3], [2, 1]])) == 3
    assert default_pad(np.zeros((2, 2), dtype=int)) == 0


def test_padded_target_and_ids():
    ws = Workspace([[1, 2], [3, 0]], pad=2)
    assert (ws.rows, ws.cols, ws.n) == (6, 6, 36)
    assert ws.target[2, 2] == 1 and ws.target[3, 2] == 3
    assert ws.target.sum() == 6 and ws.target[:2].sum() == 0
    assert ws.target_flat[ws.cell_id(2, 3)] == 2
    assert ws.cell_of(ws.cell_id(4, 5)) == (4, 5)


def test_neighbors_and_graph_match_grid():
    ws = Workspace([[1, 0, 2]], pad=1)
    assert sorted(ws.neighbors(0)) == [1, ws.cols]
    assert len(ws.neighbors(ws.cell_id(1, 2))) == 4
    assert nx.is_isomorphic(ws.graph, nx.grid_2d_graph(ws.rows, ws.cols))
    assert len(ws.edges) == ws.graph.number_of_edges()


def test_border_and_root():
    ws = Workspace([[1]], pad=1)
    assert ws.border_ids() == [0, 1, 2, 3, 5, 6, 7, 8]
    assert ws.root_id(None) == ws.corner_id() == 0
    assert ws.root_id((2, 1)) == 7
    with pytest.raises(TermesInputError, match='border'):
        ws.root_id((1, 1))
    with pytest.raises(TermesInputError, match='outside'):
        ws.root_id((5, 0))


@pytest.mark.parametrize('bad', [[[1, -1]], [[1.5]], [1, 2], [], [['a']]])
def test_bad_structures_raise_input_error(bad):
    with pytest.raises(TermesInputError):
        Workspace(bad)


def test_bad_pad_raises_input_error():
    with pytest.raises(TermesInputError, match='pad'):
        Workspace([[1]], pad=-1)
