"""Why the graph with the compare-all model trails the particle filter: a
particle filter whose likelihood is, each step, the Gaussian site the graph
gets (moment-matched to its own particles' prediction) against the paper's CAPF
filter and iSAM2 with the CAPF model. If the site filter scores like iSAM2, the
Gaussian summary of the compare-all likelihood, not the estimator, is the gap.
The figures below name the grid site ``isam2:capf``, as it was then; it
now runs as ``isam2:capf-grid``, and ``isam2:capf`` is the filter site.

    CVGRAPH_DATA=… python benchmarks/capf_gap.py --seeds 0,1,2

``--inflate 2,4,8`` adds iSAM2 whose CAPF site has its covariance multiplied
by each factor (consecutive steps' compare-all likelihoods overlap, as the
fixes' do): does the graph's overconfidence with CAPF come from counting
correlated steps as independent? Each cell then also gives the share of
steps with NEES ≤ 5.99. Measured (repetitive city, seed 7, 5 runs; error m
and NEES share, complete / test): pf:capf 7.34 / 8.92 (0.93 / 0.90),
isam2:capf 11.00 / 13.53 (0.78 / 0.71), ×2 12.85 / 15.06 (0.84 / 0.77),
×4 15.42 / 18.69 (0.87 / 0.77), ×8 19.32 / 21.47 (0.87 / 0.81): a weaker
site lets the track drift more than it buys consistency, so the site's
shape, not its weight, is what is wrong. The site filter is as inconsistent
as the graph (``--inflate 1``, same seed: 11.16 / 14.32, 0.75 / 0.68), so
the site, not the estimator, loses the consistency. Mixture sites:
``capf_mixture.py``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _regimes import error_table, graph_method, grid_site_method, study_parser

import cvgraph_pf as pf
from cvgraph.harness import methods


class SiteCAPF:
    """CAPF, read through the Gaussian site a graph would get."""

    def __init__(self, capf: pf.CAPF) -> None:
        self.capf = capf

    def log_likelihood(self, particles, evidence, aerial_map):
        mean = particles.mean(axis=0)
        cov = np.cov(particles.T) + np.eye(2) * 1e-6
        answer = self.capf.priors(evidence, aerial_map, pf.Gaussian(mean, cov))
        if not answer.priors:
            return pf.Update(None, None, answer.reason)
        (site,) = answer.priors
        d = particles - site.mean
        info = np.linalg.inv(site.cov)
        return pf.Update(-0.5 * np.einsum("ij,jk,ik->i", d, info, d))


def site_filter(cfg, amap, rng):
    return pf.ParticleFilter.from_config(
        cfg.filter, amap, SiteCAPF(pf.CAPF.from_config(cfg.capf)), rng
    )


class InflatedSite:
    """CAPF whose Gaussian sites have their covariance times ``factor``."""

    needs_prediction = True

    def __init__(self, capf: pf.CAPF, factor: float) -> None:
        self.capf, self.factor = capf, factor

    def priors(self, evidence, aerial_map, predicted):
        answer = self.capf.priors(evidence, aerial_map, predicted)
        sites = tuple(replace(p, cov=p.cov * self.factor) for p in answer.priors)
        return pf.Priors(sites, answer.fix, answer.reason)


def inflated(factor: float):
    return graph_method(lambda cfg: InflatedSite(pf.CAPF.from_config(cfg.capf), factor))


class ShapedSite:
    """CAPF whose Gaussian site is fitted on an ``n × n`` grid over ±``span``
    σ of the prediction, widened so that no axis is narrower than ``floor_m``
    (the site then reads the likelihood over at least that scale, whatever
    the graph already believes), and put under the robust ``kernel``."""

    needs_prediction = True

    def __init__(self, capf, kernel, n: int, span: float, floor_m: float = 0.0):
        self.capf, self.kernel, self.n, self.span = capf, kernel, n, span
        self.floor_m = floor_m

    def priors(self, evidence, aerial_map, predicted):
        lam, vec = np.linalg.eigh(np.asarray(predicted.cov))
        cov = (vec * np.maximum(lam, self.floor_m**2)) @ vec.T
        site = pf.site_from_likelihood(
            lambda pts: self.capf.log_likelihood(pts, evidence, aerial_map).log_w,
            pf.Gaussian(predicted.mean, cov),
            self.n,
            self.span,
        )
        if site is None:
            return pf.Priors((), None, "flat")
        return pf.Priors((replace(site, kernel=self.kernel),))


def shaped(spec: str):
    """``kernel/n/span[/floor_m]``, e.g. ``gm/15/3`` or ``none/15/3/10``."""
    kernel, n, span, *floor = spec.split("/")
    kernel = None if kernel == "none" else kernel
    floor_m = float(floor[0]) if floor else 0.0
    return graph_method(
        lambda cfg: ShapedSite(
            pf.CAPF.from_config(cfg.capf), kernel, int(n), float(span), floor_m
        )
    )


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--inflate", default="", help="site covariance factors")
    ap.add_argument(
        "--shapes", default="", help="sites as kernel/n/span, e.g. gm/15/3,none/25/5"
    )
    args = ap.parse_args()
    methods.register("pf:capf-site", site_filter)
    # Their baseline is the grid site; isam2:capf is now the filter site.
    methods.register("isam2:capf-grid", grid_site_method(), timed=True)
    names = ["pf:capf", "pf:capf-site", "isam2:capf-grid", "isam2:capf"]
    for f in filter(None, args.inflate.split(",")):
        methods.register(f"isam2:capf-x{f}", inflated(float(f)), timed=True)
        names.append(f"isam2:capf-x{f}")
    for spec in filter(None, args.shapes.split(",")):
        name = "isam2:capf-" + spec.replace("/", "_")
        methods.register(name, shaped(spec), timed=True)
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=bool(args.inflate or args.shapes))


if __name__ == "__main__":
    main()
