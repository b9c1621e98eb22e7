"""A 50 000-step drive through the graph and the filters: is a step at the
end as quick as one at the start, and what does the whole-drive smoother
cost? (iSAM2 holding the whole drive, with ``graph.window_steps`` auto — the
default: whole for 5000 steps, then restarted every 1000 — and with 1000.)

The drive is cvgraph_pf's toy world (a wandering 2 m-a-step path, one aerial
image per pose, place-code descriptors, D = 256; 50 000 aerial images), its
evidence one FAISS search for the whole drive, the measurement model each
method's default (the graph's robust fix, the paper's CAPF and PPF). Each
method runs the whole drive once (one run of common random numbers).

    PYTHONPATH=. python benchmarks/bench_long_drive.py [--steps 50000] [--json]
    (``--methods isam2,smoother`` runs some of them)
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import psutil
from _output import print_figures

import cvgraph_pf as pf
from cvgraph.evidence.steps import DriveEvidence
from cvgraph.graph import FactorGraphLocalizer
from cvgraph.harness.runs import draw_runs
from cvgraph_pf.toy import toy_world

WINDOW = 1000  # steps at the start and at the end compared


def _run(estimator, run, evidence, smoothed=False):
    """Per-step seconds, the end's solve (smoothers), and the mean error."""
    times, causal = [], []
    estimator.start(run.prior)
    estimator.step(None, evidence[0])
    for t, m in enumerate(run.motions, start=1):
        t0 = time.perf_counter()
        belief = estimator.step(m, evidence[t])
        times.append(time.perf_counter() - t0)
        causal.append(belief.mean)
    t0 = time.perf_counter()
    beliefs = estimator.track() if smoothed else None
    solve = time.perf_counter() - t0
    means = np.array([b.mean for b in beliefs[1:]]) if smoothed else np.array(causal)
    return np.array(times), solve, means


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--methods", help="comma list (default: all)")
    args = ap.parse_args()
    proc = psutil.Process()
    t0 = time.perf_counter()
    world = toy_world(n_steps=args.steps, dim=256, query_noise=0.5, seed=0)
    evidence = DriveEvidence(world.aerial_map, world.queries)
    out = {"steps": args.steps, "evidence_s": time.perf_counter() - t0}
    for t in range(len(evidence)):  # cluster outside the timings
        evidence[t].fixes(20, 20.0)
    run = draw_runs(world.truth, 1, 1.0, 4.0, seed=0)[0]
    truth = world.truth[1:]
    methods = {
        "isam2": (FactorGraphLocalizer("isam2", window_steps=None), False),
        "isam2_auto": (FactorGraphLocalizer("isam2"), False),
        "isam2_window1000": (FactorGraphLocalizer("isam2", window_steps=1000), False),
        "fixed_lag": (FactorGraphLocalizer("fixed_lag"), False),
        "pf_capf": (pf.ParticleFilter(world.aerial_map, pf.CAPF(), rng=0), False),
        "pf_ppf": (pf.ParticleFilter(world.aerial_map, pf.PPF(), rng=0), False),
        "smoother": (FactorGraphLocalizer("smoother"), True),
    }
    if args.methods:
        methods = {k: methods[k] for k in args.methods.split(",")}
    for name, (estimator, smoothed) in methods.items():
        rss0 = proc.memory_info().rss
        step, solve, means = _run(estimator, run, evidence, smoothed)
        first = float(np.median(step[:WINDOW]))
        last = float(np.median(step[-WINDOW:]))
        out[f"{name}_step_ms_first_{WINDOW}"] = first * 1e3
        out[f"{name}_step_ms_last_{WINDOW}"] = last * 1e3
        out[f"{name}_last_over_first"] = last / first
        out[f"{name}_mean_error_m"] = float(
            np.linalg.norm(means - truth, axis=1).mean()
        )
        if smoothed:
            out[f"{name}_whole_drive_s"] = float(step.sum() + solve)
            out[f"{name}_solve_s"] = solve
            out[f"{name}_rss_growth_mb"] = (proc.memory_info().rss - rss0) / 2**20
        print(name, {k: v for k, v in out.items() if k.startswith(name)}, flush=True)
    print_figures(out, args.json)


if __name__ == "__main__":
    main()
