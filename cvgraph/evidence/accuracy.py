"""Fix accuracy: how far each query's position fix lies from the truth.

The fix is the one the paper's PPF uses (the mean of the largest mean-shift
cluster of the top-k geotags, ``cvgraph_pf.fixes``); the top-1 position is the
geotag of the nearest aerial image. Bad fixes come in runs along a drive
(neighbouring queries retrieve the same images), so the runs of fixes more
than ``bad_m`` off are reported beside the shares.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

RADII = (10.0, 25.0, 50.0)


@dataclass(frozen=True, eq=False)
class FixErrors:
    """Per query: ``fix (T,)`` and ``top1 (T,)`` errors in metres (NaN where
    the query was not finite), the fixes ``fix_xy (T, 2)`` and their support."""

    fix: np.ndarray
    top1: np.ndarray
    fix_xy: np.ndarray
    support: np.ndarray


def fix_errors(evidence, truth: np.ndarray, k: int, bandwidth: float) -> FixErrors:
    """The fix and top-1 errors of every query of a ``DriveEvidence``."""
    amap = evidence.aerial_map
    n = len(evidence)
    fix_xy = np.full((n, 2), np.nan)
    support = np.zeros(n, dtype=np.intp)
    top1 = np.full(n, np.nan)
    for t in range(n):
        step = evidence[t]
        if not step.valid:
            continue
        best = step.fixes(k, bandwidth)[0]
        fix_xy[t], support[t] = best.mean, best.support
        idx, _ = step.top_k(1)
        top1[t] = np.linalg.norm(amap.xy[idx[0]] - truth[t])
    fix = np.linalg.norm(fix_xy - truth, axis=1)
    return FixErrors(fix, top1, fix_xy, support)


def bad_runs(bad: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive ``True`` in ``bad``."""
    b = np.r_[False, np.asarray(bad, dtype=bool), False].astype(np.int8)
    edges = np.flatnonzero(np.diff(b))
    return edges[1::2] - edges[::2]


@dataclass(frozen=True)
class FixAccuracy:
    """Summary of one drive's fixes (shares of its finite queries)."""

    n_queries: int
    fix_within_10m: float
    fix_within_25m: float
    fix_within_50m: float
    top1_within_25m: float
    median_fix_error: float
    mean_bad_run: float  # steps, runs of fixes more than 25 m off
    longest_bad_run: int

    def as_dict(self) -> dict:
        return asdict(self)


def summarise(errors: FixErrors, bad_m: float = 25.0) -> FixAccuracy:
    """Shares within 10 / 25 / 50 m, top-1 within 25 m, median, bad runs."""
    finite = np.isfinite(errors.fix)
    fix = errors.fix[finite]
    top1 = errors.top1[np.isfinite(errors.top1)]
    # A query without a fix counts as a bad one in the runs.
    runs = bad_runs(~finite | (np.nan_to_num(errors.fix, nan=np.inf) > bad_m))
    within = {r: float(np.mean(fix <= r)) if fix.size else float("nan") for r in RADII}
    return FixAccuracy(
        n_queries=int(finite.sum()),
        fix_within_10m=within[10.0],
        fix_within_25m=within[25.0],
        fix_within_50m=within[50.0],
        top1_within_25m=float(np.mean(top1 <= bad_m)) if top1.size else float("nan"),
        median_fix_error=float(np.median(fix)) if fix.size else float("nan"),
        mean_bad_run=float(runs.mean()) if runs.size else 0.0,
        longest_bad_run=int(runs.max()) if runs.size else 0,
    )
