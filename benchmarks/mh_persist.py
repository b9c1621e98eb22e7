"""Multi-hypothesis priors whose later hypotheses must persist: a cluster
after a step's largest is a hypothesis only if, on at least ``need`` of the
``steps`` steps from ``lag`` steps back (1: the last ``steps``), some cluster
lay within ``radius`` m of it once carried to this step by the odometry;
with a ``factor`` one that has not recurred keeps its place at that share
of its weight. A wrong cluster that happens to lie near the estimate is
mostly a one-step alias, or one sliding along the street; a right one
recurs where it was. Each variant (``steps/need/radius[/lag[/factor]]``) is
``isam2:mh`` so gated, or with ``imu/`` the IMU chain's ``mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_persist.py \
        --regime hard --seeds 7 --variants 5/2/15,3/1/15,3/1/15/8/0.1

Measured before stop 38's narrower hypotheses (repetitive city,
development seed 7, 5 runs; mean error m, complete / test): isam2:fix 5.22
/ 5.82, isam2:mh 4.58 / 5.07, 5/1/15 4.60 / 5.08, 5/2/15 4.63 / 5.11,
3/1/10 4.62 / 5.10, 8/3/15 4.64 / 5.09 (NEES ≤ 5.99 share 0.99 / 0.98 for
every mh variant): recurrence over the last steps costs a little where a
later hypothesis is right and buys nothing.

Recurrence from 6–10 steps back (stop 42, today's defaults, 5 runs): on
development seeds 7 / 8 / 9 isam2:mh 4.25 / 4.78, 4.38 / 5.07, 4.61 / 5.37;
3/1/25/8 4.29 / 4.79, 4.39 / 5.08, 4.61 / 5.42; 3/1/15/8/0.1 4.25 / 4.80,
4.38 / 5.07, 4.61 / 5.37; on seed 7 also 1/1/15/10 4.37 / 4.96, 3/1/15/8
4.30 / 4.90, 1/1/15/6 4.34 / 4.87. The IMU chain (imu:mh 1.83 / 2.51, 1.67 /
2.70, 1.89 / 3.38): imu/3/1/15/8/0.1 1.83 / 2.47, 1.68 / 2.72, 1.90 / 3.34;
imu/3/1/25/8 1.91 / 2.47, 1.69 / 2.79, 1.97 / 3.62. The development seeds'
aliases cost them at most 0.04 m (``mh_oracle.py``), so none of this can be
chosen there, only shown harmless (the soft 3/1/15/8/0.1 is, within 0.04
m; on development seeds 3 / 4 isam2:mh 4.46 / 5.20, 4.58 / 5.18, soft 4.47
/ 5.20, 4.59 / 5.15; imu:mh 1.40 / 2.42, 1.95 / 1.66, soft 1.40 / 2.40,
1.95 / 1.64). Run on report seed 1 as a diagnosis: isam2:fix 5.70 / 6.48, isam2:mh
4.95 / 6.05, 3/1/25/8 4.98 / 6.13, 3/1/15/8/0.1 4.96 / 6.21, 1/1/15/10 5.02
/ 6.04; imu:fix 1.90 / 4.31, imu:mh 1.91 / 4.87, imu/3/1/15/8/0.1 1.90 /
4.63, imu/1/1/15/10 2.03 / 6.00. Not adopted.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from _regimes import mixture_method, split_estimator, variant_study

import cvgraph_pf as pf


class PersistentMixtureFix(pf.MixtureFix):
    """``MixtureFix`` whose hypotheses after the largest must have recurred
    (see the module's docstring); the graph tells it each start and each
    step's odometry (``started``, ``moved``)."""

    def __init__(
        self,
        base: pf.MixtureFix,
        steps: int,
        need: int,
        radius: float,
        lag: int = 1,
        factor: float = 0.0,
    ):
        super().__init__(
            base.fixes,
            base.fixes.clusters,
            base.null_weight,
            base.null_area,
            base.kernel,
            base.kernel_width,
            base.choose_by,
        )
        self.need, self.radius, self.lag, self.factor = need, radius, lag, factor
        self.reset(steps + lag - 1)

    def reset(self, steps: int | None = None) -> None:
        steps = steps or self.past.maxlen
        self.past: deque = deque(maxlen=steps)  # cluster means, odometry frame
        self.odo = np.zeros(2)  # the odometry's sum since the start

    def started(self, prior) -> None:
        self.reset()

    def moved(self, motion) -> None:
        self.odo = self.odo + motion.delta

    def _recurred(self, mean: np.ndarray, old: list[np.ndarray]) -> int:
        here = mean - self.odo
        return sum(
            bool(len(m)) and np.min(np.linalg.norm(m - here, axis=1)) <= self.radius
            for m in old
        )

    def mixture(self, evidence, aerial_map):
        mix, fix, reason = super().mixture(evidence, aerial_map)
        n = 0 if mix is None else len(mix.means)
        scale = np.ones(n)
        # the steps from lag back, taken once for every later hypothesis
        old = list(self.past)[: max(len(self.past) - self.lag + 1, 0)]
        for i in range(1, n):
            if self._recurred(mix.means[i], old) < self.need:
                scale[i] = self.factor
        means = np.zeros((0, 2)) if mix is None else np.asarray(mix.means)
        self.past.append(means - self.odo)
        if mix is None or scale.min() == 1.0:
            return mix, fix, reason
        return mix.reweighted(scale), fix, None


def factory(spec: str):
    """``[imu/]steps/need/radius[/lag[/factor]]``: recurrences counted over
    the ``steps`` steps from ``lag`` steps back; a hypothesis short of
    ``need`` is dropped, or with ``factor`` > 0 has its weight multiplied by
    it (``isam2:mh``, or with ``imu/`` the IMU chain's ``mh``)."""
    steps, need, radius, *rest = split_estimator(spec)[1].split("/")
    lag = int(rest[0]) if rest else 1
    factor = float(rest[1]) if len(rest) > 1 else 0.0

    def wrap(cfg, base):
        return PersistentMixtureFix(
            base, int(steps), int(need), float(radius), lag, factor
        )

    return mixture_method(spec, wrap)


def main() -> None:
    variant_study(
        __doc__, "isam2:mhp-", factory, "5/2/15,3/1/15", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
