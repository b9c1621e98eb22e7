"""The estimator × measurement-model table on several city seeds and both
regimes: ``cvgraph compare --factorial`` (known start) per seed, and the
issue-12 ratios computed from it.

    CVGRAPH_DATA=… python benchmarks/factorial_table.py --seeds 0,1,2 \
        [--regimes default,hard] [--json OUT.json]

``default`` is the built-in varied city; ``hard`` is ``configs/hard.yaml``
(the repetitive grid). Each seed is its own city, drive and network, cached
under the data root.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from _regimes import every_seed, regime_config

from cvgraph.harness.compare import run_comparison
from cvgraph.harness.methods import ESTIMATORS, MODELS, factorial

KEYS = ("mean_error", "nees_within_95", "within_3sigma_x", "within_3sigma_y", "step_ms")
VELOCITY_GRAPHS = ("isam2", "fixed-lag", "smoother")  # on the velocity odometry
GRAPHS = (*VELOCITY_GRAPHS, "imu")  # the graph estimators


def one(regime: str, seed: int) -> dict:
    cfg = regime_config(regime, seed)
    out = Path(tempfile.mkdtemp(prefix="cvgraph-factorial-")) / f"{regime}-{seed}"
    t0 = time.perf_counter()
    result = run_comparison(
        cfg, "synthcity", factorial(), cfg.runs, "known", out, progress=False
    )
    cells = {
        f"{r['method']}/{r['split']}": {k: r[k] for k in KEYS}
        for r in result["metrics"]
    }
    return {
        "regime": regime,
        "seed": seed,
        "wall_s": round(time.perf_counter() - t0),
        "cells": cells,
        "out": str(out),
    }


def _err(row: dict, method: str, split: str) -> float:
    cell = row["cells"].get(f"{method}/{split}")
    return float("nan") if cell is None else cell["mean_error"]


def _nees(cell: dict) -> float:
    return cell["nees_within_95"]


def _worse_axis(cell: dict) -> float:
    return min(cell["within_3sigma_x"], cell["within_3sigma_y"])


def _worst_graph(row: dict, model: str, measure, graphs=GRAPHS) -> float:
    """The least ``measure`` of ``model`` over the ``graphs`` estimators that
    ran it, both drives."""
    return min(
        measure(c)
        for e in graphs
        for sp in ("complete", "test")
        if (c := row["cells"].get(f"{e}:{model}/{sp}")) is not None
    )


def report(rows: list[dict]) -> None:
    for regime in dict.fromkeys(r["regime"] for r in rows):
        these = [r for r in rows if r["regime"] == regime]
        seeds = ", ".join(str(r["seed"]) for r in these)
        print(f"\n{regime} city, seeds {seeds}: mean error (m), complete / test,")
        print("averaged over the seeds (5 runs each)")
        print("| estimator | " + " | ".join(MODELS) + " |")
        print("|---|" + "---:|" * len(MODELS))
        for e in ESTIMATORS:
            cells = []
            for m in MODELS:
                c = np.mean([_err(r, f"{e}:{m}", "complete") for r in these])
                t = np.mean([_err(r, f"{e}:{m}", "test") for r in these])
                cells.append("—" if np.isnan(c) else f"{c:.2f} / {t:.2f}")
            print(f"| {e} | " + " | ".join(cells) + " |")
        print("\nper seed, test drive: ratios")
        for r in these:
            capf = _err(r, "pf:capf", "test")
            same = {
                m: _err(r, f"isam2:{m}", "test") / _err(r, f"pf:{m}", "test")
                for m in MODELS
            }
            causal = {
                f"{e}:{m}": _err(r, f"{e}:{m}", "test")
                for e in ("pf", "isam2", "fixed-lag", "imu")
                for m in MODELS
                if f"{e}:{m}/test" in r["cells"]
            }
            best = min(causal, key=causal.get)
            mh = {
                e: _err(r, f"{e}:mh", "test") / _err(r, f"{e}:fix", "test")
                for e in ("isam2", "smoother", "imu")
            }
            graphs = [m for m in MODELS if f"isam2:{m}/test" in r["cells"]]
            cons = {m: _worst_graph(r, m, _nees) for m in graphs}
            sigma3 = {m: _worst_graph(r, m, _worse_axis) for m in graphs}
            if "capf" in cons:  # imu:capf has no filter site (see the README)
                for shares, measure in ((cons, _nees), (sigma3, _worse_axis)):
                    shares["capf, velocity graphs"] = _worst_graph(
                        r, "capf", measure, VELOCITY_GRAPHS
                    )
            print(
                f"seed {r['seed']}: isam2÷pf same model "
                + ", ".join(f"{m} {v:.2f}" for m, v in same.items())
                + f"; best causal {best} {causal[best] / capf:.2f}×CAPF; "
                f"smoother:fix {_err(r, 'smoother:fix', 'test') / capf:.2f}×CAPF, "
                f"smoother:mh {_err(r, 'smoother:mh', 'test') / capf:.2f}×CAPF; "
                "mh÷fix "
                + ", ".join(f"{e} {v:.2f}" for e, v in mh.items())
                + "; worst graph NEES share "
                + ", ".join(f"{m} {v:.2f}" for m, v in cons.items())
                + "; worst graph ±3σ axis "
                + ", ".join(f"{m} {v:.2f}" for m, v in sigma3.items())
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--regimes", default="default,hard")
    ap.add_argument("--json", help="also write the rows to this file")
    ap.add_argument("--report", help="only print the report of this JSON file")
    args = ap.parse_args()
    if args.report:
        report(json.loads(Path(args.report).read_text()))
        return
    report(every_seed(lambda g, s: [one(g, s)], args.regimes, args.seeds, args.json))


if __name__ == "__main__":
    main()
