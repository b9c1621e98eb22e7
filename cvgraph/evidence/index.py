"""A FAISS index over aerial descriptors: exact by default, approximate on request."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CvgraphError
from ..io import atomic_file

KINDS = ("flat-l2", "flat-ip", "hnsw", "ivf", "ivf-sq8", "hnsw-sq8")
CHUNK = 1 << 16  # rows cast to float32 and added at a time
TRAIN_ROWS = 40  # ivf-sq8 trains on this many rows per list (a seeded sample)
KMEANS_ITERATIONS = 10  # of its coarse quantiser (FAISS's default is 25)
SQ_TRAIN_ROWS = 20_000  # hnsw-sq8: rows that set the 8-bit codes' ranges


class AerialIndex:
    """Top-k search of many queries at once; distances returned are L2.

    ``flat-l2`` (default) and ``flat-ip`` are exact (inner product assumes unit
    descriptors, as CVM-Net's are); ``hnsw`` and ``ivf`` are approximate, for
    aerial maps far larger than a city; ``ivf-sq8`` stores each descriptor in
    one byte per dimension (a 10⁶ × 256 map in 256 MB), with ``nlist`` lists
    (default 2·√N) trained on a seeded sample; ``hnsw-sq8`` keeps those codes
    in an HNSW graph (16 links, search breadth ``ef_search``), which finds the
    neighbours that IVF's lists split apart on maps far larger than their
    descriptors' structure (benchmarks/bench_scale.py). Descriptors of any
    float dtype (a float16 memory map, say) are added in blocks, never copied
    whole.
    """

    def __init__(
        self,
        descriptors: np.ndarray,
        kind: str = "flat-l2",
        threads: int = 2,
        nlist: int | None = None,
        nprobe: int = 16,
        hnsw_m: int = 32,
        ef_search: int = 128,
    ) -> None:
        import faiss

        if kind not in KINDS:
            raise CvgraphError(
                f"evidence.index: '{kind}' is not one of {', '.join(KINDS)}"
            )
        if descriptors.ndim != 2 or len(descriptors) == 0:
            raise CvgraphError(
                f"evidence.index: descriptors of shape {descriptors.shape}"
            )
        faiss.omp_set_num_threads(threads)
        n, d = descriptors.shape
        self.kind, self.n = kind, n
        if kind == "flat-l2":
            self.index = faiss.IndexFlatL2(d)
        elif kind == "flat-ip":
            self.index = faiss.IndexFlatIP(d)
        elif kind == "hnsw":
            self.index = faiss.IndexHNSWFlat(d, hnsw_m)
        elif kind == "ivf":
            quantizer = faiss.IndexFlatL2(d)
            self.index = faiss.IndexIVFFlat(quantizer, d, min(nlist or 256, n))
            self.index.train(_f32(descriptors))
            self.index.nprobe = nprobe
        elif kind == "hnsw-sq8":
            self.index = faiss.IndexHNSWSQ(d, faiss.ScalarQuantizer.QT_8bit, 16)
            self.index.hnsw.efConstruction = 40
            self.index.hnsw.efSearch = ef_search
            take = min(n, SQ_TRAIN_ROWS)
            rows = np.sort(np.random.default_rng(0).choice(n, take, replace=False))
            self.index.train(_f32(descriptors[rows]))
        else:
            lists = min(nlist or max(1, round(2 * np.sqrt(n))), n)
            self._quantizer = faiss.IndexFlatL2(d)  # the index keeps no reference
            self.index = faiss.IndexIVFScalarQuantizer(
                self._quantizer, d, lists, faiss.ScalarQuantizer.QT_8bit
            )
            self.index.cp.niter = KMEANS_ITERATIONS
            take = min(n, TRAIN_ROWS * lists)
            rows = np.sort(np.random.default_rng(0).choice(n, take, replace=False))
            self.index.train(_f32(descriptors[rows]))
            self.index.nprobe = nprobe
        for start in range(0, n, CHUNK):
            self.index.add(_f32(descriptors[start : start + CHUNK]))

    @classmethod
    def _holding(cls, index, kind: str) -> AerialIndex:
        """An AerialIndex around an index already built (or read)."""
        out = cls.__new__(cls)
        out.kind, out.n, out.index = kind, index.ntotal, index
        return out

    @classmethod
    def cached(
        cls, descriptors: np.ndarray, kind: str, threads: int, path: Path
    ) -> AerialIndex:
        """The index of ``descriptors`` from ``path`` when it holds one of
        their size and dimension; else built and written there (atomically)."""
        import faiss

        if path.is_file():
            try:
                index = faiss.read_index(str(path))
            except RuntimeError:
                index = None  # unreadable: rebuilt below
            if index is not None and (index.ntotal, index.d) == descriptors.shape:
                faiss.omp_set_num_threads(threads)
                return cls._holding(index, kind)
        out = cls(descriptors, kind, threads)
        with atomic_file(path) as tmp:
            faiss.write_index(out.index, str(tmp))
        return out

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


def _f32(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float32)
