"""Where ``isam2:mh`` gains on or loses to ``isam2:fix``, by what a step's
hypotheses held: its largest used cluster within 25 m of the truth, only a
later one, none of them. Per drive, the share of steps of each kind, each
method's mean error over them (5 runs), and each kind's part of the
difference in mean error; then the 50-step windows where ``mh`` loses most.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_steps.py \\
        --regime hard --seeds 1
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _regimes import regime_config, scratch_results, study_parser

import cvgraph_pf as pf
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors
from cvgraph.evidence.database import split_map
from cvgraph.evidence.steps import DriveEvidence
from cvgraph.harness.compare import run_comparison
from cvgraph.harness.files import read_errors_csv

NEAR_M = 25.0
WINDOW = 50
METHODS = ("isam2:fix", "isam2:mh")


def step_errors(out: Path) -> dict:
    """``{(split, method): (runs, steps) errors in m}`` from errors.csv."""
    blocks = read_errors_csv(out / "errors.csv")
    by: dict = {}
    for (split, method, _run), blk in sorted(blocks.items()):
        by.setdefault((split, method), []).append(np.hypot(blk["ex"], blk["ey"]))
    return {k: np.array(v) for k, v in by.items()}


def split_evidence(cfg, resolved, ds, desc, split: str):
    """``(sequence, evidence, mh's fix model)`` of ``split``'s drive, on the
    database ``compare`` uses for it."""
    fixes = pf.MixtureFix.from_config(cfg.graph, cfg.ppf).fixes
    amap = split_map(ds, split, resolved.aerial_variant, desc, cfg.evidence.database)
    seq = ds.split(split)
    ev = DriveEvidence(
        amap, desc.ground[np.isin(ds.drive.ids, seq.ids)], cfg.evidence.k_max
    )
    return seq, ev, fixes


def hypothesis_kinds(cfg, resolved, ds, desc, split: str) -> dict[str, np.ndarray]:
    """Per step of ``split``: which of its used clusters lie near the truth."""
    seq, ev, fixes = split_evidence(cfg, resolved, ds, desc, split)
    n = len(seq.xy)
    first, later, used = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    for t in range(n):
        if not ev[t].valid:
            continue
        clusters, _, _ = fixes.select(ev[t])
        near = [np.linalg.norm(f.mean - seq.xy[t]) <= NEAR_M for f in clusters]
        used[t] = bool(near)
        first[t] = bool(near) and near[0]
        later[t] = any(near) and not near[0]
    return {
        "largest near": first,
        "only a later near": later,
        "none near": used & ~first & ~later,
        "no fix": ~used,
    }


def main() -> None:
    args = study_parser(__doc__, "1", "hard").parse_args()
    fix, mh = METHODS
    for s in args.seeds.split(","):
        cfg = regime_config(args.regime, int(s))
        with scratch_results("mh-steps") as out:
            run_comparison(
                cfg, "synthcity", list(METHODS), cfg.runs, "known", out, progress=False
            )
            errors = step_errors(out)
        resolved = resolve("synthcity", cfg)
        ds = resolved.load()
        desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
        for split in ("complete", "test"):
            ea, eb = errors[(split, fix)].mean(0), errors[(split, mh)].mean(0)
            n = len(ea)
            print(
                f"\n{args.regime} seed {s}, {split}: "
                f"{fix} {ea.mean():.2f}, {mh} {eb.mean():.2f} m"
            )
            print(f"| steps | share | {fix} | {mh} | part of the difference (m) |")
            print("|---|---:|---:|---:|---:|")
            for kind, mask in hypothesis_kinds(cfg, resolved, ds, desc, split).items():
                if mask.any():
                    print(
                        f"| {kind} | {mask.mean():.3f} | {ea[mask].mean():.2f} "
                        f"| {eb[mask].mean():.2f} "
                        f"| {(eb[mask] - ea[mask]).sum() / n:+.3f} |"
                    )
            diff = np.convolve(eb - ea, np.ones(WINDOW) / WINDOW, "valid")
            worst = int(np.argmax(diff))
            print(
                f"worst {WINDOW}-step window: steps {worst}–{worst + WINDOW}, "
                f"{mh} {diff[worst]:+.2f} m"
            )


if __name__ == "__main__":
    main()
