"""Exact nearest aerial image of many points, by grid cells.

A KD-tree answers each point on its own (≈ 0.27 µs a point on the toy
drive), while a filter's particles crowd into a few square metres.
``CellIndex`` keeps, for every grid cell near where queries have been, the
images that can be nearest to any point of that cell — by the triangle
inequality, those within d₀ + 2h of the cell's centre, d₀ the centre's
nearest-image distance and h the cell's half diagonal. Cells are built a
block of ``block × block`` at a time, for all of a query's new blocks at
once with one KD-tree query, since a drive reaches a few new cells every
step and building them one call at a time cost about what the lookups
saved. Each cell is rasterised into ``k × k`` squares (8 × 8): a square
whose four corners have one and the same nearest image (each strictly
nearer it than to any other) lies wholly inside that image's Voronoi
region, since the region is convex, so every point in it gets that image by
one lookup. A point in any other square takes an argmin over its cell's few
candidates; a cell with too many candidates (far from every image) is
answered by the KD-tree. The answer is the KD-tree's (ties between exactly
equidistant images aside).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

OFFSET = 1 << 30  # block coordinates shifted to be non-negative in the key
MIXED = -1  # a raster square that more than one image's region reaches
SLOT_BITS = 12  # blocks a direct-mapped table remembers (at most)
HASH = np.uint64(0x9E3779B97F4A7C15)  # Fibonacci hashing of the block keys


class CellIndex:
    """Nearest-image lookups for ``xy (N, 2)`` (with its ``tree``), in cells
    of ``cell`` metres rasterised ``k × k`` and built ``block × block`` at a
    time, at most ``max_candidates`` images a cell."""

    def __init__(
        self,
        xy: np.ndarray,
        tree: cKDTree,
        cell: float,
        max_candidates: int = 24,
        k: int = 8,
        block: int = 8,
    ) -> None:
        self.tree, self.cell, self.width = tree, float(cell), int(max_candidates)
        self.k, self._sub, self.block = int(k), self.cell / int(k), int(block)
        # A sentinel image at infinity pads the candidate rows (the KD-tree's
        # own index for "no neighbour"); x and y apart, since gathering
        # scalars is several times quicker than gathering rows.
        self._x = np.r_[xy[:, 0], np.inf]
        self._y = np.r_[xy[:, 1], np.inf]
        self._sentinel = len(xy)
        grid = np.arange(self.k + 1) * self._sub
        self._corners = np.stack(np.meshgrid(grid, grid, indexing="ij"), -1)
        self._corners = self._corners.reshape(-1, 2)
        local = np.arange(self.block)
        self._local = np.stack(np.meshgrid(local, local, indexing="ij"), -1)
        self._local = self._local.reshape(-1, 2)
        self._blocks: dict[int, int] = {}  # block key -> its first cell row
        cells = 16 * self.block * self.block
        self._cand = np.full((cells, self.width), self._sentinel, dtype=np.intp)
        # Candidates per row; 0 for a cell with too many (the KD-tree's), since
        # every other cell holds at least the image nearest its centre.
        self._count = np.zeros(cells, dtype=np.intp)
        self._label = np.full((cells, self.k * self.k), MIXED, dtype=np.int32)
        self._used = 0
        self._slot_key = np.full(1 << SLOT_BITS, -1, dtype=np.int64)  # no key is -1
        self._slot_row = np.zeros(1 << SLOT_BITS, dtype=np.intp)

    def query(self, points: np.ndarray) -> np.ndarray:
        """The index of the image nearest each point ``(M, 2)``."""
        pts = np.asarray(points, dtype=np.float64)
        corner = np.floor(pts / self.cell)
        ij = corner.astype(np.int64)
        blk = ij // self.block
        local = ij - blk * self.block
        blk += OFFSET
        keys = blk[:, 0] * (2 * OFFSET) + blk[:, 1]
        per_point = self._rows_of(keys)
        per_point += local[:, 0] * self.block + local[:, 1]
        uv = np.floor((pts - corner * self.cell) / self._sub).astype(np.intp)
        np.minimum(uv, self.k - 1, out=uv)  # round-off at a cell's far edge
        np.maximum(uv, 0, out=uv)
        square = (per_point * self.k + uv[:, 0]) * self.k + uv[:, 1]
        best = self._label.reshape(-1)[square].astype(np.intp)
        rest = np.flatnonzero(best == MIXED)
        if len(rest):
            best[rest] = self._by_candidates(pts[rest], per_point[rest])
        return best

    def _rows_of(self, keys: np.ndarray) -> np.ndarray:
        """Each block key's first cell row, built where new: a direct-mapped
        table of recent blocks answers most keys at once, the dictionary the
        rest."""
        slot = (keys.view(np.uint64) * HASH) >> np.uint64(64 - SLOT_BITS)
        slot = slot.astype(np.intp)
        per_point = self._slot_row[slot]
        miss = self._slot_key[slot] != keys
        if miss.any():
            uniq, inverse = np.unique(keys[miss], return_inverse=True)
            rows = np.array([self._blocks.get(k, -1) for k in uniq.tolist()], np.intp)
            new = rows < 0
            if new.any():
                rows[new] = self._add(uniq[new])
            per_point[miss] = rows[inverse.reshape(-1)]
            self._slot_key[slot[miss]] = keys[miss]
            self._slot_row[slot[miss]] = per_point[miss]
        return per_point

    def _by_candidates(self, pts: np.ndarray, per_point: np.ndarray) -> np.ndarray:
        # Only as many columns as the fullest cell: the rest is padding.
        width = max(1, int(self._count[per_point].max()))
        cand = self._cand[per_point, :width]
        dx = self._x[cand] - pts[:, :1]
        dy = self._y[cand] - pts[:, 1:]
        best = cand[np.arange(len(pts)), (dx * dx + dy * dy).argmin(axis=1)]
        far = self._count[per_point] == 0
        if far.any():
            best[far] = self.tree.query(pts[far])[1]
        return best

    def _add(self, keys: np.ndarray) -> np.ndarray:
        """Build every cell of the blocks ``keys`` (new, unique) in one pass;
        each block's first cell row."""
        per_block = self.block * self.block
        n = len(keys) * per_block
        bx, by = np.divmod(keys, 2 * OFFSET)
        first = (np.stack([bx, by], axis=1) - OFFSET) * self.block
        ij = (first[:, None, :] + self._local[None]).reshape(-1, 2)
        origin = ij.astype(np.float64) * self.cell
        centre = origin + 0.5 * self.cell
        # One more neighbour than a cell may hold tells a full cell apart.
        dist, near = self.tree.query(centre, k=self.width + 1)
        reach = dist[:, :1] + self.cell * np.sqrt(2.0)
        reach += 1e-9 * np.maximum(1.0, dist[:, :1])
        inside = dist <= reach
        full = inside[:, -1]
        cand = np.where(inside[:, :-1], near[:, :-1], self._sentinel)
        cand.sort(axis=1)  # ties go to the lowest index; padding stays last
        while self._used + n > len(self._cand):  # grow by doubling
            self._cand = np.vstack(
                [self._cand, np.full_like(self._cand, self._sentinel)]
            )
            self._count = np.r_[self._count, np.zeros_like(self._count)]
            self._label = np.vstack([self._label, np.full_like(self._label, MIXED)])
        rows = np.arange(self._used, self._used + n)
        self._cand[rows] = cand
        self._count[rows] = np.where(full, 0, inside[:, :-1].sum(axis=1))
        ok = ~full
        if ok.any():
            self._label[rows[ok]] = self._raster(origin[ok], rows[ok])
        self._used += n
        starts = rows[::per_block]
        self._blocks.update(zip(keys.tolist(), starts.tolist(), strict=True))
        return starts

    def _raster(self, origin: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """For cells ``rows`` with corners at ``origin (n, 2)``: each square's
        image where its four corners agree strictly, else MIXED."""
        width = max(1, int(self._count[rows].max()))
        cand = self._cand[rows, :width]  # padded with the image at infinity
        # (cell, candidate, corner): reductions run over the candidates.
        dx = (
            self._x[cand][:, :, None]
            - (origin[:, 0, None] + self._corners[:, 0])[:, None, :]
        )
        dy = (
            self._y[cand][:, :, None]
            - (origin[:, 1, None] + self._corners[:, 1])[:, None, :]
        )
        d2 = dx * dx + dy * dy
        nearest = d2 == d2.min(axis=1)[:, None, :]
        alone = nearest.sum(axis=1) == 1  # strictly nearer one image than any other
        best = (nearest * cand[:, :, None]).sum(axis=1)
        at = np.where(alone, best, MIXED).reshape(len(rows), self.k + 1, self.k + 1)
        first = at[:, :-1, :-1]
        pure = (
            (first != MIXED)
            & (first == at[:, 1:, :-1])
            & (first == at[:, :-1, 1:])
            & (first == at[:, 1:, 1:])
        )
        return np.where(pure, first, MIXED).astype(np.int32).reshape(len(rows), -1)
