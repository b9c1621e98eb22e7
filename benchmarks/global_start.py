"""The global start on several city seeds and both regimes: each method with
``--start global`` and with the known start, per run: the steps and metres
until it converged, whether it did within 100 steps, and its error after
convergence against the known start's error over the same steps.

    CVGRAPH_DATA=… python benchmarks/global_start.py --seeds 0,1,2 \
        [--regimes default,grid,hard] [--methods pf:fix,isam2:mh,imu:mh,imu:fix]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _regimes import every_seed, regime_config, scratch_results

from cvgraph.harness.compare import run_comparison
from cvgraph.harness.files import read_errors_csv


def _errors(out: Path) -> dict:
    """Per (split, method, run): the error at every step."""
    blocks = read_errors_csv(out / "errors.csv")
    return {k: np.hypot(b["ex"], b["ey"]) for k, b in blocks.items()}


def one(regime: str, seed: int, methods: list[str]) -> list[dict]:
    cfg = regime_config(regime, seed)
    res = {}
    for start in ("global", "known"):
        with scratch_results("global") as out:
            res[start] = run_comparison(
                cfg, "synthcity", methods, cfg.runs, start, out, progress=False
            )
            res[start + "_errors"] = _errors(out)
    rows = []
    for p in res["global"]["per_run"]:
        key = (p["split"], p["method"], p["run"])
        step = p.get("start_steps")
        known = res["known_errors"][key]
        row = {
            "regime": regime,
            "seed": seed,
            "split": p["split"],
            "method": p["method"],
            "run": p["run"],
            "steps": step,
            "metres": p.get("start_metres"),
            "after": p.get("error_after_start"),
            "known_after": None if step is None else float(known[int(step) :].mean()),
        }
        rows.append(row)
    return rows


def report(rows: list[dict]) -> None:
    print(
        "| regime | seed | split | method | converged ≤ 100 steps | steps (median) "
        "| never | error after ÷ known |"
    )
    print("|---|---:|---|---|---:|---:|---:|---:|")
    keys = dict.fromkeys(
        (r["regime"], r["seed"], r["split"], r["method"]) for r in rows
    )
    for k in keys:
        these = [
            r for r in rows if (r["regime"], r["seed"], r["split"], r["method"]) == k
        ]
        done = [r for r in these if r["steps"] is not None]
        within = sum(r["steps"] <= 100 for r in done)
        ratio = (
            np.mean([r["after"] for r in done])
            / np.mean([r["known_after"] for r in done])
            if done
            else float("nan")
        )
        med = np.median([r["steps"] for r in done]) if done else float("nan")
        print(
            f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {within}/{len(these)} | {med:.0f} "
            f"| {len(these) - len(done)} | {ratio:.2f} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--regimes", default="default,hard")
    ap.add_argument("--methods", default="pf:fix,isam2:mh,imu:mh,imu:fix")
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args()
    names = args.methods.split(",")
    rows = every_seed(
        lambda g, s: one(g, s, names), args.regimes, args.seeds, args.json
    )
    report(rows)


if __name__ == "__main__":
    main()
