"""Does a small mixture fitted to the compare-all likelihood close the gap
between iSAM2 with the CAPF model and the CAPF particle filter?
The figures below name the grid site ``isam2:capf``, as it was then; it
now runs as ``isam2:capf-grid``, and ``isam2:capf`` is the filter site.

The Gaussian site (``cvgraph_pf.site_from_likelihood``) summarises the
prediction × likelihood on a 15 × 15 grid by one Gaussian. Here the same
grid's posterior is split into the basins of its local maxima (steepest
ascent on the grid); the ``components`` heaviest basins are each moment
matched and divided by the prediction, and the sites become one max-mixture
prior (weights from the basins' masses), so the graph keeps the modes apart.

    CVGRAPH_DATA=… PYTHONPATH=. python benchmarks/capf_mixture.py --seeds 0,1,2

Measured (default city, seed 0, 5 runs; mean error m, complete / test):
pf:capf 7.44 / 9.34, isam2:capf (the Gaussian site) 10.51 / 12.10,
isam2:capf-mix1 45.54 / 34.06, isam2:capf-mix3 73.00 / 35.38. The basins of
the noisy compare-all posterior are narrow, so their sites are far more
confident than the likelihood is, and the graph follows local bumps; the
whole-grid Gaussian site stays the graph's CAPF prior. (Stopped after seed 0:
the verdict did not need seeds 1 and 2.)

``--em 1b,3`` fits the grid's posterior by EM instead (``MixtureSite``),
optionally under a null that caps the prior's cost at the likelihood's range
over the grid (compare-all weights are bounded, a Gaussian's cost is not),
and prints NEES shares too. Measured (repetitive city, development seed 7,
5 runs; error m and NEES <= 5.99 share, complete / test): isam2:capf 11.00 /
13.53 (0.78 / 0.71), em1b 11.52 / 14.01 (0.77 / 0.71), em3 376.80 / 149.82
(0.01 / 0.00; run beside other methods: isam2:capf's complete drive read
11.00, 11.03 and 11.10 m in runs with different companions, cause not
measured). A max-mixture keeps one piece of a unimodal posterior, and a
piece a third as wide, divided by the prediction, claims about eight times
the prediction's information. One seed: a diagnosis, not a table.
"""

from __future__ import annotations

import numpy as np
from _regimes import error_table, graph_method, grid_site_method, study_parser

import cvgraph_pf as pf
from cvgraph.harness import methods
from cvgraph_pf.priors import (
    MixturePrior,
    Priors,
    _moments,
    divide_gaussians,
    prediction_grid,
)

N, SPAN = 15, 3.0


def _basins(log_post: np.ndarray) -> np.ndarray:
    """Each grid cell's local maximum (steepest ascent over 8 neighbours)."""
    g = log_post.reshape(N, N)
    pad = np.pad(g, 1, constant_values=-np.inf)
    best = np.arange(N * N).reshape(N, N)
    best_val = g.copy()
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            v = pad[1 + di : 1 + di + N, 1 + dj : 1 + dj + N]
            idx = np.add.outer(np.arange(N) + di, np.zeros(N, int)) * N + (
                np.arange(N) + dj
            )
            up = v > best_val
            best = np.where(up, idx, best)
            best_val = np.where(up, v, best_val)
    step = best.ravel()
    for _ in range(2 * N):
        step = step[step]
    return step


def mixture_site(log_likelihood, predicted: pf.Gaussian, components: int, area: float):
    """The Gaussian site, or a max-mixture of up to ``components`` sites."""
    points, log_prior = prediction_grid(predicted, N, SPAN)
    w_eig = np.linalg.eigh(np.asarray(predicted.cov))[0]
    ll = log_likelihood(points)
    if ll is None or not np.isfinite(np.max(ll)):
        return None
    log_post = log_prior + np.asarray(ll, float)
    post = np.exp(log_post - log_post.max())
    mu0, cov0 = _moments(points, np.exp(log_prior - log_prior.max()))
    info0 = np.linalg.inv(cov0)
    floor = 1e-3 * np.linalg.eigvalsh(info0)[-1]
    top = _basins(log_post)
    heads, mass = np.unique(top, return_counts=False), []
    for h in heads:
        mass.append(post[top == h].sum())
    order = np.argsort(mass)[::-1][:components]
    means, covs, weights = [], [], []
    cell = (np.sqrt(w_eig).max() * 2 * SPAN / (N - 1)) ** 2 / 12
    for k in order:
        members = top == heads[k]
        if members.sum() < 3:
            continue
        m1, c1 = _moments(points[members], post[members])
        c1 = c1 + np.eye(2) * cell
        lam, vec = np.linalg.eigh(np.linalg.inv(c1) - info0)
        lam = np.maximum(lam, floor)
        s_info = (vec * lam) @ vec.T
        s_cov = np.linalg.inv(s_info)
        s_mean = s_cov @ (np.linalg.inv(c1) @ m1 - info0 @ mu0)
        joint = cov0 + s_cov
        d = s_mean - mu0
        log_n = -0.5 * d @ np.linalg.solve(joint, d) - 0.5 * np.linalg.slogdet(joint)[1]
        means.append(s_mean)
        covs.append(s_cov)
        weights.append(np.log(mass[k] / sum(mass)) - log_n)
    if not means:
        return None
    w = np.exp(np.array(weights) - max(weights))
    return MixturePrior(np.array(means), np.array(covs), w / w.sum(), 1e-3, area)


class MixtureCAPF(pf.CAPF):
    """CAPF whose graph prior is the mixture of sites."""

    def __init__(self, components: int, **kw) -> None:
        super().__init__(**kw)
        self.components = components

    def priors(self, evidence, aerial_map, predicted):
        lo, hi = aerial_map.xy.min(axis=0), aerial_map.xy.max(axis=0)
        area = float(np.prod(np.maximum(hi - lo, 1.0)))
        site = mixture_site(
            lambda p: self.log_likelihood(p, evidence, aerial_map).log_w,
            predicted,
            self.components,
            area,
        )
        return Priors((site,)) if site is not None else Priors((), None, "flat")


def factory(mode: str, components: int):
    return graph_method(
        lambda cfg: MixtureCAPF(components, max_reach=cfg.capf.max_reach), mode
    )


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
    site's grid fitted by ``k`` Gaussians (EM), each divided by the
    prediction; with ``bounded``, a null hypothesis the likelihood's range
    over the grid below the best hypothesis' peak, so that the prior never
    costs more than the compare-all likelihood can (``k`` 1 without it is the
    Gaussian site but for the fit's small ridge)."""

    needs_prediction = True

    def __init__(self, capf: pf.CAPF, k: int, bounded: bool) -> None:
        self.capf, self.k, self.bounded = capf, k, bounded

    def priors(self, evidence, aerial_map, predicted):
        points, log_prior = prediction_grid(predicted, N, SPAN)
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


def em_factory(spec: str):
    """iSAM2 with ``MixtureSite``: ``spec`` is K, with a ``b`` for bounded."""
    k, bounded = int(spec.rstrip("b")), spec.endswith("b")
    return graph_method(
        lambda cfg: MixtureSite(pf.CAPF.from_config(cfg.capf), k, bounded)
    )


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--components", default="1,3", help="basin mixtures")
    ap.add_argument("--em", default="", help="EM mixtures: K, 'b' bounded (1b,3)")
    args = ap.parse_args()
    # Their baseline is the grid site; isam2:capf is now the filter site.
    methods.register("isam2:capf-grid", grid_site_method(), timed=True)
    names = ["pf:capf", "isam2:capf-grid", "isam2:capf"]
    for c in filter(None, args.components.split(",")):
        methods.register(f"isam2:capf-mix{c}", factory("isam2", int(c)), timed=True)
        names.append(f"isam2:capf-mix{c}")
    for spec in filter(None, args.em.split(",")):
        methods.register(f"isam2:capf-em{spec}", em_factory(spec), timed=True)
        names.append(f"isam2:capf-em{spec}")
    error_table(names, args.regime, args.seeds, nees=bool(args.em))


if __name__ == "__main__":
    main()
