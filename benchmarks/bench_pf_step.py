"""Time one particle-filter step at the paper's scale, beside a per-particle loop.

N = 2546 aerial images, D = 4096 float32 descriptors (place codes, so the filter
really tracks and its particle cloud keeps a realistic spread), M = 200, 1000
and 10 000 particles, CAPF and PPF. Each step gets a fresh query, so its
descriptor distances are part of the time. Run:

    .venv/bin/python benchmarks/bench_pf_step.py [--steps 600] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

# The script's own folder is on sys.path when it is run as a script.
from reference_loop import LoopFilter

import cvgraph_pf as pf
from cvgraph_pf.toy import PAPER_PAIRING_SIGMA, curved_drive, place_codes

N, D = 2546, 4096


def scenario(seed: int = 0):
    rng = np.random.default_rng(seed)
    truth = curved_drive(N, 1.8, rng)
    codes = place_codes(truth, D, 15.0, rng)
    geotags = truth + rng.normal(0, PAPER_PAIRING_SIGMA, truth.shape)
    queries = codes + rng.normal(0, 0.5 / np.sqrt(D), codes.shape).astype(np.float32)
    queries /= np.linalg.norm(queries, axis=1, keepdims=True)
    odo = np.diff(truth, axis=0) + rng.normal(0, 1.0, (N - 1, 2))
    return truth, pf.AerialMap(geotags, codes), queries, odo


def time_ours(amap, truth, queries, odo, likelihood, m, steps):
    filt = pf.ParticleFilter(amap, likelihood, n_particles=m, rng=1)
    filt.start(pf.Gaussian.isotropic(truth[0], 4.0))
    motions = [pf.Motion.isotropic(d, 1.0) for d in odo[:steps]]
    times, err = [], []
    for t in range(1, steps + 1):
        t0 = time.perf_counter()
        b = filt.step(motions[t - 1], queries[t])
        times.append(time.perf_counter() - t0)
        err.append(np.linalg.norm(b.mean - truth[t]))
    return np.array(times), float(np.mean(err))


def time_loop(amap, truth, queries, odo, method, m, steps):
    xy = np.asarray(amap.xy)
    desc = np.asarray(amap.descriptors)
    filt = LoopFilter(xy, desc, method, m, np.random.default_rng(1))
    filt.start(truth[0], 4.0)
    times = []
    for t in range(1, steps + 1):
        t0 = time.perf_counter()
        filt.step(odo[t - 1], 1.0, queries[t])
        times.append(time.perf_counter() - t0)
    return np.array(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600, help="steps timed at M = 200")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = ap.parse_args()
    truth, amap, queries, odo = scenario()
    rows = []
    for m in (200, 1000, 10_000):
        steps = max(50, args.steps * 200 // m) if m > 200 else args.steps
        loop_steps = max(5, min(steps, 60 * 200 // m))
        for name, lik in (("capf", pf.CAPF()), ("ppf", pf.PPF())):
            ours, err = time_ours(amap, truth, queries, odo, lik, m, steps)
            loop = time_loop(amap, truth, queries, odo, name, m, loop_steps)
            rows.append(
                {
                    "method": name,
                    "particles": m,
                    "steps": steps,
                    "median_us": float(np.median(ours) * 1e6),
                    "p90_us": float(np.percentile(ours, 90) * 1e6),
                    "loop_steps": loop_steps,
                    "loop_median_us": float(np.median(loop) * 1e6),
                    "speedup": float(np.median(loop) / np.median(ours)),
                    "mean_error_m": err,
                }
            )
    meta = {
        "N": N,
        "D": D,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps({"meta": meta, "rows": rows}, indent=2))
        return
    print(f"one filter step, N={N} aerial images, D={D}, {meta}")
    print(
        "| method | M | ours median µs | p90 µs | loop median µs | speed-up | err m |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['method']} | {r['particles']} | {r['median_us']:.0f} | "
            f"{r['p90_us']:.0f} | {r['loop_median_us']:.0f} | {r['speedup']:.0f}× | "
            f"{r['mean_error_m']:.1f} |"
        )


if __name__ == "__main__":
    main()
