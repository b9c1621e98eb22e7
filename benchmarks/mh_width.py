"""Multi-hypothesis priors whose hypotheses are narrowed or widened: each
variant ``s`` scales the σ of the hypotheses after a step's largest by ``s``
(their covariance by s²), ``a<s>`` every hypothesis' (the same as
``graph.hypothesis_correlation_steps`` = 15 s²). Each is ``isam2:mh`` so
scaled, against ``isam2:fix`` and ``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_width.py \\
        --regime hard --seeds 7 --variants 1.5,2,3,0.85,0.7,0.5,a0.7 --nees

Measured (stop 38; repetitive city, development seed 7, 5 runs; mean error
m, complete / test): isam2:fix 5.25 / 6.02, isam2:mh 4.60 / 5.17; later
hypotheses σ × 1.5 / 2 / 3 4.72 / 5.34, 4.81 / 5.47, 4.90 / 5.62; × 0.85 /
0.7 / 0.5 4.56 / 5.09, 4.51 / 5.03, 4.45 / 4.97; every hypothesis × 0.7
4.25 / 4.78 (NEES ≤ 5.99 on 0.97–0.98 of test steps each). A narrower
hypothesis lets the null take a far alias sooner; the study of the
inflation over every hypothesis on six cities is in docs/results.md.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _regimes import graph_method, variant_study

import cvgraph_pf as pf


class ScaledMixture(pf.MixtureFix):
    """``MixtureFix`` whose hypotheses' covariances are scaled by ``s²``:
    all of them (``every``) or those after the largest."""

    s: float = 1.0
    every: bool = False

    def mixture(self, evidence, aerial_map):
        mix, fix, reason = super().mixture(evidence, aerial_map)
        if mix is None:
            return mix, fix, reason
        covs = np.array(mix.covs, dtype=np.float64)
        covs[0 if self.every else 1 :] *= self.s**2
        return replace(mix, covs=covs), fix, reason


def factory(spec: str):
    every = spec.startswith("a")
    s = float(spec.removeprefix("a"))

    def model_of(cfg):
        model = ScaledMixture.from_config(cfg.graph, cfg.ppf)
        model.s, model.every = s, every
        return model

    return graph_method(model_of)


def main() -> None:
    variant_study(
        __doc__, "isam2:mh-w", factory, "1.5,0.7,a0.7", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
