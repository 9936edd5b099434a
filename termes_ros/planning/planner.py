"""The planner façade: structure -> workspace -> tree -> markers -> steps -> Plan.

This is what the ``termes plan`` command and the planner node call.
"""

from __future__ import annotations

from termes_ros.planning.expand import expand_steps
from termes_ros.planning.markers import TreeDP
from termes_ros.planning.plan import Plan
from termes_ros.planning.trees import RootedTree, build_tree
from termes_ros.planning.workspace import Workspace


def plan_on_tree(ws: Workspace, tree: RootedTree, extra: dict | None = None) -> Plan:
    """The plan the marker DP gives on ``tree`` (score == number of steps)."""
    dp = TreeDP(ws.target_flat, tree.parent, tree.root)
    steps = expand_steps(ws, tree, dp.global_markers())
    if len(steps) != dp.score:
        raise AssertionError(f'tree score {dp.score} != {len(steps)} steps')
    parent = [ws.cell_of(v) + ws.cell_of(p) for v, p in enumerate(tree.parent) if p >= 0]
    return Plan(structure=ws.structure.tolist(), pad=ws.pad, target=ws.target.tolist(),
                entries=[ws.cell_of(tree.root)], parent=parent, steps=steps, score=dp.score,
                extra=dict(extra or {}))


def make_plan(structure: object, tree: str = 'mst', pad: int | None = None, seed: int = 0,
              root: tuple[int, int] | None = None, search_flips: int = 0) -> Plan:
    """Plan the construction of ``structure`` (a matrix of heights) on a ``tree`` of one kind.

    ``pad`` rings of zeros are added (default :func:`~termes_ros.planning.workspace.default_pad`),
    the tree is rooted at ``root`` (a border cell of the padded grid, default the top-left
    corner), every random choice comes from ``seed``. TermesInputError on bad input.
    """
    ws = Workspace(structure, pad)
    rooted = build_tree(ws, tree, seed=seed, root=root)
    return plan_on_tree(ws, rooted, extra={'tree': tree, 'seed': seed})
