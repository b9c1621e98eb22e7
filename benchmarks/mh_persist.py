"""Multi-hypothesis priors whose later hypotheses must persist: a cluster
after a step's largest is a hypothesis only if, on at least ``need`` of the
last ``steps`` steps, some cluster lay within ``radius`` m of it once carried
to this step by the odometry. A wrong cluster that happens to lie near the
estimate is mostly a one-step alias; a right one recurs. Each variant is
``isam2:mh`` so gated, against ``isam2:fix`` and ``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_persist.py \\
        --regime hard --seeds 7 --variants 5/2/15,3/1/15

Measured (repetitive city, development seed 7, 5 runs; mean error m,
complete / test; variant steps/need/radius): isam2:fix 5.22 / 5.82,
isam2:mh 4.58 / 5.07, 5/1/15 4.60 / 5.08, 5/2/15 4.63 / 5.11, 3/1/10 4.62 /
5.10, 8/3/15 4.64 / 5.09 (NEES ≤ 5.99 share 0.99 / 0.98 for every mh
variant). Requiring a later hypothesis to recur costs a little where one is
right and buys nothing here, so ``mh`` keeps no such gate.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from _regimes import graph_method, variant_study

import cvgraph_pf as pf


class PersistentMixtureFix(pf.MixtureFix):
    """``MixtureFix`` whose hypotheses after the largest must have recurred
    (see the module's docstring); the graph tells it each start and each
    step's odometry (``started``, ``moved``)."""

    def __init__(self, base: pf.MixtureFix, steps: int, need: int, radius: float):
        super().__init__(
            base.fixes,
            base.fixes.clusters,
            base.null_weight,
            base.null_area,
            base.kernel,
            base.kernel_width,
            base.choose_by,
        )
        self.need, self.radius = need, radius
        self.reset(steps)

    def reset(self, steps: int | None = None) -> None:
        steps = steps or self.past.maxlen
        self.past: deque = deque(maxlen=steps)  # cluster means, odometry frame
        self.odo = np.zeros(2)  # the odometry's sum since the start

    def started(self, prior) -> None:
        self.reset()

    def moved(self, motion) -> None:
        self.odo = self.odo + motion.delta

    def _recurred(self, mean: np.ndarray) -> int:
        here = mean - self.odo
        return sum(
            bool(len(m)) and np.min(np.linalg.norm(m - here, axis=1)) <= self.radius
            for m in self.past
        )

    def mixture(self, evidence, aerial_map):
        mix, fix, reason = super().mixture(evidence, aerial_map)
        keep = [0] + [
            i
            for i in range(1, 0 if mix is None else len(mix.means))
            if self._recurred(mix.means[i]) >= self.need
        ]
        means = np.zeros((0, 2)) if mix is None else np.asarray(mix.means)
        self.past.append(means - self.odo)
        if mix is None or len(keep) == len(mix.means):
            return mix, fix, reason
        w = mix.weights[keep]
        mix = pf.MixturePrior(
            mix.means[keep],
            mix.covs[keep],
            (1.0 - self.null_weight) * w / w.sum(),
            mix.null_weight,
            mix.null_area,
            mix.kernel,
            mix.kernel_width,
            mix.choose_by,
        )
        return mix, fix, None


def factory(spec: str):
    steps, need, radius = spec.split("/")

    def model_of(cfg):
        base = pf.MixtureFix.from_config(cfg.graph, cfg.ppf)
        return PersistentMixtureFix(base, int(steps), int(need), float(radius))

    return graph_method(model_of)


def main() -> None:
    variant_study(
        __doc__, "isam2:mhp-", factory, "5/2/15,3/1/15", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
