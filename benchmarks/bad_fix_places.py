"""Where a test drive's wrong fixes lie, per city seed: the share of fixes
more than 25 m off by the query's distance to the nearest training pose
(drive and extra poses) and to the city's edge, and, for the longest runs
of wrong fixes, where the drive was and where its fixes landed.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/bad_fix_places.py \\
        --seeds 0,1,2 [--set synthcity.style=grid …]

Measured (stop 32, generator 3, default city, the report networks): see the
README's evidence section ("Where default seed 2's test fixes fail").
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from scipy.spatial import cKDTree

from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors
from cvgraph.evidence.accuracy import bad_runs, fix_errors
from cvgraph.evidence.report import split_inputs

BAD_M = 25.0
TRAIN_BINS = (0, 20, 40, 80, np.inf)  # m to the nearest training pose
EDGE_BINS = (0, 50, 100, np.inf)  # m to the city's bounding box


def shares(bad: np.ndarray, dist: np.ndarray, bins) -> str:
    """``bad``'s share in each distance bin, with the bin's step count."""
    cells = []
    for lo, hi in itertools.pairwise(bins):
        inside = (dist >= lo) & (dist < hi)
        share = f"{bad[inside].mean():.2f}" if inside.any() else "—"
        cells.append(f"{lo:g}–{hi:g} m: {share} ({inside.sum()})")
    return ", ".join(cells)


def longest_runs(bad: np.ndarray, n: int = 3) -> list[tuple[int, int]]:
    """The ``n`` longest runs of ``bad`` as (first step, length)."""
    lengths = bad_runs(bad)
    starts = np.flatnonzero(np.diff(np.r_[0, bad.astype(int)]) == 1)
    order = np.argsort(-lengths, kind="stable")[:n]
    return [(int(starts[i]), int(lengths[i])) for i in order]


def study(overrides: list[str], seed: int) -> None:
    cfg = load_config(None, [*overrides, f"synthcity.seed={seed}"])
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    # The test drive's fixes as `cvgraph recall` makes them (its database).
    inputs = split_inputs(ds, "test", resolved.aerial_variant, desc, cfg.evidence)
    errors = fix_errors(inputs.evidence, inputs.seq.xy, cfg.ppf.k, cfg.ppf.bandwidth)
    train = ds.split("train").xy
    every = ds.split("complete").xy
    if ds.extra is not None:
        train, every = np.vstack([train, ds.extra.xy]), np.vstack([every, ds.extra.xy])
    lo, hi = every.min(axis=0), every.max(axis=0)
    xy = inputs.seq.xy
    bad = errors.fix > BAD_M
    to_train = cKDTree(train).query(xy)[0]
    to_edge = np.minimum(xy - lo, hi - xy).min(axis=1)
    print(f"seed {seed}: test fixes within {BAD_M:g} m {1 - bad.mean():.3f}")
    print(f"  wrong by distance to training: {shares(bad, to_train, TRAIN_BINS)}")
    print(f"  wrong by distance to the edge: {shares(bad, to_edge, EDGE_BINS)}")
    for first, n in longest_runs(bad):
        run = slice(first, first + n)
        fixes = errors.fix_xy[run]
        print(
            f"  run of {n} at step {first}: drive x {np.ptp(xy[run, 0]):.0f} × y "
            f"{np.ptp(xy[run, 1]):.0f} m from {xy[first].round()}, "
            f"{np.median(to_train[run]):.0f} m from training, "
            f"{np.median(to_edge[run]):.0f} m from the edge; fixes median "
            f"{np.median(errors.fix[run]):.0f} m off, landing x "
            f"{fixes[:, 0].min():.0f}–{fixes[:, 0].max():.0f}, y "
            f"{fixes[:, 1].min():.0f}–{fixes[:, 1].max():.0f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    for s in args.seeds.split(","):
        study(args.overrides, int(s))


if __name__ == "__main__":
    main()
