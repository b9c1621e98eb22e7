"""Exact nearest aerial image of many points, by walks on local triangulations.

A KD-tree answers each point on its own (≈ 0.4 µs a point), while a filter's
particles crowd into a few square metres and move a little each step.
``LocalWalks`` cuts the plane into square blocks of side ``L`` and, the first
time a point lands in a block, triangulates (Delaunay) the images within
``R = L/√2 + L/2`` of the block's centre. A walk on that triangulation moves
from its current image to whichever neighbour is nearer the point until none
is; on a Delaunay triangulation that image is the nearest of the disc's
images. It is the nearest of the whole map when its distance is at most
``R − |q − c|`` (every image outside the disc is farther than that from the
point ``q``); otherwise — a point far from every image — and for a block that
cannot be triangulated (fewer than three images, or all on a line), the
KD-tree answers. Each walk starts where the previous point's ended, so a
cloud costs a few steps a point. Exact ties go to the lowest index, as do
coincident images (which the triangulation keeps as one).

The walk is compiled by numba where numba is installed; without it
``AerialMap.nearest_index`` is the KD-tree's (the same answers).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

OFFSET = 1 << 30  # block coordinates shifted to be non-negative in the key
BLOCK_SPACINGS = 128  # a block's side in median nearest-image spacings
FEW_BLOCKS = 4  # blocks found by comparison before sorting the points' keys
NO_BLOCK = -1  # a block the walk cannot answer (the KD-tree does)


@functools.cache
def walk_kernel():
    """The compiled walk, or None without numba."""
    try:
        import numba
    except ImportError:
        return None

    @numba.njit(cache=True, nogil=True)
    def walk(pts, block_of, start, cx, cy, radius, vx, vy, vg, ptr, nbr, tptr, twin,
             gx, gy, out):  # fmt: skip
        prev = -1
        cur = -1
        for i in range(pts.shape[0]):
            b = block_of[i]
            if b < 0:
                out[i] = -1
                continue
            if b != prev:
                if prev >= 0:
                    start[prev] = cur
                cur = start[b]
                prev = b
            px = pts[i, 0]
            py = pts[i, 1]
            dx = vx[cur] - px
            dy = vy[cur] - py
            best = dx * dx + dy * dy
            while True:  # to the neighbour nearest the point while one is nearer
                nxt = -1
                g = vg[cur]
                for j in range(ptr[cur], ptr[cur + 1]):
                    n = nbr[j]
                    dx = vx[n] - px
                    dy = vy[n] - py
                    d = dx * dx + dy * dy
                    if d < best:
                        best = d
                        nxt = n
                    elif d == best and vg[n] < g:  # on the last pass: a tie
                        g = vg[n]
                if nxt < 0:
                    break
                cur = nxt
            for j in range(tptr[cur], tptr[cur + 1]):  # images the mesh merged
                t = twin[j]
                dx = gx[t] - px
                dy = gy[t] - py
                d = dx * dx + dy * dy
                if d < best or (d == best and t < g):
                    best = d
                    g = t
            ex = px - cx[b]
            ey = py - cy[b]
            room = radius - np.sqrt(ex * ex + ey * ey)
            out[i] = g if room > 0.0 and best <= room * room else -1
        if prev >= 0:
            start[prev] = cur

    return walk


class _Pool:
    """A growable 1-D array (capacity doubling): ``append`` returns the offset."""

    def __init__(self, dtype) -> None:
        self._a = np.zeros(1024, dtype=dtype)
        self.n = 0

    def append(self, values: np.ndarray) -> int:
        at, end = self.n, self.n + len(values)
        if end > len(self._a):
            grown = np.zeros(max(end, 2 * len(self._a)), dtype=self._a.dtype)
            grown[: self.n] = self._a[: self.n]
            self._a = grown
        self._a[at:end] = values
        self.n = end
        return at

    @property
    def array(self) -> np.ndarray:
        return self._a


class LocalWalks:
    """Nearest-image lookups for ``xy (N, 2)`` (with its ``tree``) by walks on
    the triangulations of blocks of ``block`` metres, built on first visit."""

    def __init__(self, xy: np.ndarray, tree: cKDTree, block: float) -> None:
        self.tree, self.block = tree, float(block)
        self.radius = self.block * (np.sqrt(0.5) + 0.5)
        self._x = np.ascontiguousarray(xy[:, 0])
        self._y = np.ascontiguousarray(xy[:, 1])
        self._blocks: dict[int, int] = {}  # block key -> block id (or NO_BLOCK)
        self._start = _Pool(np.intp)  # per block: the vertex a walk starts from
        self._cx, self._cy = _Pool(np.float64), _Pool(np.float64)
        # Per vertex of every block: coordinates, image, neighbours, merged twins.
        self._vx, self._vy = _Pool(np.float64), _Pool(np.float64)
        self._vg = _Pool(np.intp)
        self._ptr, self._nbr = _Pool(np.intp), _Pool(np.intp)
        self._tptr, self._twin = _Pool(np.intp), _Pool(np.intp)
        self._ptr.append(np.zeros(1, np.intp))
        self._tptr.append(np.zeros(1, np.intp))
        self._walk = walk_kernel()

    def query(self, points: np.ndarray) -> np.ndarray:
        """The index of the image nearest each point ``(M, 2)``."""
        pts = np.ascontiguousarray(points, dtype=np.float64)
        ij = np.floor(pts / self.block).astype(np.int64) + OFFSET
        keys = ij[:, 0] * (2 * OFFSET) + ij[:, 1]
        block_of = np.empty(len(keys), dtype=np.intp)
        rest = keys
        for _ in range(FEW_BLOCKS):  # a cloud lies in a block or two
            if not len(rest):
                break
            key = rest[0]
            block_of[keys == key] = self._block_id(int(key))
            rest = rest[rest != key]
        if len(rest):  # points spread over many blocks
            uniq, inverse = np.unique(keys, return_inverse=True)
            ids = np.array([self._block_id(k) for k in uniq.tolist()], np.intp)
            block_of = ids[inverse.reshape(-1)]
        out = np.empty(len(pts), dtype=np.intp)
        a = self._arrays()
        self._walk(pts, block_of, *a, self._x, self._y, out)
        far = np.flatnonzero(out < 0)
        if len(far):
            out[far] = self.tree.query(pts[far])[1]
        return out

    def _arrays(self) -> tuple:
        pools = (self._start, self._cx, self._cy)
        mesh = (self._vx, self._vy, self._vg, self._ptr, self._nbr, self._tptr)
        return (
            *(p.array for p in pools),
            self.radius * (1.0 - 1e-9),  # round-off never claims an outside image
            *(p.array for p in mesh),
            self._twin.array,
        )

    def _block_id(self, key: int) -> int:
        got = self._blocks.get(key)
        if got is None:
            got = self._blocks[key] = self._build(key)
        return got

    def _build(self, key: int) -> int:
        """Triangulate the images near block ``key``; its id, or NO_BLOCK."""
        bi, bj = divmod(key, 2 * OFFSET)
        centre = (np.array([bi, bj], dtype=np.float64) - OFFSET + 0.5) * self.block
        near = np.asarray(self.tree.query_ball_point(centre, self.radius), np.intp)
        if len(near) < 3:
            return NO_BLOCK
        near.sort()
        pts = np.c_[self._x[near], self._y[near]]
        try:
            mesh = Delaunay(pts)
        except QhullError:  # all on a line, or too few distinct images
            return NO_BLOCK
        indptr, nbrs = mesh.vertex_neighbor_vertices
        # Images the triangulation left out (coincident or all but so) become
        # twins of the vertex Qhull gives them, checked when a walk ends there.
        twin_of = np.full(len(near), -1, dtype=np.intp)
        if len(mesh.coplanar):
            twin_of[mesh.coplanar[:, 0]] = mesh.coplanar[:, 2]
        order = np.argsort(twin_of, kind="stable")
        order = order[twin_of[order] >= 0]
        counts = np.bincount(twin_of[order], minlength=len(near))
        base = self._vx.append(pts[:, 0])
        self._vy.append(pts[:, 1])
        self._vg.append(near)
        self._ptr.append(indptr[1:] + self._nbr.n)
        self._nbr.append(nbrs + base)
        self._tptr.append(np.cumsum(counts) + self._twin.n)
        self._twin.append(near[order])
        # Walks start from the vertex nearest the centre (a merged image has
        # no neighbours of its own, so never one of those).
        vertex = np.ones(len(near), dtype=bool)
        vertex[twin_of >= 0] = False
        d2 = ((pts - centre) ** 2).sum(axis=1)
        d2[~vertex] = np.inf
        self._start.append(np.array([base + int(np.argmin(d2))], np.intp))
        self._cx.append(centre[:1])
        self._cy.append(centre[1:])
        return self._start.n - 1
