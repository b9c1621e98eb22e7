"""Evidence on unseen streets, per city seed: retrieval recall and fix accuracy
of the project's network on the test and complete drives, each against the
database that ``cvgraph compare`` uses (``evidence.database``).

    CVGRAPH_DATA=… python benchmarks/evidence_study.py --seeds 0,1,2 \
        [--set synthcity.style=grid …] [--json]

Each seed generates its city and trains its own network (cached under the data
root), so a row is what a user gets with ``--set synthcity.seed=S``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors, model_dir
from cvgraph.evidence.accuracy import fix_errors, summarise
from cvgraph.evidence.database import split_map
from cvgraph.evidence.recall import split_recall
from cvgraph.evidence.steps import DriveEvidence


def study(overrides: list[str], seed: int) -> dict:
    cfg = load_config(None, [*overrides, f"synthcity.seed={seed}"])
    t0 = time.perf_counter()
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    t_data = time.perf_counter() - t0
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    meta = json.loads((model_dir(resolved, cfg.train) / "model.json").read_text())
    row = {
        "seed": seed,
        "data_s": round(t_data, 1),
        "train_s": round(meta["history"][-1]["seconds"], 1),
        "epochs": len(meta["history"]),
        "val": {k: v for k, v in meta["history"][-1].items() if "recall" in k},
    }
    db = cfg.evidence.database
    for split in ("test", "complete"):
        rec = split_recall(ds, split, resolved.aerial_variant, desc, db)
        amap = split_map(ds, split, resolved.aerial_variant, desc, db)
        seq = ds.split(split)
        queries = desc.ground[np.isin(ds.drive.ids, seq.ids)]
        ev = DriveEvidence(amap, queries, cfg.evidence.k_max)
        acc = summarise(fix_errors(ev, seq.xy, cfg.ppf.k, cfg.ppf.bandwidth))
        row[split] = {
            "recall_top1pct": rec["recall_top1pct"],
            "recall_top10pct": rec["recall_top10pct"],
            "n_aerial": rec["n_aerial"],
            **acc.as_dict(),
        }
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [study(args.overrides, int(s)) for s in args.seeds.split(",")]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(
        "| seed | test r@1% | r@10% | fix≤25 m | top-1≤25 m | median m | longest bad "
        "| complete fix≤25 m | train s |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        t, c = r["test"], r["complete"]
        print(
            f"| {r['seed']} | {t['recall_top1pct']:.3f} | {t['recall_top10pct']:.3f} "
            f"| {t['fix_within_25m']:.3f} | {t['top1_within_25m']:.3f} "
            f"| {t['median_fix_error']:.1f} | {t['longest_bad_run']} "
            f"| {c['fix_within_25m']:.3f} | {r['train_s']:.0f} |"
        )


if __name__ == "__main__":
    main()
