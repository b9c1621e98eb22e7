"""The multi-hypothesis priors in GTSAM's own hybrid machinery: each step's
``mh`` mixture becomes a ``HybridNonlinearFactor`` over a discrete choice of
hypothesis (each a Gaussian prior whose cost carries its −log weight and
normaliser, and the null: no pull, cost −log(null weight ÷ area)), solved by
a ``HybridSmoother`` that keeps the ``leaves`` most probable assignments and
fixes a step's choice once its marginal passes ``threshold``. Where the
max-mixture commits to one hypothesis per step at the current estimate, this
keeps several joint histories open. Point2 nodes only; the covariance is the
newest node's marginal under the most probable assignment (a full linear
solve per step, so its cost grows with the drive). Each variant is
``leaves/threshold``, against ``isam2:fix`` and ``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_hybrid.py \\
        --regime hard --seeds 7 --variants 10/0.99 --runs 1

Measured (repetitive city, development seed 7, one run; mean error m,
complete / test; median ms per step, a sweep running beside it):
isam2:fix 5.24 / 5.63 (0.30 / 0.26 ms), isam2:mh 4.72 / 4.92 (1.09 / 0.53
ms), 10/0.99 5.23 / 6.08 (16.8 / 6.6 ms) — no better than ``isam2:fix``.
30/0.999 and 3/0.9 together did not finish one run in 15 minutes. Not
pursued: the hypotheses here are plain Gaussians, where ``mh``'s are under
its kernel, and the hybrid's cost on this machine leaves no room to study
the difference on the report seeds.
"""

from __future__ import annotations

import gtsam
import numpy as np
from _regimes import error_table, study_parser
from gtsam.symbol_shorthand import M, X

import cvgraph_pf as pf
from cvgraph.harness import methods

NULL_SIGMA_M = 1e5  # the null hypothesis' prior: no pull


def _noise(cov) -> gtsam.noiseModel.Base:
    return gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov, float))


class HybridMixtureLocalizer:
    """A point2 graph whose ``MixturePrior`` steps are hybrid factors in a
    ``gtsam.HybridSmoother`` (see the module's docstring)."""

    def __init__(self, model, aerial_map, leaves: int = 10, threshold: float = 0.99):
        self.model, self.aerial_map = model, aerial_map
        self.leaves, self.threshold = leaves, threshold

    def start(self, prior: pf.Gaussian) -> pf.Belief:
        self.smoother = gtsam.HybridSmoother(self.threshold)
        self.values = gtsam.Values()
        self.t = 0
        self.new = gtsam.HybridNonlinearFactorGraph()
        mean = np.asarray(prior.mean, float)
        self.new.push_back(gtsam.PriorFactorPoint2(X(0), mean, _noise(prior.cov)))
        self.values.insert(X(0), mean)
        self.mean, self.cov = mean, np.asarray(prior.cov, float)
        return pf.Belief(self.mean, self.cov)

    def step(self, motion, evidence) -> pf.Belief:
        if motion is not None:
            self.t += 1
            key = X(self.t)
            self.new.push_back(
                gtsam.BetweenFactorPoint2(
                    X(self.t - 1), key, np.asarray(motion.delta), _noise(motion.cov)
                )
            )
            self.mean = self.mean + motion.delta
            self.cov = self.cov + motion.cov
            self.values.insert(key, self.mean)
        fix = None
        if evidence is not None and getattr(evidence, "valid", True):
            predicted = pf.Gaussian(self.mean, self.cov)
            answer = self.model.priors(evidence, self.aerial_map, predicted)
            for prior in answer.priors:
                fix = answer.fix
                self.new.push_back(self._factor(prior))
        self.smoother.update(self.new, self.values, self.leaves)
        self.new = gtsam.HybridNonlinearFactorGraph()
        solution = self.smoother.optimize()
        key = X(self.t)
        self.mean = self.values.atPoint2(key) + solution.continuous().at(key)
        self.cov = self._marginal(solution, key)
        return pf.Belief(self.mean, self.cov, fix)

    def _factor(self, prior):
        key = X(self.t)
        if isinstance(prior, pf.PositionPrior):
            return gtsam.PriorFactorPoint2(key, prior.mean, _noise(prior.cov))
        parts = []
        for mean, cov, weight in zip(
            prior.means, prior.covs, prior.weights, strict=True
        ):
            noise = _noise(cov)
            cost = noise.negLogConstant() - np.log(weight)
            parts.append((gtsam.PriorFactorPoint2(key, mean, noise), float(cost)))
        null = gtsam.noiseModel.Isotropic.Sigma(2, NULL_SIGMA_M)
        cost = -np.log(prior.null_weight / prior.null_area)
        parts.append((gtsam.PriorFactorPoint2(key, self.mean, null), float(cost)))
        return gtsam.HybridNonlinearFactor((M(self.t), len(parts)), parts)

    def _marginal(self, solution, key) -> np.ndarray:
        chosen = self.smoother.hybridBayesNet().choose(solution.discrete())
        graph = gtsam.GaussianFactorGraph()
        for i in range(chosen.size()):
            if chosen.at(i) is not None:
                graph.push_back(chosen.at(i))
        info, _ = graph.marginal([key]).hessian()
        return np.linalg.inv(info)


def factory(spec: str):
    leaves, threshold = spec.split("/")

    def build(cfg, amap, rng, step_s):
        model = methods.MODELS["mh"](cfg)
        return HybridMixtureLocalizer(model, amap, int(leaves), float(threshold))

    return build


def main() -> None:
    ap = study_parser(__doc__, "7", "hard")
    ap.add_argument("--variants", default="10/0.99")
    ap.add_argument("--runs", type=int, default=None)
    args = ap.parse_args()
    names = ["isam2:fix", "isam2:mh"]
    for v in args.variants.split(","):
        methods.register("hybrid-" + v.replace("/", "-"), factory(v), timed=True)
        names.append("hybrid-" + v.replace("/", "-"))
    error_table(names, args.regime, args.seeds, runs=args.runs, ms=True)


if __name__ == "__main__":
    main()
