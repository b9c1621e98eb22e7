"""The geotagged aerial database: positions, descriptors and a spatial index."""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from ._validate import check_finite, float_array
from .errors import CvgraphError

CHUNK = 1 << 16  # rows per pass when checking and measuring the descriptors
# Queries of fewer points go to the KD-tree (the walks' bookkeeping costs
# about what a few tree descents do).
WALK_MIN = 16


class AerialMap:
    """Geotags ``xy (N, 2)`` in metres and descriptors ``(N, D)``, one row per image.

    Descriptors keep their floating dtype (float32 is the norm; float16 halves
    a large map's memory and is computed in float32); distances are
    accumulated in that dtype and returned as float64. Writable inputs are
    copied; read-only ones (e.g. a read-only memory map) are used in place. A
    KD-tree over the geotags answers "which aerial image is nearest to each of
    these points".
    """

    def __init__(self, xy: object, descriptors: object) -> None:
        xy_arr = float_array(xy, "AerialMap.xy", ndim=2)
        if xy_arr.shape[1] != 2 or xy_arr.shape[0] == 0:
            raise CvgraphError(
                f"AerialMap.xy: expected shape (N, 2) with N ≥ 1, got {xy_arr.shape}"
            )
        desc = np.asarray(descriptors)
        if not np.issubdtype(desc.dtype, np.floating):
            raise CvgraphError(
                f"AerialMap.descriptors: expected a float array, got dtype {desc.dtype}"
            )
        if desc.ndim != 2 or desc.shape[1] == 0:
            raise CvgraphError(
                f"AerialMap.descriptors: expected shape (N, D), got {desc.shape}"
            )
        if desc.shape[0] != xy_arr.shape[0]:
            raise CvgraphError(
                f"AerialMap: {xy_arr.shape[0]} geotags but {desc.shape[0]} descriptors"
            )
        if desc.dtype not in (np.float16, np.float32, np.float64):
            desc = desc.astype(np.float32)
        # The map never flips the caller's flags, and a caller writing to their
        # array afterwards cannot change the map: a writable array is copied,
        # a read-only one (a memory map, say) is kept as it is.
        self.xy = np.array(xy_arr, dtype=np.float64, order="C")
        self.xy.setflags(write=False)
        if desc.flags.writeable or not desc.flags.c_contiguous:
            desc = np.array(desc, order="C")
            desc.setflags(write=False)
        self.descriptors = desc
        self.sq_norms = np.empty(len(desc))
        for start in range(0, len(desc), CHUNK):  # a memory map is read once
            block = desc[start : start + CHUNK]
            check_finite(block, "AerialMap.descriptors", offset=start)
            if block.dtype != self.compute_dtype:
                block = block.astype(self.compute_dtype)
            self.sq_norms[start : start + CHUNK] = np.einsum(
                "ij,ij->i", block, block, dtype=np.float64
            )
        self.sq_norms.setflags(write=False)
        self._tree = cKDTree(self.xy)
        self._walks = None  # built on the first nearest_index (False: none)

    def __len__(self) -> int:
        return self.xy.shape[0]

    def __repr__(self) -> str:
        return f"AerialMap(N={len(self)}, D={self.dim}, dtype={self.descriptors.dtype})"

    @property
    def compute_dtype(self) -> np.dtype:
        """The dtype distances are computed in: the descriptors' own, or
        float32 for float16 storage (half the memory, single-precision sums)."""
        d = self.descriptors.dtype
        return np.dtype(np.float32) if d == np.float16 else d

    @property
    def dim(self) -> int:
        """Descriptor dimension D."""
        return self.descriptors.shape[1]

    @cached_property
    def span(self) -> np.ndarray:
        """The width and height (m) of the geotags' bounding box (``xy`` is
        read-only, so it is computed once)."""
        span = np.ptp(self.xy, axis=0)
        span.setflags(write=False)
        return span

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the aerial image nearest each point ``(M, 2)``, and its distance."""
        dist, idx = self._tree.query(points)
        return idx, dist

    def nearest_index(self, points: np.ndarray) -> np.ndarray:
        """Index of the aerial image nearest each point ``(M, 2)`` — what
        ``nearest`` gives. Answered by walks on local Delaunay triangulations
        (``cvgraph_pf.nearest``: a few steps a point instead of a tree descent)
        where numba is installed, else by the KD-tree."""
        if len(points) < WALK_MIN:
            return self._tree.query(points)[1]
        if self._walks is None:
            from .nearest import BLOCK_SPACINGS, LocalWalks, walk_kernel

            if walk_kernel() is None:
                self._walks = False
            else:
                sample = self.xy[:: max(1, len(self) // 2000)]
                k = min(2, len(self))
                gaps = self._tree.query(sample, k=k)[0]
                spacing = float(np.median(gaps[:, -1])) if k > 1 else 1.0
                block = BLOCK_SPACINGS * max(spacing, 1e-3)
                self._walks = LocalWalks(self.xy, self._tree, block)
        if self._walks is False:
            return self._tree.query(points)[1]
        return self._walks.query(points)

    def within(self, point: np.ndarray, radius: float) -> np.ndarray:
        """Indices of the aerial images within ``radius`` metres of ``point``."""
        return np.asarray(self._tree.query_ball_point(point, radius), dtype=np.intp)

    def check_query(self, q: object, name: str = "query") -> np.ndarray:
        """``q`` as a 1-D descriptor of this map's dimension (NaN allowed: the filter
        treats a NaN query as a step without evidence)."""
        arr = np.asarray(q)
        if arr.dtype.kind != "f":
            raise CvgraphError(f"{name}: expected a float descriptor, got {arr.dtype}")
        if arr.shape != (self.dim,):
            raise CvgraphError(
                f"{name}: expected a descriptor of shape ({self.dim},), got {arr.shape}"
            )
        return arr
