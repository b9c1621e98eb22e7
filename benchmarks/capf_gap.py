"""Why the graph with the compare-all model trails the particle filter: a
particle filter whose likelihood is, each step, the Gaussian site the graph
gets (moment-matched to its own particles' prediction) against the paper's CAPF
filter and iSAM2 with the CAPF model. If the site filter scores like iSAM2, the
Gaussian summary of the compare-all likelihood, not the estimator, is the gap.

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
shape, not its weight, is what is wrong.

``--mixtures 1b,3`` adds iSAM2 with the site under a null that caps its cost
at the likelihood's range over the grid (``1b``) and with three Gaussians
fitted to the grid's posterior, each divided by the prediction, as a
max-mixture (``3``; ``3b`` both). Measured (same seed): 1b 11.55 / 14.01
(0.77 / 0.71), 3 376.80 / 149.82 (0.01 / 0.00): a max-mixture keeps one
piece of a unimodal posterior, and a piece a third as wide, divided by the
prediction, claims about eight times the prediction's information. The site
filter itself: 11.16 / 14.32 (0.75 / 0.68), as inconsistent as the graph.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _regimes import error_table, graph_method, study_parser

import cvgraph_pf as pf
from cvgraph.harness import methods
from cvgraph_pf.priors import divide_gaussians, prediction_grid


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


def _log_gauss(x, mean, cov) -> np.ndarray:
    """log N(x; mean, cov) at each row of ``x``."""
    d = np.atleast_2d(x) - mean
    maha = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)
    return -np.log(2 * np.pi) - 0.5 * np.linalg.slogdet(cov)[1] - 0.5 * maha


def weighted_gmm(points, w, k: int, iters: int = 30):
    """``k`` Gaussians fitted to the weighted points by EM, started at the
    heaviest points a quarter of the spread apart: (weights, means, covs),
    components under 2 % dropped."""
    w = w / w.sum()
    spread = np.cov(points.T, aweights=w, bias=True)
    starts = [int(np.argmax(w))]
    for j in np.argsort(-w):
        far = ((points[j] - points[starts]) ** 2).sum(axis=1).min()
        if len(starts) < k and far > np.trace(spread) / 4:
            starts.append(int(j))
    means = points[starts].astype(float)
    covs = np.array([spread / len(means) ** 2] * len(means))
    pis = np.full(len(means), 1 / len(means))
    ridge = 1e-3 * np.trace(spread) * np.eye(2)
    for _ in range(iters):
        parts = zip(pis, means, covs, strict=True)
        log_r = np.stack(
            [np.log(p) + _log_gauss(points, m, c) for p, m, c in parts], axis=1
        )
        r = np.exp(log_r - log_r.max(axis=1, keepdims=True))
        r = r / r.sum(axis=1, keepdims=True) * w[:, None]
        nk = r.sum(axis=0) + 1e-300
        pis, means = nk / nk.sum(), (r.T @ points) / nk[:, None]
        covs = np.array(
            [
                ((points - m) * r[:, [c]]).T @ (points - m) / nk[c] + ridge
                for c, m in enumerate(means)
            ]
        )
    kept = pis > 0.02
    return pis[kept] / pis[kept].sum(), means[kept], covs[kept]


class MixtureSite:
    """CAPF as a max-mixture: the prediction × compare-all product on the
    site's grid fitted by ``k`` Gaussians, each divided by the prediction;
    with ``bounded``, a null hypothesis the likelihood's range over the grid
    below the best hypothesis' peak, so that the prior never costs more than
    the compare-all likelihood can (``k`` 1 without it is today's site)."""

    needs_prediction = True

    def __init__(self, capf: pf.CAPF, k: int, bounded: bool) -> None:
        self.capf, self.k, self.bounded = capf, k, bounded

    def priors(self, evidence, aerial_map, predicted):
        points, log_prior = prediction_grid(predicted)
        ll = self.capf.log_likelihood(points, evidence, aerial_map).log_w
        if ll is None or not np.isfinite(ll).all() or np.ptp(ll) == 0:
            return pf.Priors((), None, "compare-all likelihood flat or absent")
        w0 = np.exp(log_prior - log_prior.max())
        mu0, cov0 = w0 @ points / w0.sum(), np.cov(points.T, aweights=w0, bias=True)
        post = np.exp(log_prior + ll - (log_prior + ll).max())
        sites, log_w = [], []
        for p, m, c in zip(*weighted_gmm(points, post, self.k), strict=True):
            site = divide_gaussians(m, c, mu0, cov0)
            if site is not None:  # N(m, c) / N(mu0, cov0) = const × N(site)
                at = site.mean
                scale = _log_gauss(at, m, c) - _log_gauss(at, mu0, cov0)
                sites.append(site)
                log_w.append(np.log(p) + scale[0] - _log_gauss(at, at, site.cov)[0])
        if not sites:
            return pf.Priors((), None, "compare-all likelihood flat here")
        if len(sites) == 1 and not self.bounded:
            return pf.Priors((sites[0],))
        weights = np.exp(np.array(log_w) - max(log_w))
        weights /= weights.sum()
        covs = np.array([s.cov for s in sites])
        log_peaks = np.log(weights) - 0.5 * np.linalg.slogdet(covs)[1]
        peak = log_peaks.max() - np.log(2 * np.pi)
        # Null as a tiny weight where unbounded; else ptp(ll) below the peak.
        null = np.exp(peak - np.ptp(ll)) if self.bounded else 1e-12
        null = null / (1 + null)
        mix = pf.MixturePrior(
            np.array([s.mean for s in sites]),
            covs,
            (1 - null) * weights,
            null,
            1.0,
            choose_by="gaussian",
        )
        return pf.Priors((mix,))


def mixture_site(spec: str):
    k, bounded = int(spec.rstrip("b")), spec.endswith("b")
    return graph_method(
        lambda cfg: MixtureSite(pf.CAPF.from_config(cfg.capf), k, bounded)
    )


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--inflate", default="", help="site covariance factors")
    ap.add_argument(
        "--mixtures", default="", help="sites: K components, 'b' for bounded (1b,3,3b)"
    )
    args = ap.parse_args()
    methods.register("pf:capf-site", site_filter)
    names = ["pf:capf", "pf:capf-site", "isam2:capf"]
    for f in filter(None, args.inflate.split(",")):
        methods.register(f"isam2:capf-x{f}", inflated(float(f)), timed=True)
        names.append(f"isam2:capf-x{f}")
    for spec in filter(None, args.mixtures.split(",")):
        methods.register(f"isam2:capf-mix{spec}", mixture_site(spec), timed=True)
        names.append(f"isam2:capf-mix{spec}")
    nees = bool(args.inflate or args.mixtures)
    error_table(names, args.regime, args.seeds, nees=nees)


if __name__ == "__main__":
    main()
