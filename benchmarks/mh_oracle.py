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
"""

from __future__ import annotations

import numpy as np
from _regimes import graph_method, variant_study
from mh_gate import PrunedMixtureFix
from mh_steps import NEAR_M

import cvgraph_pf as pf
from cvgraph.data.registry import resolve
from cvgraph.descriptors.pipeline import ensure_descriptors
from cvgraph.evidence.database import split_map
from cvgraph.harness import methods


def truth_by_query(cfg) -> dict[bytes, np.ndarray]:
    """Each drive query's true position, keyed by its descriptor's bytes as
    the step's evidence holds it."""
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    truth = {}
    for split in ("complete", "test"):
        amap = split_map(
            ds, split, resolved.aerial_variant, desc, cfg.evidence.database
        )
        seq = ds.split(split)
        queries = desc.ground[np.isin(ds.drive.ids, seq.ids)]
        for q, xy in zip(queries, seq.xy, strict=True):
            key = np.ascontiguousarray(q, dtype=amap.compute_dtype).tobytes()
            truth[key] = np.asarray(xy, dtype=np.float64)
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
    estimator, _, rule = spec.rpartition("/")
    cache: dict = {}

    def oracle(cfg, base):
        key = cfg.synthcity.seed
        if key not in cache:
            cache[key] = truth_by_query(cfg)
        return OracleMixtureFix(base, cache[key], rule)

    if estimator in ("", "isam2"):
        return graph_method(
            lambda cfg: oracle(cfg, pf.MixtureFix.from_config(cfg.graph, cfg.ppf))
        )

    def build(cfg, amap, rng, step_s):
        chain = methods.build("imu:mh", cfg, amap, rng, step_s)
        chain.model = oracle(cfg, chain.model)
        return chain

    return build


if __name__ == "__main__":
    variant_study(
        __doc__, "mh-oracle:", factory, "aliases,none", ["isam2:fix", "isam2:mh"]
    )
