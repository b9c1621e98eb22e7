"""Why iSAM2 and the particle filter differ with the same model (``fix``, or
``--model mh``):
the filter with more particles (does 200 weigh a bounded kernel too
coarsely?) and iSAM2 that never relinearises (a past fix keeps the weight it
had when it arrived, as a filter's past weights are spent).

    CVGRAPH_DATA=… PYTHONPATH=. python benchmarks/graph_vs_filter.py --seeds 0,1,2

Measured (README, "Estimator × measurement model"; hard seeds 0–2, default
seed 0): iSAM2 never relinearised is within 1–2 % of the filter with 5000
particles; relinearising is most of iSAM2's edge, particle count the rest. With
``--model mh`` (default seed 0) neither is: pf:mh 5.54 / 6.59, 5000
particles 5.41 / 6.57, iSAM2 never relinearised 4.95 / 5.97, iSAM2 4.89 /
5.90.
"""

from __future__ import annotations

from dataclasses import replace
from unittest import mock

import gtsam
from _regimes import error_table, graph_method, study_parser

import cvgraph_pf as pf
from cvgraph.graph import FactorGraphLocalizer, localizer
from cvgraph.harness import methods


def more_particles(n: int, model_name: str):
    def build(cfg, amap, rng):
        model = methods.MODELS[model_name](cfg)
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


def never_relinearised(model_name: str):
    return graph_method(methods.MODELS[model_name], localizer=NeverRelinearised)


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--particles", default="1000,5000")
    ap.add_argument("--model", default="fix", choices=("fix", "mh"))
    args = ap.parse_args()
    m = args.model
    names = [f"pf:{m}", f"isam2:{m}"]
    for n in filter(None, args.particles.split(",")):
        methods.register(f"pf:{m}-{n}", more_particles(int(n), m))
        names.append(f"pf:{m}-{n}")
    methods.register(f"isam2:{m}-norelin", never_relinearised(m), timed=True)
    names.append(f"isam2:{m}-norelin")
    error_table(names, args.regime, args.seeds)


if __name__ == "__main__":
    main()
