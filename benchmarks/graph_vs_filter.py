"""Why iSAM2 and the particle filter differ with the same model (``fix``):
the filter with more particles (does 200 weigh a bounded kernel too
coarsely?) and iSAM2 that never relinearises (a past fix keeps the weight it
had when it arrived, as a filter's past weights are spent).

    CVGRAPH_DATA=… PYTHONPATH=. python benchmarks/graph_vs_filter.py --seeds 0,1,2

Measured (README, "Estimator × measurement model"; hard seeds 0–2, default
seed 0): iSAM2 never relinearised is within 1–2 % of the filter with 5000
particles; relinearising is most of iSAM2's edge, particle count the rest.
"""

from __future__ import annotations

from dataclasses import replace
from unittest import mock

import gtsam
from _regimes import error_table, graph_method, study_parser

import cvgraph_pf as pf
from cvgraph.graph import FactorGraphLocalizer, localizer
from cvgraph.harness import methods


def more_particles(n: int):
    def build(cfg, amap, rng):
        model = pf.RobustFix.from_config(cfg.graph, cfg.ppf)
        return pf.ParticleFilter.from_config(
            replace(cfg.filter, n_particles=n), amap, model, rng
        )

    return build


class NeverRelinearised(FactorGraphLocalizer):
    """iSAM2 whose linear points never move (threshold and skip unreachable)."""

    def start(self, prior):
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(1e9)
        params.relinearizeSkip = 1_000_000_000
        with mock.patch.object(localizer, "_new_isam2", lambda: gtsam.ISAM2(params)):
            return super().start(prior)


never_relinearised = graph_method(
    lambda cfg: pf.RobustFix.from_config(cfg.graph, cfg.ppf),
    localizer=NeverRelinearised,
)


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--particles", default="1000,5000")
    args = ap.parse_args()
    names = ["pf:fix", "isam2:fix"]
    for n in args.particles.split(","):
        methods.register(f"pf:fix-{n}", more_particles(int(n)))
        names.append(f"pf:fix-{n}")
    methods.register("isam2:fix-norelin", never_relinearised, timed=True)
    names.append("isam2:fix-norelin")
    error_table(names, args.regime, args.seeds)


if __name__ == "__main__":
    main()
