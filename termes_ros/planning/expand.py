"""Expansion of markers into steps: every wave executed in level order.

Add wave: for levels l = 0, 1, ... add a block to every node X with ``lo(X) <= l < hi(X)``,
deepest nodes first. Remove wave: for levels l from the top down, remove a block from every X
with ``lo(X) < l <= hi(X)``, shallowest first (the time reversal of an add wave). The DP's
conditions S1, S2, S2', S3 make every such step legal (:mod:`termes_ros.planning.markers`).
O(steps log steps + n * waves).
"""

from __future__ import annotations

from termes_ros.planning.plan import ADD, REMOVE, Step
from termes_ros.planning.trees import RootedTree
from termes_ros.planning.workspace import Workspace


def expand_steps(ws: Workspace, tree: RootedTree, markers: list[list[int]]) -> list[Step]:
    """The steps of the plan given by global ``markers`` on ``tree``, in execution order.

    A step on ``x`` walks the tree path from the root to ``parent(x)``; the path is empty
    when ``x`` is the root (the robot acts from the ground). When the tree's root is the
    virtual ground node (id ``ws.n``), paths start at each cell's own entry.
    """
    depth = tree.depth
    keys = []
    for v, m in enumerate(markers[:ws.n]):
        for w in range(1, len(m)):
            a, b = m[w - 1], m[w]
            if a < b:
                if not w & 1:
                    raise ValueError(f'node {v} rises in remove wave {w}')
                keys.extend((w, level, -depth[v], v) for level in range(a, b))
            elif a > b:
                if w & 1:
                    raise ValueError(f'node {v} falls in add wave {w}')
                keys.extend((w, -level, depth[v], v) for level in range(b + 1, a + 1))
    keys.sort()
    cells = [ws.cell_of(i) for i in range(ws.n)]
    paths: dict[int, tuple[tuple[int, int], ...]] = {-1: (), ws.n: ()}
    steps = []
    for k, (w, _, _, v) in enumerate(keys):
        p = tree.parent[v]
        path = paths.get(p)
        if path is None:
            path = _path(tree.parent, p, cells, paths)
        steps.append(Step(k, w, ADD if w & 1 else REMOVE, cells[v], path))
    return steps


def _path(parent: list[int], v: int, cells: list[tuple[int, int]],
          memo: dict[int, tuple[tuple[int, int], ...]]) -> tuple[tuple[int, int], ...]:
    """Cells from the root to ``v``, sharing the memoised paths of ``v``'s ancestors."""
    chain = []
    while v not in memo:
        chain.append(v)
        v = parent[v]
    path = memo[v]
    for u in reversed(chain):
        path = path + (cells[u],)
        memo[u] = path
    return path
