"""A bound, not a method: multi-hypothesis priors told by the truth which
later hypotheses are right. ``aliases`` keeps a step's hypotheses after the
largest only where they lie within 25 m of the truth (every alias dropped,
every right later cluster kept); ``none`` drops a step's later hypotheses
only where none of its used clusters is within 25 m (those steps then
behave as ``fix``). Whatever a rule without the truth does about aliases,
``aliases`` bounds what it can buy. Each is ``isam2:mh`` (or ``imu:mh``,
``imu/aliases``) so pruned, against ``isam2:fix`` and ``isam2:mh``.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/mh_oracle.py \\
        --regime hard --seeds 1 --variants aliases,none --nees

Measured (stop 40; repetitive city, 5 runs; mean error m, complete /
test): seed 1 isam2:fix 5.70 / 6.48, isam2:mh 4.95 / 6.05, aliases 4.87 /
5.73, none 4.87 / 5.78 (÷ fix on the test drive 0.93 / 0.88 / 0.89); the
IMU chain (``imu/aliases``, ``imu/none``) on seeds 0 / 1 / 2: imu:fix 2.18
/ 2.89, 1.90 / 4.31, 1.85 / 2.58, imu:mh 1.95 / 2.65, 1.91 / 4.87, 1.69 /
2.36, aliases 1.94 / 2.66, 1.86 / 3.99, 1.69 / 2.33 (÷ fix 0.92 / 0.93 /
0.90; ``none`` the same as ``aliases`` on seeds 0 and 2). Perfect alias
rejection would take the velocity graph on seed 1 just under 0.9; the IMU
chain stays above it on seeds 0 and 1 whatever is done about aliases.

On the development seeds 7 / 8 / 9 (stop 42, 5 runs): isam2:fix 5.25 /
6.02, 5.19 / 6.06, 5.32 / 6.40; isam2:mh 4.25 / 4.78, 4.38 / 5.07, 4.61 /
5.37; aliases 4.24 / 4.77, 4.37 / 5.06, 4.58 / 5.33; none 4.24 / 4.77, 4.37
/ 5.06, 4.58 / 5.35 (NEES ≤ 5.99 share ≥ 0.94 each). Their aliases cost
them at most 0.04 m, so on them a rule against aliases can be shown
harmless but never chosen for what it buys: of the six repetitive cities
only report seed 1 pays for its aliases (0.32 m).
"""

from __future__ import annotations

import numpy as np
from _regimes import mixture_method, split_estimator, variant_study
from mh_gate import PrunedMixtureFix
from mh_steps import NEAR_M, split_evidence

import cvgraph_pf as pf
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors


def truth_by_query(cfg) -> dict[bytes, np.ndarray]:
    """Each drive query's true position, keyed by its descriptor's bytes as
    the step's evidence (the one ``compare`` builds) holds it."""
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    truth = {}
    for split in ("complete", "test"):
        seq, ev, _ = split_evidence(cfg, resolved, ds, desc, split)
        for t, xy in enumerate(seq.xy):
            truth[ev[t]._q.tobytes()] = np.asarray(xy, dtype=np.float64)
    return truth


class OracleMixtureFix(PrunedMixtureFix):
    """Later hypotheses pruned by the truth (see the module's docstring)."""

    renormalise = False

    def __init__(self, base: pf.MixtureFix, truth: dict, rule: str) -> None:
        super().__init__(base)
        self.truth, self.rule = truth, rule
        self._here = None

    def priors(self, evidence, aerial_map, predicted):
        self._here = self.truth[evidence._q.tobytes()]
        return super().priors(evidence, aerial_map, predicted)

    def keep(self, mix, predicted) -> np.ndarray:
        near = np.linalg.norm(mix.means - self._here, axis=1) <= NEAR_M
        return near if self.rule == "aliases" else np.full(len(near), near.any())


def factory(spec: str):
    """``aliases`` / ``none``, or ``imu/aliases`` / ``imu/none``."""
    rule = split_estimator(spec)[1]
    truths: dict = {}  # by city

    def oracle(cfg, base):
        city = repr(cfg.synthcity)
        if city not in truths:
            truths[city] = truth_by_query(cfg)
        return OracleMixtureFix(base, truths[city], rule)

    return mixture_method(spec, oracle)


if __name__ == "__main__":
    variant_study(
        __doc__, "mh-oracle:", factory, "aliases,none", ["isam2:fix", "isam2:mh"]
    )
