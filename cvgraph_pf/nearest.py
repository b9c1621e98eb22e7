"""Exact nearest aerial image of many points, by grid cells.

A KD-tree answers each point on its own (≈ 0.6 µs a point here), while a
filter's particles crowd into a few square metres. ``CellIndex`` keeps, for
every grid cell a query has visited, the images that can be nearest to any
point of that cell — by the triangle inequality, those within d₀ + 2h of the
cell's centre, d₀ the centre's nearest-image distance and h the cell's half
diagonal — found once with the KD-tree. A query is then one gather and one
argmin over a few candidates per point; a cell with too many candidates (far
from every image) is answered by the KD-tree. The answer is the KD-tree's
(ties between exactly equidistant images aside).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

OFFSET = 1 << 30  # cell coordinates shifted to be non-negative in the key


class CellIndex:
    """Nearest-image lookups for ``xy (N, 2)`` (with its ``tree``), in cells
    of ``cell`` metres, at most ``max_candidates`` images a cell."""

    def __init__(
        self, xy: np.ndarray, tree: cKDTree, cell: float, max_candidates: int = 24
    ) -> None:
        self.tree, self.cell, self.width = tree, float(cell), int(max_candidates)
        # A sentinel image at infinity pads the candidate rows; x and y apart,
        # since gathering scalars is several times quicker than gathering rows.
        self._x = np.r_[xy[:, 0], np.inf]
        self._y = np.r_[xy[:, 1], np.inf]
        self._sentinel = len(xy)
        self._rows: dict[int, int] = {}
        self._cand = np.full((64, self.width), self._sentinel, dtype=np.intp)
        self._ok = np.zeros(64, dtype=bool)
        self._count = np.zeros(64, dtype=np.intp)  # real candidates per row
        self._used = 0

    def query(self, points: np.ndarray) -> np.ndarray:
        """The index of the image nearest each point ``(M, 2)``."""
        pts = np.asarray(points, dtype=np.float64)
        ij = np.floor(pts / self.cell).astype(np.int64) + OFFSET
        keys = ij[:, 0] * (2 * OFFSET) + ij[:, 1]
        uniq, inverse = np.unique(keys, return_inverse=True)
        rows = np.empty(len(uniq), dtype=np.intp)
        for n, key in enumerate(uniq.tolist()):
            row = self._rows.get(key)
            rows[n] = self._add(key) if row is None else row
        per_point = rows[inverse.reshape(-1)]
        # Only as many columns as the fullest cell visited: the rest is padding.
        width = max(1, int(self._count[rows].max()))
        cand = self._cand[per_point, :width]
        dx = self._x[cand] - pts[:, :1]
        dy = self._y[cand] - pts[:, 1:]
        best = cand[np.arange(len(pts)), (dx * dx + dy * dy).argmin(axis=1)]
        far = ~self._ok[per_point]
        if far.any():
            best[far] = self.tree.query(pts[far])[1]
        return best

    def _add(self, key: int) -> int:
        ix, iy = divmod(key, 2 * OFFSET)
        centre = (np.array([ix, iy], dtype=np.float64) - OFFSET + 0.5) * self.cell
        d0 = float(self.tree.query(centre)[0])
        reach = d0 + self.cell * np.sqrt(2.0) + 1e-9 * max(1.0, d0)
        found = self.tree.query_ball_point(centre, reach)
        if self._used == len(self._cand):  # grow by doubling
            self._cand = np.vstack(
                [self._cand, np.full_like(self._cand, self._sentinel)]
            )
            self._ok = np.r_[self._ok, np.zeros(len(self._ok), dtype=bool)]
            self._count = np.r_[self._count, np.zeros(len(self._count), np.intp)]
        row = self._used
        if len(found) <= self.width:
            self._cand[row, : len(found)] = found
            self._ok[row] = True
            self._count[row] = len(found)
        self._used += 1
        self._rows[key] = row
        return row
