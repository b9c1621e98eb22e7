"""GTSAM's iSAM2 alone on a chain of 2-D points: does an update cost more as
the solver holds more nodes, with nothing of cvgraph around it?

Each step adds one odometry between-factor and the new node (and, with
``--prior-every K``, a position prior on every K-th node), then reads the
newest node's estimate and marginal, as ``FactorGraphLocalizer`` does. Prints
the median of each part over the first and last 1000 steps.

    python benchmarks/bench_isam2_chain.py [--steps 20000] [--prior-every 3]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import time

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--prior-every", type=int, default=0, help="0: no priors")
    args = ap.parse_args()
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(0.01)  # what cvgraph.graph uses
    isam = gtsam.ISAM2(params)
    odo = gtsam.noiseModel.Isotropic.Sigma(2, 1.0)
    fix = gtsam.noiseModel.Isotropic.Sigma(2, 5.0)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(gtsam.PriorFactorPoint2(X(0), gtsam.Point2(0, 0), odo))
    values.insert(X(0), gtsam.Point2(0, 0))
    isam.update(graph, values)
    parts = np.zeros((args.steps, 3))
    for t in range(1, args.steps + 1):
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.BetweenFactorPoint2(X(t - 1), X(t), gtsam.Point2(1, 0), odo))
        if args.prior_every and t % args.prior_every == 0:
            graph.add(gtsam.PriorFactorPoint2(X(t), gtsam.Point2(t, 0.5), fix))
        values.insert(X(t), gtsam.Point2(t, 0))
        t0 = time.perf_counter()
        isam.update(graph, values)
        t1 = time.perf_counter()
        isam.calculateEstimatePoint2(X(t))
        t2 = time.perf_counter()
        isam.marginalCovariance(X(t))
        t3 = time.perf_counter()
        parts[t - 1] = (t1 - t0, t2 - t1, t3 - t2)
    first, last = np.median(parts[:1000], 0), np.median(parts[-1000:], 0)
    version = importlib.metadata.version("gtsam")
    print(f"gtsam {version}, {args.steps} steps, prior every {args.prior_every or '-'}")
    print("| part | first 1000 | last 1000 | last / first |")
    print("|---|---:|---:|---:|")
    for name, a, b in zip(("update", "estimate", "marginal"), first, last, strict=True):
        print(f"| {name} | {a * 1e3:.3f} ms | {b * 1e3:.3f} ms | {b / a:.1f} × |")


if __name__ == "__main__":
    main()
