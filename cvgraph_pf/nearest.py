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
KD-tree answers. A cloud is walked cell by cell (cells of one image
spacing) and each walk starts where the previous point's ended, so it costs
a step or two a point; a walk ends at once inside its image's own disc (half
the distance to the image's nearest neighbour), and a point inside its block
needs no square root for the certificate (its margin is at least ``L/2``).
Exact ties go to the lowest index, as do coincident images (which the
triangulation keeps as one).

The walk is compiled by numba where numba is installed; without it
``AerialMap.nearest_index`` is the KD-tree's (the same answers).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from ._compiled import compiled

OFFSET = 1 << 30  # block coordinates shifted to be non-negative in the key
BLOCK_SPACINGS = 128  # a block's side in median nearest-image spacings
NO_BLOCK = -1  # a block the walk cannot answer (the KD-tree does)


def walk_kernel():
    """The compiled walk, or None without numba."""
    return compiled(_walk)


def _walk(pts, order, begin, block, keys, ids, start, cx, cy, radius, inner, vx, vy,
          vg, own, ptr, nbr, tptr, twin, gx, gy, out):  # fmt: skip
    """Walk each point ``order[begin:]`` to its nearest image (``out``; -1
    where the KD-tree must answer). Stops at a point whose block is not among
    the sorted ``keys`` yet: returns its place in ``order`` (``len(pts)`` when
    none), its block key, and how many points were left to the KD-tree."""
    prev = -1
    cur = -1
    last = -1  # the block key of the point before
    b = NO_BLOCK
    far = 0
    for k in range(begin, pts.shape[0]):
        i = order[k]
        px = pts[i, 0]
        py = pts[i, 1]
        fx = np.floor(px / block)
        fy = np.floor(py / block)
        if not (-OFFSET < fx < OFFSET and -OFFSET < fy < OFFSET):  # NaN too
            out[i] = -1
            far += 1
            continue
        key = (np.int64(fx) + OFFSET) * (2 * OFFSET) + (np.int64(fy) + OFFSET)
        if key != last:
            at = np.searchsorted(keys, key)
            if at == keys.shape[0] or keys[at] != key:  # a block never visited
                if prev >= 0:
                    start[prev] = cur
                return k, key, far
            last = key
            b = ids[at]
        if b < 0:
            out[i] = -1
            far += 1
            continue
        if b != prev:
            if prev >= 0:
                start[prev] = cur
            cur = start[b]
            prev = b
        dx = vx[cur] - px
        dy = vy[cur] - py
        best = dx * dx + dy * dy
        while True:  # to the neighbour nearest the point while one is nearer
            nxt = -1
            g = vg[cur]
            if best < own[cur]:  # inside the vertex's own disc: the nearest
                break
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
        if best <= inner:  # the point lies in the block: R - |q - c| >= L / 2
            out[i] = g
        else:
            ex = px - cx[b]
            ey = py - cy[b]
            room = radius - np.sqrt(ex * ex + ey * ey)
            out[i] = g if room > 0.0 and best <= room * room else -1
        if out[i] < 0:
            far += 1
    if prev >= 0:
        start[prev] = cur
    return pts.shape[0], -1, far


def _cloud_order(pts, cell, order):
    """``order``: the points cell by cell of a grid of side ``cell`` over their
    bounding box (coarser where the box is wide), the cells row by row and
    every other row backwards, so that each walk starts near its point."""
    n = pts.shape[0]
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for i in range(n):
        x = pts[i, 0]
        y = pts[i, 1]
        if abs(x) < np.inf and abs(y) < np.inf:
            x0 = min(x0, x)
            x1 = max(x1, x)
            y0 = min(y0, y)
            y1 = max(y1, y)
    if not (x0 <= x1 and x1 - x0 < np.inf and y1 - y0 < np.inf):  # no finite box
        for i in range(n):
            order[i] = i
        return
    # At most a few cells a point, counted in floating point (no overflow).
    while ((x1 - x0) / cell + 1.0) * ((y1 - y0) / cell + 1.0) > 4 * n + 16:
        cell *= 2.0
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    of = np.empty(n, dtype=np.intp)
    count = np.zeros(nx * ny + 1, dtype=np.intp)
    for i in range(n):
        u = (pts[i, 0] - x0) / cell
        v = (pts[i, 1] - y0) / cell
        # floor, clipped to the grid (NaN and infinities too)
        cx = 0 if not u > 0.0 else (nx - 1 if u >= nx - 1 else int(u))
        cy = 0 if not v > 0.0 else (ny - 1 if v >= ny - 1 else int(v))
        if cy % 2 == 1:
            cx = nx - 1 - cx
        of[i] = cy * nx + cx
        count[of[i] + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    for i in range(n):  # stable: a cell's points in their own order
        order[count[of[i]]] = i
        count[of[i]] += 1


def _own_discs(pts: np.ndarray, indptr: np.ndarray, nbrs: np.ndarray) -> np.ndarray:
    """Per vertex, a quarter of its least squared distance to a neighbour
    (shrunk so round-off never claims a tie); -1 for an image without
    neighbours (merged into a twin), whose disc is empty."""
    counts = np.diff(indptr)
    owner = np.repeat(np.arange(len(pts)), counts)
    d2 = ((pts[nbrs] - pts[owner]) ** 2).sum(axis=1)
    least = np.full(len(pts), np.inf)
    np.minimum.at(least, owner, d2)
    own = 0.25 * least * (1.0 - 1e-6)
    own[counts == 0] = -1.0
    return own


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
        # The blocks visited, by sorted key: their ids (or NO_BLOCK).
        self._keys = np.zeros(0, dtype=np.int64)
        self._ids = np.zeros(0, dtype=np.intp)
        self._cached: tuple | None = None
        self._start = _Pool(np.intp)  # per block: the vertex a walk starts from
        self._cx, self._cy = _Pool(np.float64), _Pool(np.float64)
        # Per vertex of every block: coordinates, image, neighbours, merged twins.
        self._vx, self._vy = _Pool(np.float64), _Pool(np.float64)
        self._vg = _Pool(np.intp)
        # A quarter of the squared distance to the vertex's nearest neighbour:
        # a point inside that disc has the vertex as its strictly nearest image.
        self._own = _Pool(np.float64)
        self._ptr, self._nbr = _Pool(np.intp), _Pool(np.intp)
        self._tptr, self._twin = _Pool(np.intp), _Pool(np.intp)
        self._ptr.append(np.zeros(1, np.intp))
        self._tptr.append(np.zeros(1, np.intp))
        self._walk = walk_kernel()
        self._order = compiled(_cloud_order)

    def query(self, points: np.ndarray) -> np.ndarray:
        """The index of the image nearest each point ``(M, 2)``."""
        pts = np.ascontiguousarray(points, dtype=np.float64)
        out = np.empty(len(pts), dtype=np.intp)
        order = np.empty(len(pts), dtype=np.intp)
        self._order(pts, self.block / BLOCK_SPACINGS, order)
        at, far = 0, 0
        while True:  # the walk stops at each block never visited, to build it
            at, key, n_far = self._walk(
                pts, order, at, self.block, self._keys, self._ids, *self._arrays(), out
            )
            far += n_far
            if at == len(pts):
                break
            self._add_block(int(key))
        if far:
            left = np.flatnonzero(out < 0)
            out[left] = self.tree.query(pts[left])[1]
        return out

    def _arrays(self) -> tuple:
        """The blocks' arrays as the walk takes them (anew after a build: the
        pools may have grown)."""
        if self._cached is None:
            pools = (self._start, self._cx, self._cy)
            mesh = (self._vx, self._vy, self._vg, self._own)
            mesh += (self._ptr, self._nbr, self._tptr)
            self._cached = (
                *(p.array for p in pools),
                self.radius * (1.0 - 1e-9),  # round-off never claims an outside image
                # Inside its block a point's nearest within L / 2 is certified.
                (0.5 * self.block) ** 2 * (1.0 - 1e-6),
                *(p.array for p in mesh),
                self._twin.array,
                self._x,
                self._y,
            )
        return self._cached

    def _add_block(self, key: int) -> None:
        """Block ``key`` triangulated (or marked NO_BLOCK) and filed by key."""
        at = int(np.searchsorted(self._keys, key))
        self._keys = np.insert(self._keys, at, key)
        self._ids = np.insert(self._ids, at, self._build(key))
        self._cached = None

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
        self._own.append(_own_discs(pts, indptr, nbrs))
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
