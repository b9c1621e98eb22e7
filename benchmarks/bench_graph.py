"""Speed of the factor-graph backend over a 2546-step drive: iSAM2 per step,
the fixed-lag smoother per step, the batch smoother for the whole drive, and,
as the reference, a plain loop that rebuilds and re-optimises the whole graph
every step (timed on the first steps only: it grows quadratically).

    .venv/bin/python benchmarks/bench_graph.py [--steps 2546] [--json]

The drive is cvgraph_pf's toy world at the paper's size (fixes from real
mean-shift clusters of top-20 retrievals), so the factor count per step is
what synthcity gives: one between-factor and at most one robust prior. The
raw-IMU mode is timed on the KITTI drive (one key per GPS fix, ~100 IMU
samples preintegrated per key).
"""

from __future__ import annotations

import argparse
import time

import gtsam
import numpy as np
from _output import print_figures
from gtsam.symbol_shorthand import X

from cvgraph.evidence.steps import DriveEvidence
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness.runs import draw_runs
from cvgraph_pf.toy import toy_world


def _timed_run(loc, run, evidence, smoothed=False):
    times = []
    loc.start(run.prior)
    loc.step(None, evidence[0])
    for t, m in enumerate(run.motions, start=1):
        t0 = time.perf_counter()
        loc.step(m, evidence[t])
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    if smoothed:
        loc.track()
    return np.array(times), time.perf_counter() - t0


def _rebuild_loop(loc_template, run, evidence, steps):
    """The reference: a new graph and a full LM solve at every step."""
    times = []
    model = loc_template.model.fixes  # the FixModel behind the graph's RobustFix
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    graph.add(
        gtsam.PriorFactorPoint2(
            X(0), run.prior.mean, gtsam.noiseModel.Gaussian.Covariance(run.prior.cov)
        )
    )
    values.insert(X(0), run.prior.mean)
    guess = run.prior.mean
    for t in range(1, steps + 1):
        t0 = time.perf_counter()
        m = run.motions[t - 1]
        graph.add(
            gtsam.BetweenFactorPoint2(
                X(t - 1), X(t), m.delta, gtsam.noiseModel.Gaussian.Covariance(m.cov)
            )
        )
        guess = guess + m.delta
        values.insert(X(t), guess)
        fixes = [
            f
            for f in evidence[t].fixes(model.k, model.bandwidth)[:1]
            if f.support >= model.min_support
        ]
        for f in fixes:
            noise = gtsam.noiseModel.Robust.Create(
                gtsam.noiseModel.mEstimator.GemanMcClure.Create(1.0),
                gtsam.noiseModel.Gaussian.Covariance(model.covariance(f)),
            )
            graph.add(gtsam.PriorFactorPoint2(X(t), f.mean, noise))
        values = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
        gtsam.Marginals(graph, values).marginalCovariance(X(t))
        guess = values.atPoint2(X(t))
        times.append(time.perf_counter() - t0)
    return np.array(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2546)
    ap.add_argument("--loop-steps", type=int, default=300)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    world = toy_world(n_steps=args.steps, dim=256, query_noise=0.5, seed=0)
    evidence = DriveEvidence(world.aerial_map, world.queries)
    for t in range(len(evidence)):  # search and cluster outside the timings
        evidence[t].fixes(20, 20.0)
    run = draw_runs(world.truth, 1, 1.0, 4.0, seed=0)[0]
    out = {"steps": args.steps}
    step, _ = _timed_run(FactorGraphLocalizer("isam2"), run, evidence)
    out["isam2_step_ms_median"] = 1e3 * float(np.median(step))
    out["isam2_step_ms_p90"] = 1e3 * float(np.percentile(step, 90))
    step, _ = _timed_run(FactorGraphLocalizer("fixed_lag"), run, evidence)
    out["fixed_lag_step_ms_median"] = 1e3 * float(np.median(step))
    step, solve = _timed_run(
        FactorGraphLocalizer("smoother"), run, evidence, smoothed=True
    )
    out["smoother_whole_drive_s"] = float(step.sum() + solve)
    loc = FactorGraphLocalizer("smoother", gnc=True)
    step, solve = _timed_run(loc, run, evidence, smoothed=True)
    out["smoother_gnc_whole_drive_s"] = float(step.sum() + solve)
    loop = _rebuild_loop(FactorGraphLocalizer(), run, evidence, args.loop_steps)
    out["rebuild_loop_steps"] = args.loop_steps
    out["rebuild_loop_step_ms_median"] = 1e3 * float(np.median(loop))
    out["rebuild_loop_last_step_ms"] = 1e3 * float(loop[-10:].mean())
    from cvgraph.data.kitti import load_kitti_imu
    from cvgraph.graph.imu_gps import fuse_gps

    kitti = fuse_gps(load_kitti_imu())
    out["imu_kitti_keys"] = len(kitti["t"])
    out["imu_kitti_key_ms_median"] = 1e3 * float(np.median(kitti["step_s"]))
    print_figures(out, args.json)


if __name__ == "__main__":
    main()
