"""Retrieval recall at top-p % of the database, as the paper defines it: a query
counts when fewer than ⌊p·N⌋ + 1 database images are strictly closer to it than
its true pair (ties do not count against it). Pure arrays: training validates
with it, and ``cvgraph.evidence.recall`` measures a dataset's splits with it."""

from __future__ import annotations

import numpy as np

from ..errors import CvgraphError


def ranks_of_true_pairs(
    queries: np.ndarray, database: np.ndarray, pair: np.ndarray, block: int = 2048
) -> np.ndarray:
    """For each query, how many database rows are strictly closer (L2) than its
    pair ``database[pair[i]]``."""
    q = np.asarray(queries, dtype=np.float32)
    pair = np.asarray(pair)
    shape = np.shape(database)
    if q.ndim != 2 or len(shape) != 2 or q.shape[1] != shape[1]:
        raise CvgraphError(f"recall: shapes {q.shape} and {shape} do not match")
    if pair.shape != (len(q),) or pair.min() < 0 or pair.max() >= shape[0]:
        raise CvgraphError("recall: every query needs a pair index into the database")
    if shape[0] > WHOLE_DATABASE:
        return _ranks_by_database_blocks(q, database, pair)
    db = np.asarray(database, dtype=np.float32)
    db_sq = np.einsum("ij,ij->i", db, db, dtype=np.float64)
    out = np.empty(len(q), dtype=np.int64)
    for s in range(0, len(q), block):
        qb = q[s : s + block].astype(np.float64)
        d2 = (
            db_sq[None, :]
            - 2.0 * qb @ db.T.astype(np.float64)
            + (qb**2).sum(1)[:, None]
        )
        true = d2[np.arange(len(qb)), pair[s : s + block]]
        out[s : s + block] = (d2 < true[:, None] - 1e-9).sum(axis=1)
    return out


# Databases larger than this are read a block of rows at a time (a region's
# map of 10⁶ tiles would otherwise need 2048 × N distances at once).
WHOLE_DATABASE = 1 << 16


def _ranks_by_database_blocks(
    q: np.ndarray, database: np.ndarray, pair: np.ndarray, rows: int = 1 << 14
) -> np.ndarray:
    """``ranks_of_true_pairs`` with the database (a memory map, say) read a
    block of rows at a time: memory holds one block and 1024 × block distances."""
    q64 = q.astype(np.float64)
    q_sq = (q64**2).sum(1)
    mate = np.asarray(database[pair], dtype=np.float32)
    true = (
        np.einsum("ij,ij->i", mate, mate, dtype=np.float64)
        - 2.0 * np.einsum("ij,ij->i", q64, mate.astype(np.float64))
        + q_sq
    )
    out = np.zeros(len(q), dtype=np.int64)
    for s in range(0, len(database), rows):
        blk = np.asarray(database[s : s + rows], dtype=np.float32)
        blk_sq = np.einsum("ij,ij->i", blk, blk, dtype=np.float64)
        blk_t = blk.T.astype(np.float64)
        for a in range(0, len(q), 1024):
            d2 = blk_sq[None, :] - 2.0 * q64[a : a + 1024] @ blk_t
            d2 += q_sq[a : a + 1024, None]
            out[a : a + 1024] += (d2 < true[a : a + 1024, None] - 1e-9).sum(axis=1)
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
