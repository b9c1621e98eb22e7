"""Evidence for every step of a drive, built once and shared by all estimators.

One FAISS search answers the top-k of every query of the drive; each step's
evidence object (a ``cvgraph_pf.DescriptorEvidence``) serves those top-k and
computes any other distance on demand, memoising, so PPF, CAPF and the graph in
one comparison never repeat a search.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cvgraph_pf import AerialMap, DescriptorEvidence

from ..errors import CvgraphError
from .index import AerialIndex


class StepEvidence(DescriptorEvidence):
    """One step's evidence with its top-k already searched."""

    def __init__(
        self,
        aerial_map: AerialMap,
        query: np.ndarray,
        top_idx: np.ndarray,
        top_dist: np.ndarray,
    ) -> None:
        super().__init__(aerial_map, query)
        self._searched = (top_idx, top_dist)

    def top_k(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        idx, dist = self._searched
        if k <= len(idx):
            return idx[:k], dist[:k]
        return super().top_k(k)


class DriveEvidence:
    """``evidence[t]`` for queries ``(T, D)`` against ``aerial_map``
    (``index_cache``: a file that keeps the FAISS index between runs)."""

    def __init__(
        self,
        aerial_map: AerialMap,
        queries: np.ndarray,
        k_max: int = 50,
        index: str = "flat-l2",
        threads: int = 2,
        index_cache: Path | None = None,
    ) -> None:
        q = np.asarray(queries)
        if q.ndim != 2 or q.shape[1] != aerial_map.dim:
            raise CvgraphError(
                f"evidence: queries of shape {q.shape}, map dimension {aerial_map.dim}"
            )
        self.aerial_map, self.queries = aerial_map, q
        finite = np.isfinite(q).all(axis=1)
        if index_cache is None:
            self.index = AerialIndex(aerial_map.descriptors, index, threads)
        else:  # an approximate index of a large map: built once, then read
            self.index = AerialIndex.cached(
                aerial_map.descriptors, index, threads, index_cache
            )
        self.top_idx = np.zeros((len(q), min(k_max, len(aerial_map))), dtype=np.intp)
        self.top_dist = np.full(self.top_idx.shape, np.inf)
        if finite.any():
            i, d = self.index.search(q[finite], k_max)
            self.top_idx[finite], self.top_dist[finite] = i, d
        self._steps: dict[int, StepEvidence] = {}

    def __len__(self) -> int:
        return len(self.queries)

    def __getitem__(self, t: int) -> StepEvidence:
        if t not in self._steps:
            self._steps[t] = StepEvidence(
                self.aerial_map, self.queries[t], self.top_idx[t], self.top_dist[t]
            )
        return self._steps[t]
