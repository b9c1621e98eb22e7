"""Multi-hypothesis priors whose later hypotheses are gated at the graph's
prediction: a cluster after a step's largest stays a hypothesis only if its
squared Mahalanobis distance from the prediction (its covariance plus the
prediction's) is at most ``g²``. If the wrong hypotheses that ``mh`` takes
where no cluster is right were far from the estimate, a gate would drop
them. Each variant is ``isam2:mh`` so gated, against ``isam2:fix`` and
``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_gate.py \\
        --regime hard --seeds 7 --variants 2,6,12 --nees

Measured (stop 32; repetitive city, development seed 7, 5 runs; mean error
m, complete / test): isam2:fix 5.22 / 5.82, isam2:mh 4.58 / 5.07, g² = 2 /
6 / 12 4.58 / 5.08, 4.58 / 5.07, 4.58 / 5.07 (NEES ≤ 5.99 share 0.99 / 0.98
each). Even g² = 2 (about 18 m for a fix's σ of 11.6 m and the graph's 5 m)
changes nothing: the max-mixture already takes only hypotheses near the
estimate, so the aliases it follows lie within the gate, and ``mh`` keeps
no gate.

``g2/raw`` gates by a fix's one-step covariance (before the correlated-fix
inflation, which discounts a fix's information but says nothing of where a
right fix may lie) plus the prediction's. Measured (stop 36; repetitive,
5 runs, complete / test): development seeds 7 / 8 / 9 ``isam2:mh`` 4.60 /
5.17, 4.70 / 5.39, 4.89 / 5.62; g² = 11.83 (χ²₂ 99.7 %) 4.59 / 5.16, 4.70 /
5.38, 4.89 / 5.61; g² = 6 4.61 / 5.20, 4.72 / 5.42, 4.87 / 5.62 — nothing
to choose between them. Run on report seed 1 as a diagnosis only (its test
drive is where ``mh`` falls short): ``isam2:fix`` 5.70 / 6.48, ``isam2:mh``
5.24 / 6.32, g² = 11.83 5.20 / 6.14, g² = 6 5.23 / 6.10 (÷ ``fix`` 0.98,
0.95, 0.94 on the test drive): the gate removes part of the near-alias
loss, not enough for 0.9, and no development city asks for it, so it
is not adopted. Again with the hypotheses at 7.35 (stop 40, ``--seeds
7,8,9 --variants 6/raw,11.83/raw,2``): isam2:mh 4.25 / 4.78, 4.38 / 5.07,
4.61 / 5.37; 6/raw 4.27 / 4.80, 4.40 / 5.12, 4.60 / 5.39; 11.83/raw 4.25 /
4.78, 4.38 / 5.07, 4.60 / 5.36; g² = 2 4.26 / 4.78, 4.39 / 5.08, 4.60 /
5.36 — still nothing to choose.

The IMU chain (``imu/g2[/raw]``, gated at the IMU's prediction of the key,
whose spread the chain holds tighter than the velocity graph's). Stop 41,
``--seeds 7,8,9 --variants imu/2,imu/6,imu/6/raw --baselines
imu:fix,imu:mh``: imu:fix 2.08 / 2.92, 1.82 / 3.13, 2.00 / 3.50; imu:mh 1.83
/ 2.51, 1.67 / 2.70, 1.89 / 3.38; imu/2 1.83 / 2.50, 1.66 / 2.68, 1.89 /
3.38; imu/6 1.83 / 2.50, 1.66 / 2.70, 1.89 / 3.36; imu/6/raw 1.83 / 2.52,
1.66 / 2.68, 1.87 / 3.36 (NEES ≤ 5.99 share ≥ 0.98 everywhere). At most 0.02
m on any development drive, either way: nothing to choose, so none is
adopted. Run on report seed 1 as a diagnosis only (``--seeds 1 --variants
imu/6,imu/11.83`` and ``imu/6/raw``): imu:fix 1.90 / 4.31, imu:mh 1.91 /
4.87, imu/6 1.91 / 4.87, imu/11.83 1.91 / 4.88, imu/6/raw 1.87 / 4.31. Its
loss is a second cluster 41–51 m north taken while the largest is hundreds
of metres off. The inflated gate keeps it: on one run of seed 1, imu/6
dropped 2050 of 2754 later hypotheses (median 384 m from the prediction) and
kept later ones up to 60 m away (95th percentile). The raw gate, by a fix's
one-step covariance (√15 narrower), takes the chain to fix's 4.31 (÷ fix
1.00, the oracle's bound 0.93). Adopting it would be a choice made on a
report seed, since the development seeds do not ask for it. (The IMU
variants show as ``imu:mh-gate…`` in the table.)

On development seeds 3 and 4 (stop 42, ``--seeds 3,4 --variants
6/raw,imu/6/raw``): isam2:mh 4.46 / 5.20 and 4.58 / 5.18, 6/raw 4.45 / 5.23
and 4.60 / 5.26; imu:fix 1.37 / 2.31 and 2.13 / 1.94, imu:mh 1.40 / 2.42
and 1.95 / 1.66, imu/6/raw 1.37 / 2.34 and 1.96 / 1.65. Seed 3 is the first
development city that asks for the IMU chain's raw gate; the other four
are within 0.02 m of imu:mh.
"""

from __future__ import annotations

import numpy as np
from _regimes import mixture_method, split_estimator, variant_study

import cvgraph_pf as pf


class PrunedMixtureFix:
    """``base`` (a ``MixtureFix``) whose hypotheses after the largest are kept
    only where ``keep(mix, predicted)`` says; the kept weights are scaled
    back to the mixture's total when ``renormalise``."""

    needs_prediction = True
    renormalise = True

    def __init__(self, base: pf.MixtureFix) -> None:
        self.base = base

    def keep(self, mix, predicted) -> np.ndarray:
        raise NotImplementedError

    def priors(self, evidence, aerial_map, predicted):
        answer = self.base.priors(evidence, aerial_map, predicted)
        if not answer.priors:
            return answer
        (mix,) = answer.priors
        keep = np.asarray(self.keep(mix, predicted), dtype=bool)
        keep[0] = True  # the largest is the fix model's one, under its kernel
        kept = mix.reweighted(keep, self.renormalise)
        return pf.Priors((kept,), answer.fix, answer.reason)


class GatedMixtureFix(PrunedMixtureFix):
    """Hypotheses after the largest kept only within ``g2`` of the
    prediction (see the module's docstring)."""

    def __init__(self, base: pf.MixtureFix, g2: float, raw: bool = False) -> None:
        super().__init__(base)
        self.g2, self.raw = g2, raw

    def keep(self, mix, predicted) -> np.ndarray:
        # raw: a fix's one-step covariance, before the correlated-fix inflation
        return self.base.prediction_distances(mix, predicted, self.raw) <= self.g2


def factory(spec: str):
    """``g2`` or ``g2/raw``, for ``isam2:mh``; ``imu/…`` for ``imu:mh``."""
    g2, *raw = split_estimator(spec)[1].split("/")
    return mixture_method(
        spec, lambda cfg, base: GatedMixtureFix(base, float(g2), raw == ["raw"])
    )


def main() -> None:
    variant_study(
        __doc__, "isam2:mh-gate", factory, "2,6,12", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
