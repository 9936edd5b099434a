"""Pictures (PNG, matplotlib Agg): a structure in 3-D, its spanning tree, a schedule's Gantt chart.

Axes-level painters (:func:`draw_bars`, :func:`draw_tree`, :func:`draw_gantt`) do one picture
each; :func:`render_structure` and :func:`render` lay them out and write the file. Importing this
module selects the Agg backend, so it works without a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
import numpy as np  # noqa: E402

from termes_ros.planning.errors import TermesInputError  # noqa: E402
from termes_ros.planning.plan import ADD, REMOVE, Plan  # noqa: E402
from termes_ros.planning.schedule import DAG, schedule_from_plan  # noqa: E402
from termes_ros.planning.timing import duration  # noqa: E402

CMAP = 'viridis'
OP_COLORS = {ADD: '#4c9a2a', REMOVE: '#c0392b'}


def _heights(heights: Any) -> np.ndarray:
    arr = np.asarray(heights)
    if arr.ndim != 2 or arr.size == 0:
        raise TermesInputError('heights to render must be a non-empty 2-D matrix')
    return arr.astype(np.int64)


def draw_bars(ax: Any, heights: Any) -> None:
    """The structure block by block (one cube per block, coloured by level; row 0 at the back)."""
    h = _heights(heights)
    rows, cols = h.shape
    top = max(int(h.max()), 1)
    levels = np.arange(top)
    grid = np.flipud(h).T
    filled = levels[None, None, :] < grid[:, :, None]
    colors = plt.get_cmap(CMAP)((levels + 1) / top)
    faces = np.broadcast_to(colors[None, None, :, :], filled.shape + (4,))
    ax.voxels(filled, facecolors=faces, edgecolor='#222222', linewidth=0.15)
    ax.set_xlim(0, cols)
    ax.set_ylim(0, rows)
    ax.set_zlim(0, top)
    ax.set_box_aspect((cols, rows, max(top, min(rows, cols) / 3)))
    ax.set_xlabel('col')
    ax.set_ylabel('row (0 at the back)')
    ax.set_zlabel('height')
    ax.view_init(elev=35, azim=-60)


def draw_tree(ax: Any, target: Any, parent: list, entries: list[tuple[int, int]]) -> None:
    """The height map with the spanning tree over it (edges child -> parent) and its entries
    (the root, or every entry of a forest hanging off the border)."""
    h = _heights(target)
    image = ax.imshow(h, cmap=CMAP, origin='upper', vmin=0, vmax=max(int(h.max()), 1))
    ax.figure.colorbar(image, ax=ax, shrink=0.8, label='height')
    segments = [((c, r), (pc, pr)) for r, c, pr, pc in parent]
    ax.add_collection(LineCollection(segments, colors='white', linewidths=1.2, alpha=0.9))
    if entries:
        rows, cols = zip(*entries)
        ax.plot(cols, rows, linestyle='none', marker='*', markersize=14 if len(entries) < 8 else 9,
                color='#ff4136', markeredgecolor='black',
                label='root / entry' if len(entries) == 1 else f'{len(entries)} entries')
        ax.legend(loc='upper right', fontsize=8, framealpha=0.8)
    for r, c in zip(*np.nonzero(h)):
        ax.text(c, r, str(h[r, c]), ha='center', va='center', fontsize=6, color='black')
    ax.set_xticks([])
    ax.set_yticks([])


def draw_gantt(ax: Any, plan: Plan) -> None:
    """One row per robot, one bar per step (green add, red remove); batch starts dashed.

    ``plan`` is a scheduled plan (``termes schedule -o``); TermesInputError if it is not.
    """
    sched = schedule_from_plan(plan)
    spans = [(t.robot, t.start, duration(plan.steps[t.step]), plan.steps[t.step].op)
             for t in sched.timed]
    for op, color in OP_COLORS.items():
        for robot in range(sched.robots):
            bars = [(start, length) for r, start, length, o in spans if r == robot and o == op]
            if bars:
                ax.broken_barh(bars, (robot - 0.4, 0.8), facecolors=color, edgecolors='white',
                               linewidth=0.3)
    starts = sorted({min(sched.timed[i].start for i in b) for b in sched.batches or () if b})
    if 1 < len(starts) <= 400:
        ax.vlines(starts, -0.5, sched.robots - 0.5, colors='#888888', linestyles='dashed',
                  linewidth=0.4)
    ax.set_xlim(0, max(sched.makespan, 1))
    ax.set_ylim(sched.robots - 0.5, -0.5)
    ax.set_yticks(range(sched.robots))
    ax.set_yticklabels([f'robot {r}' for r in range(sched.robots)])
    ax.set_xlabel('time (one move, pickup or drop = 1)')
    ghosts = ', ghosts' if sched.rules == DAG and not sched.collisions else ''
    batches = f', {len(sched.batches)} batches' if sched.batches else ''
    ax.set_title(f'{sched.rules} rules{ghosts}, {sched.robots} robots, makespan '
                 f'{sched.makespan}{batches}')
    ax.legend(handles=[Patch(color=c, label=op) for op, c in OP_COLORS.items()],
              loc='lower right', fontsize=8)


def render_structure(heights: Any, path: str | Path, title: str | None = None) -> None:
    """Write a PNG of ``heights`` as 3-D bars (e.g. the finished structure of a team run)."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    draw_bars(ax, heights)
    h = _heights(heights)
    ax.set_title(title or f'{h.shape[0]}x{h.shape[1]}, {int(h.sum())} blocks, '
                 f'max height {int(h.max())}')
    _save(fig, path)


def render(path: str | Path, heights: Any, title: str | None = None, plan: Plan | None = None,
           tree: bool = False, gantt: Plan | None = None) -> None:
    """Write a PNG: 3-D bars of ``heights``, the plan's tree beside them when ``tree`` (needs
    ``plan``), and the Gantt chart of the scheduled plan ``gantt`` underneath."""
    if tree and plan is None:
        raise TermesInputError('drawing the tree needs a plan, not a bare structure')
    panels = 1 + bool(tree)
    fig = plt.figure(figsize=(max(7 * panels, 12 if gantt else 0), 6 + (4 if gantt else 0)))
    grid = fig.add_gridspec(2 if gantt else 1, panels, height_ratios=[3, 2] if gantt else None)
    ax = fig.add_subplot(grid[0, 0], projection='3d')
    draw_bars(ax, heights)
    ax.set_title('structure')
    if tree:
        ax = fig.add_subplot(grid[0, 1])
        draw_tree(ax, plan.target, plan.parent, [tuple(e) for e in plan.entries])
        ax.set_title(f'spanning tree (padded {plan.shape[0]}x{plan.shape[1]})')
    if gantt:
        draw_gantt(fig.add_subplot(grid[1, :]), gantt)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def _save(fig: Any, path: str | Path) -> None:
    try:
        fig.savefig(path, dpi=110, bbox_inches='tight')
    except OSError as exc:
        raise TermesInputError(f'cannot write {path}: {exc.strerror}') from None
    finally:
        plt.close(fig)
