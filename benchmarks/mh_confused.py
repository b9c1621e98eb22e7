"""Multi-hypothesis priors that drop a step's later hypotheses when its
largest cluster lies far from the graph's prediction: where retrieval's
strongest answer is hundreds of metres off, the step's evidence is taken
as confused, and the step is left to the largest alone (which the kernel
then rejects, as ``fix`` would). Each variant ``D`` (metres) is
``isam2:mh`` so treated (``imu/D``: ``imu:mh``), against ``isam2:fix`` and
``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_confused.py \\
        --regime hard --seeds 7,8,9 --variants 100,200,300 --nees

Measured (stop 39; repetitive city, development seeds 7 / 8 / 9, 5 runs,
the hypotheses at 7.35; mean error m, complete / test): isam2:fix 5.25 /
6.02, 5.19 / 6.06, 5.32 / 6.40; isam2:mh 4.25 / 4.78, 4.38 / 5.07, 4.61 /
5.37; D = 100 m 4.62 / 5.17, 4.62 / 5.41, 4.82 / 5.80; D = 200 m 4.59 /
4.97, 4.57 / 5.24, 4.76 / 5.48; D = 300 m 4.55 / 4.83, 4.53 / 5.12, 4.74 /
5.45 (NEES ≤ 5.99 on 0.94–0.98 of steps each). Every threshold loses on
every city, less the farther it is: the steps whose largest is far hold
more right later clusters than near aliases, as the alias study found
(``mh_aliases.py``), so ``mh`` keeps them.

For the IMU chain (stop 40, ``--variants imu/100,imu/300 --baselines ''``,
the same seeds; its hypotheses at 15): imu:mh 1.83 / 2.51, 1.67 / 2.70,
1.89 / 3.38; D = 100 m 2.03 / 2.70, 1.78 / 3.07, 1.98 / 3.59; D = 300 m
2.00 / 2.53, 1.77 / 2.70, 1.93 / 3.51 — a loss or a tie on every drive.
"""

from __future__ import annotations

import numpy as np
from _regimes import mixture_method, split_estimator, variant_study
from mh_gate import PrunedMixtureFix

import cvgraph_pf as pf


class ConfusedMixtureFix(PrunedMixtureFix):
    """Later hypotheses dropped on a step whose largest lies more than
    ``far_m`` from the prediction; the largest keeps its own weight."""

    renormalise = False

    def __init__(self, base: pf.MixtureFix, far_m: float) -> None:
        super().__init__(base)
        self.far_m = far_m

    def keep(self, mix, predicted) -> np.ndarray:
        off = np.linalg.norm(mix.means[0] - np.asarray(predicted.mean))
        return np.full(len(mix.means), off <= self.far_m)


def factory(spec: str):
    """``D`` or ``isam2/D``: ``isam2:mh`` so treated; ``imu/D``: ``imu:mh``."""
    far = float(split_estimator(spec)[1])
    return mixture_method(spec, lambda cfg, base: ConfusedMixtureFix(base, far))


def main() -> None:
    variant_study(
        __doc__,
        "mh-far:",
        factory,
        "100,200,300",
        ["isam2:fix", "isam2:mh"],
    )


if __name__ == "__main__":
    main()
