"""Does a small mixture fitted to the compare-all likelihood close the gap
between iSAM2 with the CAPF model and the CAPF particle filter?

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
"""

from __future__ import annotations

import numpy as np
from _regimes import error_table, graph_method, study_parser

import cvgraph_pf as pf
from cvgraph.harness import methods
from cvgraph_pf.priors import MixturePrior, Priors, _grid, _moments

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
    mu, cov = np.asarray(predicted.mean), np.asarray(predicted.cov)
    w_eig, v = np.linalg.eigh(cov)
    u = _grid(N, SPAN)
    points = mu + u @ (v * np.sqrt(w_eig)).T
    log_prior = -0.5 * (u * u).sum(axis=1)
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


def main() -> None:
    ap = study_parser(__doc__)
    ap.add_argument("--components", default="1,3")
    args = ap.parse_args()
    names = ["pf:capf", "isam2:capf"]
    for c in args.components.split(","):
        methods.register(f"isam2:capf-mix{c}", factory("isam2", int(c)), timed=True)
        names.append(f"isam2:capf-mix{c}")
    error_table(names, args.regime, args.seeds)


if __name__ == "__main__":
    main()
