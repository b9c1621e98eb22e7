"""The issue-5 measurement: dead reckoning, CAPF, PPF and the factor graph
(iSAM2, fixed lag, smoother) on synthcity with the same descriptors, the same
odometry noise and the same start in each of R runs (paper defaults: 200
particles, σ0 = 4 m, odometry σ = 1 m per step, 5 runs). Needs the project's
trained descriptors (made on first use, about 2½ minutes). Until
``cvgraph compare`` lands this is the command:

    .venv/bin/python benchmarks/graph_vs_filter.py [--runs 5] [--methods …] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import cvgraph_pf as pf
from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors
from cvgraph.evidence.steps import DriveEvidence
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness.metrics import track_metrics
from cvgraph.harness.runs import dead_reckoning, draw_runs, run_estimator

KEYS = ("mean_error", "std_error", "within_3sigma_x", "within_3sigma_y", "nees")


def _one(method: str, run, amap, evidence, truth, cfg) -> dict:
    if method == "dr":
        track = dead_reckoning(run)
        var = cfg.start.sigma**2 + cfg.odometry.sigma**2 * np.arange(len(track))
        return track_metrics(truth, track, var[:, None, None] * np.eye(2))
    if method in ("capf", "ppf"):
        lik = (
            pf.CAPF()
            if method == "capf"
            else pf.PPF(cfg.ppf.k, cfg.ppf.sigma_o_cov(), cfg.ppf.bandwidth)
        )
        rng = np.random.default_rng([run.index, sum(map(ord, method))])
        est = pf.ParticleFilter(
            amap, lik, cfg.filter.n_particles, cfg.filter.resampler, rng=rng
        )
        track = run_estimator(est, run, evidence)
    else:
        mode = {
            "fg-isam2": "isam2",
            "fg-fixed-lag": "fixed_lag",
            "fg-smoother": "smoother",
        }
        est = FactorGraphLocalizer(mode[method])
        track = run_estimator(est, run, evidence, smoothed=method == "fg-smoother")
    out = track_metrics(truth, track.mean, track.cov)
    out["step_ms"] = 1e3 * float(np.median(track.step_s))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument(
        "--methods", default="dr,capf,ppf,fg-isam2,fg-fixed-lag,fg-smoother"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cfg = load_config()
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    aerial = ds.aerial(resolved.aerial_variant)
    rows = aerial.positions(ds.drive.aerial_id)
    amap = pf.AerialMap(aerial.xy[rows], desc.aerial[rows])  # the drive's aerial map
    results = []
    for split in ("complete", "test"):
        mask = (
            np.ones(len(ds.drive), bool)
            if split == "complete"
            else ds.drive.split == split
        )
        truth = ds.drive.xy[mask]
        evidence = DriveEvidence(amap, desc.ground[mask])
        runs = draw_runs(
            truth, args.runs, cfg.odometry.sigma, cfg.start.sigma, cfg.seed
        )
        for method in args.methods.split(","):
            t0 = time.perf_counter()
            per_run = [_one(method, r, amap, evidence, truth, cfg) for r in runs]
            row = {
                "split": split,
                "method": method,
                "n_steps": int(mask.sum()),
                "runs": args.runs,
                "wall_s": time.perf_counter() - t0,
            }
            for key in (*KEYS, "step_ms"):
                vals = [p[key] for p in per_run if key in p]
                if vals:
                    row[key] = float(np.mean(vals))
            results.append(row)
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print("| split | method | mean ± std (m) | in ±3σ x / y | NEES | ms/step |")
    print("|---|---|---:|---:|---:|---:|")
    for r in results:
        err = f"{r['mean_error']:.2f} ± {r['std_error']:.2f}"
        band = f"{r['within_3sigma_x']:.3f} / {r['within_3sigma_y']:.3f}"
        print(
            f"| {r['split']} | {r['method']} | {err} | {band} | {r['nees']:.3g} | "
            f"{r.get('step_ms', 0):.2f} |"
        )


if __name__ == "__main__":
    main()
