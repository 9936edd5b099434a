"""Height maps (structures): validation and random instances.

A structure is a 2-D numpy array of non-negative integer tower heights, rows x cols.
"""

from __future__ import annotations

import numpy as np


def random_structure(rows: int, cols: int, max_height: int, p_empty: float,
                     rng: np.random.Generator) -> np.ndarray:
    """A random structure as in the seed's Table 1.

    Each cell is empty with probability ``p_empty``, else its height is uniform in
    ``1..max_height``. Draws exactly two arrays from ``rng`` (the emptiness mask, then the
    heights), so a seeded generator gives the same instances on every machine.
    """
    empty = rng.random((rows, cols)) < p_empty
    heights = rng.integers(1, max_height + 1, size=(rows, cols))
    return np.where(empty, 0, heights).astype(np.int64)
