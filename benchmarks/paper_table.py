"""The paper's table on several city seeds: ``cvgraph compare`` per seed (and
per start), the error of every method on both drives, CAPF's and PPF's share
of steps inside ±3σ, and the evidence each seed's network gives.

    CVGRAPH_DATA=… python benchmarks/paper_table.py --seeds 0,1,2 \
        [--start known,unknown] [--set synthcity.style=grid …] [--json]

Each seed is its own city, drive and network (cached under the data root).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from cvgraph.config import load_config
from cvgraph.harness.compare import run_comparison

PAPER = {  # complete, test (m)
    "ppf": (8.24, 10.70),
    "capf": (6.89, 9.70),
    "capf unknown start": (6.8, 19.5),
}


def one(seed: int, start: str, overrides: list[str], methods: list[str]) -> dict:
    cfg = load_config(None, [*overrides, f"synthcity.seed={seed}"])
    out = Path(tempfile.mkdtemp(prefix="cvgraph-paper-")) / f"seed{seed}-{start}"
    t0 = time.perf_counter()
    result = run_comparison(
        cfg, "synthcity", methods, cfg.runs, start, out, progress=False
    )
    row = {"seed": seed, "start": start, "wall_s": round(time.perf_counter() - t0)}
    for r in result["metrics"]:
        band = min(r["within_3sigma_x"], r["within_3sigma_y"])
        row[f"{r['method']}/{r['split']}"] = {
            "mean": r["mean_error"],
            "std": r["std_error"],
            "inside_3sigma": band,
        }
    row["evidence"] = result["evidence"]
    row["out"] = str(out)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--start", default="known,unknown")
    ap.add_argument(
        "--methods", default="dr,ppf,capf,fg-isam2,fg-fixed-lag,fg-smoother"
    )
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for start in args.start.split(","):
        methods = args.methods.split(",") if start == "known" else ["dr", "capf"]
        for s in args.seeds.split(","):
            rows.append(one(int(s), start, args.overrides, methods))
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    for start in args.start.split(","):
        these = [r for r in rows if r["start"] == start]
        methods = [k.split("/")[0] for k in these[0] if k.endswith("/test")]
        print(f"\n{start} start: mean ± std error (m), inside ±3σ (worst axis)")
        print("| method | " + " | ".join(f"seed {r['seed']}" for r in these) + " |")
        print("|---|" + "---:|" * len(these))
        for m in methods:
            cells = []
            for r in these:
                c, t = r[f"{m}/complete"], r[f"{m}/test"]
                cells.append(
                    f"{c['mean']:.2f} / {t['mean']:.2f} "
                    f"({c['inside_3sigma']:.2f} / {t['inside_3sigma']:.2f})"
                )
            print(f"| {m} | " + " | ".join(cells) + " |")
        print(
            "| fix ≤ 25 m | "
            + " | ".join(
                f"{r['evidence']['complete']['fix_within_25m']:.2f} / "
                f"{r['evidence']['test']['fix_within_25m']:.2f}"
                for r in these
            )
            + " |"
        )
    print("\npaper (complete / test):", PAPER)


if __name__ == "__main__":
    main()
