"""Retrieval recall at top-p % of the database, as the paper defines it: a query
counts when fewer than ⌊p·N⌋ + 1 database images are strictly closer to it than
its true pair (ties do not count against it). Pure arrays: training validates
with it, and ``cvgraph.evidence.recall`` measures a dataset's splits with it."""

from __future__ import annotations

import numpy as np

from ..errors import CvgraphError


def ranks_of_true_pairs(
    queries: np.ndarray,
    database: np.ndarray,
    pair: np.ndarray,
    rows: int = 1 << 14,
    block: int = 1024,
) -> np.ndarray:
    """For each query, how many database rows are strictly closer (L2) than its
    pair ``database[pair[i]]``. The database (a memory map, say) is read
    ``rows`` rows at a time and the queries taken ``block`` at a time, so that
    memory holds one block of each and ``block × rows`` distances."""
    q = np.asarray(queries, dtype=np.float32)
    pair = np.asarray(pair)
    shape = np.shape(database)
    if q.ndim != 2 or len(shape) != 2 or q.shape[1] != shape[1]:
        raise CvgraphError(f"recall: shapes {q.shape} and {shape} do not match")
    if pair.shape != (len(q),) or pair.min() < 0 or pair.max() >= shape[0]:
        raise CvgraphError("recall: every query needs a pair index into the database")
    q64 = q.astype(np.float64)
    q_sq = (q64**2).sum(1)
    mate = np.asarray(database[pair], dtype=np.float32)
    true = (
        np.einsum("ij,ij->i", mate, mate, dtype=np.float64)
        - 2.0 * np.einsum("ij,ij->i", q64, mate.astype(np.float64))
        + q_sq
    )
    out = np.zeros(len(q), dtype=np.int64)
    for s in range(0, shape[0], rows):
        db = np.asarray(database[s : s + rows], dtype=np.float32)
        db_sq = np.einsum("ij,ij->i", db, db, dtype=np.float64)
        db_t = db.T.astype(np.float64)
        for a in range(0, len(q), block):
            d2 = db_sq[None, :] - 2.0 * q64[a : a + block] @ db_t
            d2 += q_sq[a : a + block, None]
            out[a : a + block] += (d2 < true[a : a + block, None] - 1e-9).sum(axis=1)
    return out


def recall_at(ranks: np.ndarray, n_database: int, percent: float) -> float:
    """Share of queries whose true pair is within the top ``percent`` % of N."""
    allowed = int(np.floor(percent / 100.0 * n_database)) + 1
    return float(np.mean(np.asarray(ranks) < allowed))


def recall_curve(
    ranks: np.ndarray, n_database: int, percents: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Recall against top-k % of the database (default 0.1 … 100 %)."""
    if percents is None:
        percents = np.r_[np.arange(0.1, 1.0, 0.1), np.arange(1, 101, 1.0)]
    return percents, np.array([recall_at(ranks, n_database, p) for p in percents])
