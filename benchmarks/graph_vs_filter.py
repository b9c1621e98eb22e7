"""Why iSAM2 and the particle filter differ with the same model (``fix``,
``--model mh`` or ``--model ppf``):
the filter with more particles (does 200 weigh a bounded kernel too
coarsely?) and iSAM2 that never relinearises (a past fix keeps the weight it
had when it arrived, as a filter's past weights are spent); with ``--mode``
the filter reporting its heaviest cluster of particles, with ``--committed``
(``mh``) the filter choosing one hypothesis per step as the graph does, with
``--linearised`` that filter weighing by the kernel's weight at its mean, with
``--irls`` every graph's max-mixture factor linearised by IRLS.

    CVGRAPH_DATA=… PYTHONPATH=. python benchmarks/graph_vs_filter.py --seeds 0,1,2

Measured (README, "Estimator × measurement model"; hard seeds 0–2, default
seed 0): iSAM2 never relinearised is within 1–2 % of the filter with 5000
particles; relinearising is most of iSAM2's edge, particle count the rest. With
``--model mh`` (default seed 0) neither is: pf:mh 5.54 / 6.59, 5000
particles 5.41 / 6.57, iSAM2 never relinearised 4.95 / 5.97, iSAM2 4.89 /
5.90, the filter's mode 5.52 / 6.39, the committed filter 5.27 / 6.35; with
``--irls`` (the max-mixture factor linearised by IRLS) iSAM2 never
relinearised scores 5.19 / 6.25, within 2 % of the committed filter (hard
seed 1: 5.28 / 6.25 against 5.41 / 6.26). With
``--model ppf`` (hard seed 1) the filter moves toward the graph (the exact,
linear-Gaussian posterior) as its particles grow: 15.72 / 18.63 at 200,
18.77 / 22.01 at 20 000, iSAM2 90.66 / 100.13.
"""

from __future__ import annotations

from dataclasses import replace
from unittest import mock

import gtsam
import numpy as np
from _regimes import error_table, graph_method, study_parser

import cvgraph_pf as pf
from cvgraph.graph import FactorGraphLocalizer, localizer, nodes
from cvgraph.harness import methods
from cvgraph_pf.kernels import robust_weight


def more_particles(n: int | None, model_name: str, cls=pf.ParticleFilter):
    """The filter ``cls`` with ``n`` particles (None: the config's count)."""

    def build(cfg, amap, rng):
        model = methods.MODELS[model_name](cfg)
        conf = cfg.filter if n is None else replace(cfg.filter, n_particles=n)
        return cls.from_config(conf, amap, model, rng)

    return build


class ModeFilter(pf.ParticleFilter):
    """The filter that reports the heaviest cluster of its cloud (mean-shift
    over the particles, ``MODE_BANDWIDTH``), not the cloud's mean: a graph
    commits to one hypothesis, a filter's mean lies between them. ``split``
    counts the steps whose heaviest cluster holds under 90 % of the weight."""

    MODE_BANDWIDTH = 15.0  # m: wider than a settled cloud, narrower than streets
    split = 0

    def estimate(self):
        belief = super().estimate()
        w = np.exp(self._log_w)
        _, labels = pf.fixes.mean_shift(self._particles, self.MODE_BANDWIDTH)
        mass = np.bincount(labels, weights=w)
        heavy = labels == int(np.argmax(mass))
        if mass.max() < 0.9:
            ModeFilter.split += 1
        wi = w[heavy] / w[heavy].sum()
        mean = wi @ self._particles[heavy]
        d = self._particles[heavy] - mean
        cov = (d * wi[:, None]).T @ d + 1e-6 * np.eye(2)
        return replace(belief, mean=mean, cov=cov)


class NeverRelinearised(FactorGraphLocalizer):
    """iSAM2 whose linear points never move (threshold and skip unreachable)."""

    def start(self, prior):
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(1e9)
        params.relinearizeSkip = 1_000_000_000
        with mock.patch.object(localizer, "_new_isam2", lambda: gtsam.ISAM2(params)):
            return super().start(prior)


class CommittedMixture:
    """``MixtureFix`` as a graph uses it, for the filter: one hypothesis per
    step, chosen by its plain Gaussian term at the cloud's mean (the graph
    chooses at its estimate), and every particle weighed by that one's
    kernelled term (the null: no update), where ``pf:mh`` lets each particle
    take its own hypothesis."""

    per_particle = False  # the choice needs the run's whole cloud

    def __init__(self, model: pf.MixtureFix) -> None:
        self.model = model
        self.bandwidth = model.bandwidth

    def log_likelihood(self, particles, evidence, aerial_map):
        mix, fix, reason = self.model.mixture(evidence, aerial_map)
        if mix is None:
            return pf.Update(None, fix, reason)
        at = particles.mean(axis=0)
        chosen = int(np.argmax(replace(mix, kernel=None).log_terms(at[None])[0]))
        if chosen == len(mix.weights):  # the null: no update
            return pf.Update(np.zeros(len(particles)), fix)
        return pf.Update(self.weigh(particles, mix, chosen, at), fix)

    def weigh(self, particles, mix, chosen: int, at) -> np.ndarray:
        """Each particle's log weight under hypothesis ``chosen``."""
        return mix.log_terms(particles)[:, chosen]


class LinearisedMixture(CommittedMixture):
    """``CommittedMixture`` whose chosen hypothesis weighs the particles as a
    Gaussian with its information scaled by the kernel's weight at the cloud's
    mean — what a graph's robust noise model does at its linear point —
    rather than by the kernel's flat-tailed loss."""

    def weigh(self, particles, mix, chosen, at):
        info = np.linalg.inv(mix.covs[chosen])
        d0 = at - mix.means[chosen]
        w = float(robust_weight(d0 @ info @ d0, mix.kernel, mix.kernel_width))
        d = particles - mix.means[chosen]
        return -0.5 * w * np.einsum("ij,jk,ik->i", d, info, d)


def committed(cls=CommittedMixture):
    def build(cfg, amap, rng):
        model = cls(methods.MODELS["mh"](cfg))
        return pf.ParticleFilter.from_config(cfg.filter, amap, model, rng)

    return build


def never_relinearised(model_name: str):
    return graph_method(methods.MODELS[model_name], localizer=NeverRelinearised)


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--particles", default="1000,5000")
    ap.add_argument("--model", default="fix", choices=("fix", "mh", "ppf"))
    ap.add_argument(
        "--mode", action="store_true", help="also the filter reporting its mode"
    )
    ap.add_argument(
        "--committed",
        action="store_true",
        help="with mh: also the filter with one hypothesis per step",
    )
    ap.add_argument(
        "--linearised",
        action="store_true",
        help="with mh: also that filter weighing by the kernel's weight at its mean",
    )
    ap.add_argument(
        "--irls",
        action="store_true",
        help="the graph's max-mixture factors linearised by IRLS (every graph here)",
    )
    args = ap.parse_args()
    if args.irls:
        plain = nodes.max_mixture_factor
        nodes.max_mixture_factor = lambda *a: plain(*a, irls=True)
    m = args.model
    names = [f"pf:{m}", f"isam2:{m}"]
    for n in filter(None, args.particles.split(",")):
        methods.register(f"pf:{m}-{n}", more_particles(int(n), m))
        names.append(f"pf:{m}-{n}")
    methods.register(f"isam2:{m}-norelin", never_relinearised(m), timed=True)
    names.append(f"isam2:{m}-norelin")
    if args.mode:
        methods.register(f"pf:{m}-mode", more_particles(None, m, ModeFilter))
        names.append(f"pf:{m}-mode")
    if m == "mh" and args.committed:
        methods.register("pf:mh-committed", committed())
        names.append("pf:mh-committed")
    if m == "mh" and args.linearised:
        methods.register("pf:mh-linearised", committed(LinearisedMixture))
        names.append("pf:mh-linearised")
    error_table(names, args.regime, args.seeds)
    if args.mode:
        print(f"pf:{m}-mode: {ModeFilter.split} steps with a split cloud (< 0.9)")


if __name__ == "__main__":
    main()
