"""Per-step cross-view evidence: what an estimator may ask of the matcher.

An estimator never sees the descriptor matrix directly; it asks an ``Evidence``
object for distances to chosen aerial images, the top-k retrievals, or position
fixes. ``DescriptorEvidence`` answers from one query descriptor and an
``AerialMap``, computing lazily and memoising, so several estimators sharing one
object never repeat work. ``cvgraph.evidence`` provides a FAISS-backed one.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ._compiled import compiled
from .aerial_map import AerialMap
from .errors import CvgraphError
from .fixes import Fix, cluster_fixes


@runtime_checkable
class Evidence(Protocol):
    """The questions an estimator may ask about one step's query image."""

    @property
    def valid(self) -> bool:
        """False when the query carries no usable information (e.g. NaN)."""
        ...

    def distances(self, indices: np.ndarray) -> np.ndarray:
        """L2 descriptor distances from the query to aerial images ``indices``."""
        ...

    def top_k(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest aerial images: ``(indices, distances)``, nearest first."""
        ...

    def fixes(self, k: int, bandwidth: float) -> tuple[Fix, ...]:
        """Mean-shift fixes from the top-``k`` geotags, largest cluster first."""
        ...


# A fresh step's rows spanning fewer than this many times the number asked go
# through a table over their span rather than a sort.
DENSE_SPAN = 64


class DescriptorEvidence:
    """Evidence from one query descriptor against an ``AerialMap``.

    ``distances`` touches only the rows it is asked for; ``top_k`` computes the
    distances to every aerial image once and keeps them. Ties in ``top_k`` are
    broken by aerial index, so the answer is deterministic.
    """

    def __init__(self, aerial_map: AerialMap, query: object) -> None:
        q = aerial_map.check_query(query)
        self.aerial_map = aerial_map
        q64 = q.astype(np.float64)
        self._q_sq = float(q64 @ q64)
        self.valid = bool(np.isfinite(self._q_sq))
        self._q = np.ascontiguousarray(q, dtype=aerial_map.compute_dtype)
        # Distances asked for so far, by sorted row: the cost of a step follows
        # the rows it touches, not the size of the map.
        self._rows = np.zeros(0, dtype=np.intp)
        self._vals = np.zeros(0)
        self._dist: np.ndarray | None = None  # every distance, once all are asked
        self._all = False
        self._top: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._fixes: dict[tuple[int, float, str], tuple[Fix, ...]] = {}

    def _require_valid(self) -> None:
        if not self.valid:
            raise CvgraphError("evidence: the query descriptor is not finite")

    def _compute(self, rows: np.ndarray | slice) -> np.ndarray:
        """Distances to aerial images ``rows``, each row's dot product on its
        own (a BLAS block's sum would depend on which rows share the block),
        so a distance is the same whoever asks for it first."""
        amap = self.aerial_map
        block = amap.descriptors[rows]
        if block.dtype != self._q.dtype:  # float16 storage, float32 arithmetic
            block = block.astype(self._q.dtype)
        dots = _row_dots(block, self._q)
        sq = amap.sq_norms[rows] + self._q_sq - 2.0 * dots.astype(np.float64)
        return np.sqrt(np.maximum(sq, 0.0))

    def distances(self, indices: np.ndarray) -> np.ndarray:
        idx = np.asarray(indices, dtype=np.intp)
        return self.distances_in_turn(idx.reshape(1, -1)).reshape(idx.shape)

    def distances_in_turn(self, indices: np.ndarray) -> np.ndarray:
        """``indices (R, M)``: row r of the answer is what ``distances(indices[r])``
        returns when the R rows ask one after another, in one pass of
        bookkeeping for all of them (each new row computed once);
        ``distances`` is the one-asker case."""
        self._require_valid()
        idx = np.asarray(indices, dtype=np.intp)
        if self._all:
            return self._dist[idx]
        flat = idx.reshape(-1)
        if not len(self._rows) and len(flat):  # nothing asked yet this step
            rows_of = compiled(_fresh_rows) or _fresh_rows_numpy
            lo, rows = rows_of(flat, DENSE_SPAN)
            if lo >= 0:  # a table over the rows' span instead of a sort
                table = np.empty(int(rows[-1]) - lo + 1)
                table[rows - lo] = self._compute(rows)
                self._rows, self._vals = rows, table[rows - lo]
                return table[idx - lo]
        rows = np.unique(flat)
        at = np.searchsorted(self._rows, rows)
        known = at < len(self._rows)
        known[known] = self._rows[at[known]] == rows[known]
        if not known.all():
            fresh = rows[~known]
            rows_all = np.concatenate([self._rows, fresh])
            vals_all = np.concatenate([self._vals, self._compute(fresh)])
            order = np.argsort(rows_all, kind="stable")
            self._rows, self._vals = rows_all[order], vals_all[order]
        return self._vals[np.searchsorted(self._rows, flat)].reshape(idx.shape)

    def all_distances(self) -> np.ndarray:
        """Distances to every aerial image (computed once)."""
        self._require_valid()
        if not self._all:
            self._dist = self._compute(slice(None))
            self._all = True
        return self._dist

    def top_k(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k in self._top:
            return self._top[k]
        n = len(self.aerial_map)
        if not 1 <= k <= n:
            raise CvgraphError(f"top_k: k must be in 1..{n} (the map size), got {k}")
        d = self.all_distances()
        part = np.argpartition(d, k - 1)[:k] if k < n else np.arange(n)
        # Include every image tied with the k-th, then order by (distance, index).
        kth = d[part].max()
        candidates = np.flatnonzero(d <= kth)
        order = np.lexsort((candidates, d[candidates]))[:k]
        idx = candidates[order]
        self._top[k] = (idx, d[idx])
        return self._top[k]

    def fixes(
        self, k: int, bandwidth: float, backend: str = "numpy"
    ) -> tuple[Fix, ...]:
        k = min(k, len(self.aerial_map))  # a map smaller than k: all of it
        key = (k, float(bandwidth), backend)
        if key not in self._fixes:
            idx, _ = self.top_k(k)
            self._fixes[key] = cluster_fixes(
                self.aerial_map.xy[idx], bandwidth, indices=idx, backend=backend
            )
        return self._fixes[key]


def _einsum_dots(block: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.einsum("ij,j->i", block, q)


# ``block @ q`` row by row: each row's sum in an order of its own (numpy ≥ 2
# has ``vecdot``; einsum's loop sums row by row too).
_row_dots = getattr(np, "vecdot", _einsum_dots)


def _fresh_rows(flat, dense_span):
    """The rows ``flat`` asks, each once and ascending, with the least
    (``lo``), when they span fewer than ``dense_span`` times as many as
    asked (``lo = -1`` and no rows when they spread wider)."""
    lo = flat[0]
    hi = lo
    for i in range(len(flat)):
        lo = min(lo, flat[i])
        hi = max(hi, flat[i])
    if hi - lo >= dense_span * len(flat):
        return -1, np.zeros(0, dtype=np.intp)
    asked = np.zeros(hi - lo + 1, dtype=np.bool_)
    n = 0
    for i in range(len(flat)):
        if not asked[flat[i] - lo]:
            asked[flat[i] - lo] = True
            n += 1
    rows = np.empty(n, dtype=np.intp)
    k = 0
    for j in range(hi - lo + 1):
        if asked[j]:
            rows[k] = j + lo
            k += 1
    return lo, rows


def _fresh_rows_numpy(flat, dense_span):
    """``_fresh_rows`` by numpy's whole-array steps (cvgraph_pf without numba)."""
    lo, hi = int(flat.min()), int(flat.max())
    if hi - lo >= dense_span * flat.size:
        return -1, np.zeros(0, dtype=np.intp)
    asked = np.zeros(hi - lo + 1, dtype=bool)
    asked[flat - lo] = True
    return lo, np.flatnonzero(asked) + lo


def as_evidence(aerial_map: AerialMap, q: object) -> Evidence | None:
    """A raw descriptor wrapped in ``DescriptorEvidence``; Evidence and None as is."""
    if q is None:
        return None
    if isinstance(q, (np.ndarray, list, tuple)):
        return DescriptorEvidence(aerial_map, q)
    if isinstance(q, DescriptorEvidence) or isinstance(q, Evidence):  # noqa: SIM101
        return q  # (the first check is quick; a Protocol check is not)
    raise CvgraphError(
        f"evidence: expected a descriptor array, an Evidence object or None, "
        f"got {type(q).__name__}"
    )
