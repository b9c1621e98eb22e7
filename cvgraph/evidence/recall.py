"""Recall of a dataset's split against the database that localises it (the
measure itself is ``cvgraph.descriptors.recall``)."""

from __future__ import annotations

import numpy as np

from ..descriptors.recall import ranks_of_true_pairs, recall_at, recall_curve


def split_recall(
    ds,
    split: str,
    aerial_variant: str,
    descriptors,
    database: str = "split",
    far_from=None,
    far_metres: float = 50.0,
) -> dict:
    """Recall of one split's queries against the ``database`` that localises
    them (``split``, the paper's: its own paired aerial images). ``far_from
    (M, 2)``: also report the queries more than ``far_metres`` from all of
    these positions."""
    from .database import database_rows, rows_of, true_pairs

    seq = ds.split(split)
    rows = np.flatnonzero(np.isin(ds.drive.ids, seq.ids))
    db_rows = database_rows(ds, split, aerial_variant, database)
    ranks = ranks_of_true_pairs(
        descriptors.ground[rows],
        rows_of(descriptors.aerial, db_rows),
        true_pairs(ds, split, aerial_variant, database),
    )
    n_db = len(db_rows)
    percents, curve = recall_curve(ranks, n_db)
    out = {
        "split": split,
        "database": database,
        "n_queries": len(rows),
        "n_aerial": int(n_db),
        "recall_top1pct": recall_at(ranks, n_db, 1.0),
        "recall_top10pct": recall_at(ranks, n_db, 10.0),
        "curve": {
            "percent": percents.round(2).tolist(),
            "recall": curve.round(4).tolist(),
        },
    }
    if far_from is not None and len(far_from):
        from scipy.spatial import cKDTree

        far = cKDTree(far_from).query(seq.xy)[0] > far_metres
        out[f"beyond_{int(far_metres)}m"] = {
            "n_queries": int(far.sum()),
            "recall_top1pct": recall_at(ranks[far], n_db, 1.0) if far.any() else None,
            "recall_top10pct": recall_at(ranks[far], n_db, 10.0) if far.any() else None,
        }
    return out
