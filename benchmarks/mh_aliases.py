"""Can a step's clusters tell a near alias from the right place? Where the
largest used cluster is wrong (more than 25 m from the truth), the later
clusters that lie within 60 m of the truth — the ones a max-mixture can
choose at an estimate a few metres off — are split into right (within 25 m)
and near aliases (25–60 m), and the share right is printed by each cue the
step's retrieval offers: a cluster's support and the retrieval rank of its
best member. A cue that ``mh`` could weight or gate by would show a share
rising clearly with it.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_aliases.py \\
        --regime hard --seeds 7

Measured (stop 37; repetitive city): right on 0.951 / 0.916 / 0.879 of
such clusters on development seeds 7 / 8 / 9 and 0.902 / 0.911 on report
seeds 1 / 2; with 3 members 0.856 / 0.917 / 0.632, best member ranked 7th
or later 0.66–0.88, 8 or 9 members 0.97–1.00 (``mh_cues.py`` tries gates).
Recurrence (stop 42; the cluster carried back ``LAG`` steps by the true
motion): on seeds 7 / 8 / 9 / 3 / 4 / 0 / 1 / 2 a recurring cluster is right
0.998 / 0.988 / 0.997 / 0.992 / 0.997 / 1.000 / 0.982 / 0.988, one that has
not 0.847 / 0.701 / 0.729 / 0.763 / 0.691 / 0.794 / 0.771 / 0.664
(``mh_persist.py`` tries it as a gate and a weight).
"""

from __future__ import annotations

import numpy as np
from _regimes import regime_config, study_parser
from mh_steps import NEAR_M, split_evidence

from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors

REACH_M = 60.0
RANKS = ((0, 1), (1, 3), (3, 6), (6, 10), (10, 20))
LAG, RECUR_M = 10, 15.0  # a right place recurs; an alias slides along the street


def best_rank(evidence, fix) -> int:
    """The retrieval rank of ``fix``'s best member (members are kept in
    retrieval order) among the step's top ``fix.k``."""
    top = evidence.top_k(fix.k)[0]
    return int(np.flatnonzero(top == fix.members[0])[0])


def recurrence(means: list[np.ndarray], xy: np.ndarray, t: int, mean) -> float:
    """How far (m) the nearest cluster of step ``t − LAG`` lies from ``mean``
    carried back by the true motion (inf where that step had none)."""
    if t < LAG or not len(means[t - LAG]):
        return np.inf
    back = mean - (xy[t] - xy[t - LAG])
    return float(np.min(np.linalg.norm(means[t - LAG] - back, axis=1)))


def later_clusters(regime: str, seed: int) -> np.ndarray:
    """Rows ``(support, best rank, error m, largest near, recurrence m)`` of
    every later used cluster of both drives."""
    cfg = regime_config(regime, seed)
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    rows = []
    for split in ("complete", "test"):
        seq, ev, fixes = split_evidence(cfg, resolved, ds, desc, split)
        xy = np.asarray(seq.xy, dtype=np.float64)
        used = [fixes.select(e)[0] if e.valid else [] for e in ev]
        means = [np.array([f.mean for f in u]).reshape(-1, 2) for u in used]
        for t in range(len(xy)):
            if len(used[t]) < 2:
                continue
            first_near = np.linalg.norm(used[t][0].mean - xy[t]) <= NEAR_M
            for f in used[t][1:]:
                err = float(np.linalg.norm(f.mean - xy[t]))
                back = recurrence(means, xy, t, f.mean)
                rows.append((f.support, best_rank(ev[t], f), err, first_near, back))
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


def main() -> None:
    args = study_parser(__doc__, "7", "hard").parse_args()
    for s in args.seeds.split(","):
        support, rank, err, first_near, back = later_clusters(args.regime, int(s)).T
        reach = (first_near == 0) & (err <= REACH_M)
        right = err <= NEAR_M
        print(
            f"\n{args.regime} seed {s}: {int(reach.sum())} later clusters within "
            f"{REACH_M:.0f} m where the largest is wrong, right "
            f"{right[reach].mean():.3f}"
        )
        print("| cue | clusters | share right |\n|---|---:|---:|")
        for v in np.unique(support[reach]).astype(int):
            m = reach & (support == v)
            print(f"| support {v} | {int(m.sum())} | {right[m].mean():.3f} |")
        for lo, hi in RANKS:
            m = reach & (rank >= lo) & (rank < hi)
            if m.any():
                share = right[m].mean()
                print(f"| best rank {lo}–{hi - 1} | {int(m.sum())} | {share:.3f} |")
        for name, m in (("", back <= RECUR_M), ("not ", back > RECUR_M)):
            m = reach & m
            if not m.any():
                continue
            print(
                f"| {name}recurred {LAG} steps back within {RECUR_M:.0f} m "
                f"| {int(m.sum())} | {right[m].mean():.3f} |"
            )


if __name__ == "__main__":
    main()
