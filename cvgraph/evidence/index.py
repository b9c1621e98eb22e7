"""A FAISS index over aerial descriptors: exact by default, approximate on request."""

from __future__ import annotations

import numpy as np

from ..errors import CvgraphError

KINDS = ("flat-l2", "flat-ip", "hnsw", "ivf")


class AerialIndex:
    """Top-k search of many queries at once; distances returned are L2.

    ``flat-l2`` (default) and ``flat-ip`` are exact (inner product assumes unit
    descriptors, as CVM-Net's are); ``hnsw`` and ``ivf`` are approximate, for
    aerial maps far larger than a city.
    """

    def __init__(
        self,
        descriptors: np.ndarray,
        kind: str = "flat-l2",
        threads: int = 2,
        nlist: int = 256,
        nprobe: int = 16,
        hnsw_m: int = 32,
    ) -> None:
        import faiss

        if kind not in KINDS:
            raise CvgraphError(
                f"evidence.index: '{kind}' is not one of {', '.join(KINDS)}"
            )
        x = np.ascontiguousarray(descriptors, dtype=np.float32)
        if x.ndim != 2 or len(x) == 0:
            raise CvgraphError(f"evidence.index: descriptors of shape {x.shape}")
        faiss.omp_set_num_threads(threads)
        d = x.shape[1]
        self.kind, self.n = kind, len(x)
        if kind == "flat-l2":
            self.index = faiss.IndexFlatL2(d)
        elif kind == "flat-ip":
            self.index = faiss.IndexFlatIP(d)
        elif kind == "hnsw":
            self.index = faiss.IndexHNSWFlat(d, hnsw_m)
        else:
            quantizer = faiss.IndexFlatL2(d)
            self.index = faiss.IndexIVFFlat(quantizer, d, min(nlist, len(x)))
            self.index.train(x)
            self.index.nprobe = nprobe
        self.index.add(x)

    def search(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(indices (Q, k), L2 distances (Q, k))``, nearest first."""
        q = np.ascontiguousarray(queries, dtype=np.float32)
        k = min(k, self.n)
        scores, idx = self.index.search(q, k)
        if self.kind == "flat-ip":
            dist = np.sqrt(np.clip(2.0 - 2.0 * scores, 0.0, None))
        else:
            dist = np.sqrt(np.clip(scores, 0.0, None))
        return idx.astype(np.intp), dist.astype(np.float64)
