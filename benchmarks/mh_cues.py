"""Multi-hypothesis priors whose later hypotheses must show a retrieval cue:
``rank/R`` keeps a cluster after the largest only if one of its members is
among the step's ``R`` nearest aerial images, ``support/S`` only if it has at
least ``S`` members. ``benchmarks/mh_aliases.py`` found near aliases commoner
among low-support, low-rank clusters; since an alias pulls the track off
while a dropped right cluster only leaves it to the odometry for a step, a
gate might pay even where it drops more right clusters than aliases. Each
variant is ``isam2:mh`` so gated, against ``isam2:fix`` and ``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_cues.py \\
        --regime hard --seeds 7,8,9 --variants rank/3,rank/6,support/5

Measured (stop 37; repetitive city, 5 runs, mean error m, complete / test):
seed 7 isam2:fix 5.25 / 6.02, isam2:mh 4.60 / 5.17, rank/3 4.71 / 5.31,
rank/6 4.65 / 5.25, rank/10 4.62 / 5.22, support/5 4.71 / 5.25, support/6
4.82 / 5.34; seed 8 mh 4.70 / 5.39, rank/6 4.73 / 5.45, support/5 4.75 /
5.48; seed 9 mh 4.89 / 5.62, rank/6 4.91 / 5.71, support/5 4.95 / 5.78.
Every gate is worse: the right clusters it drops cost more than the
aliases it removes, so ``mh`` keeps every cluster.
"""

from __future__ import annotations

from dataclasses import dataclass

from _regimes import graph_method, variant_study
from mh_aliases import best_rank

import cvgraph_pf as pf


@dataclass
class CuedFixes(pf.FixModel):
    """A fix model whose clusters after the largest need a member ranked
    below ``rank`` and at least ``support`` members."""

    rank: int = 10**9
    support: int = 0

    def select(self, evidence):
        used, fix, reason = super().select(evidence)
        later = [
            f
            for f in used[1:]
            if f.support >= self.support and best_rank(evidence, f) < self.rank
        ]
        return used[:1] + later, fix, reason


def factory(spec: str):
    cue, value = spec.split("/")
    if cue not in ("rank", "support"):
        raise SystemExit(f"mh_cues: a variant is rank/R or support/S, got {spec!r}")

    def model_of(cfg):
        model = pf.MixtureFix.from_config(cfg.graph, cfg.ppf)
        model.fixes = CuedFixes(**vars(model.fixes), **{cue: int(value)})
        return model

    return graph_method(model_of)


def main() -> None:
    variant_study(
        __doc__, "isam2:mh-", factory, "rank/6,support/5", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
