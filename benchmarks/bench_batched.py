"""Five runs of a particle filter stepped together against one run alone.

The toy world (a 2546-step wandering drive, one aerial image per pose,
place-code descriptors, D = 256), its evidence one object per step (FAISS
top-k for the drive) and its aerial map (whose nearest-tile cells are then
built anew) fresh for each measurement, so that the one run and the batch
each pay for what they ask, first visits included; M = 200; each time the least of
``--repeats`` measurements (this machine's load moves single ones by half).
Also checks that the batched runs' means equal the lone runs' bit for bit.

    PYTHONPATH=. python benchmarks/bench_batched.py [--steps 2546] [--runs 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import cvgraph_pf as pf
from cvgraph.evidence.steps import DriveEvidence
from cvgraph.harness.runs import draw_runs
from cvgraph_pf.toy import toy_world


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2546)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--models", default="capf,ppf,fix,mh")
    args = ap.parse_args()
    world = toy_world(n_steps=args.steps, dim=256, query_noise=0.5, seed=1)
    runs = draw_runs(world.truth, args.runs, 1.0, 4.0, seed=0)

    def filt(model, r, amap):
        return pf.ParticleFilter(amap, model, 200, rng=100 + r)

    print("| model | one run, ms/step | five batched, ms/step | ratio | same means |")
    print("|---|---:|---:|---:|---|")
    models = {
        "capf": pf.CAPF(),
        "ppf": pf.PPF(),
        "fix": pf.RobustFix(),
        "mh": pf.MixtureFix(),
    }
    for name in args.models.split(","):
        model = models[name]
        ones, boths = [], []
        for _ in range(args.repeats):
            one, lone = _lone(world, runs, model, filt, args.runs)
            both, got = _batched(world, runs, model, filt, args.runs)
            ones.append(one)
            boths.append(both)
        same = all(np.array_equal(a, b) for a, b in zip(lone, got, strict=True))
        one, both, n = min(ones), min(boths), args.steps
        print(
            f"| {name} | {one / n * 1e3:.3f} | {both / n * 1e3:.3f} | "
            f"{both / one:.2f} × | {same} |",
            flush=True,
        )


def _fresh_map(world) -> pf.AerialMap:
    """The world's map anew, so a measurement pays for its own lookups."""
    return pf.AerialMap(world.aerial_map.xy, world.aerial_map.descriptors)


def _lone(world, runs, model, filt, n_runs):
    """The runs one after another, as before batching: run 0's time, all means."""
    amap = _fresh_map(world)
    ev = DriveEvidence(amap, world.queries)
    means = []
    for r in range(n_runs):
        f = filt(model, r, amap)
        f.start(runs[r].prior)
        t0 = time.perf_counter()
        out = [f.step(None, ev[0])]
        out += [f.step(m, ev[t]) for t, m in enumerate(runs[r].motions, 1)]
        if r == 0:
            one = time.perf_counter() - t0
        means.append(np.array([b.mean for b in out]))
    return one, means


def _batched(world, runs, model, filt, n_runs):
    amap = _fresh_map(world)
    ev = DriveEvidence(amap, world.queries)
    batch = pf.BatchedFilters([filt(model, r, amap) for r in range(n_runs)])
    batch.start([r.prior for r in runs])
    t0 = time.perf_counter()
    got = [[b.mean] for b in batch.step([None] * n_runs, ev[0])]
    for t in range(1, len(world.truth)):
        step = batch.step([r.motions[t - 1] for r in runs], ev[t])
        for r, b in enumerate(step):
            got[r].append(b.mean)
    return time.perf_counter() - t0, [np.array(g) for g in got]


if __name__ == "__main__":
    main()
