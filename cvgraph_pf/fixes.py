"""Position fixes: mean-shift clustering of the geotags of the top-k retrievals.

This is the one implementation of the PPF measurement, of the unknown-start
initialisation and of the graph backend's cross-view priors.

``mean_shift`` is a vectorised numpy rewrite of scikit-learn's ``MeanShift``
(flat kernel, every point a seed, ``cluster_all=True``): it returns the same
centres and labels (the tests check it against scikit-learn) about a hundred
times faster on the 20 points of one step, where scikit-learn's per-seed loop
costs some 15 ms. ``backend="sklearn"`` uses scikit-learn itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._config import settings_for
from ._validate import float_array, positive
from .errors import CvgraphError

# The mean-shift window (m) of every fix: the paper does not give it.
DEFAULT_BANDWIDTH = 20.0
# An isotropic 2-D Gaussian with this σ (m) has a Rayleigh-distributed magnitude
# of 4.58 ± 2.39 m, close to the 4.58 ± 2.44 m AirSim desync between a ground
# image and its aerial geotag that the paper reports.
PAPER_PAIRING_SIGMA = 3.65


@dataclass(frozen=True, eq=False)
class Fix:
    """One cluster of retrieved geotags, read as a position measurement.

    ``mean`` is the mean of the member geotags (the paper's z_t), ``cov`` their
    sample covariance (zeros for a single member), ``support`` the number of
    members, ``members`` their aerial-image indices in retrieval order, ``center``
    the mode mean-shift converged to, and ``k`` how many images were retrieved.
    """

    mean: np.ndarray
    cov: np.ndarray
    support: int
    members: np.ndarray
    center: np.ndarray
    k: int


def mean_shift(
    points: np.ndarray, bandwidth: float, max_iter: int = 300
) -> tuple[np.ndarray, np.ndarray]:
    """Flat-kernel mean-shift seeded at every point: ``(centers (C, 2), labels (n,))``.

    Centres are ordered as scikit-learn orders them (by the number of points in
    their window, then by coordinates, descending).
    """
    x = np.asarray(points, dtype=np.float64)
    n = x.shape[0]
    r2 = bandwidth * bandwidth
    stop = 1e-3 * bandwidth
    means = x.copy()
    intensity = np.zeros(n, dtype=np.intp)
    iters = np.zeros(n, dtype=np.intp)
    active = np.arange(n)
    while active.size:
        m = means[active]
        dx = m[:, 0, None] - x[None, :, 0]  # the sums of squares, term by term
        dy = m[:, 1, None] - x[None, :, 1]
        d2 = dx * dx + dy * dy
        inside = d2 <= r2
        count = inside.sum(axis=1)
        empty = count == 0
        intensity[active[empty]] = 0  # scikit-learn drops a seed whose window empties
        keep = ~empty
        act, m, inside, count = active[keep], m[keep], inside[keep], count[keep]
        new = (inside @ x) / count[:, None]
        means[act] = new
        intensity[act] = count
        sx, sy = (new - m).T  # the step's length as np.linalg.norm sums it
        done = (np.sqrt(sx * sx + sy * sy) <= stop) | (iters[act] == max_iter)
        iters[act[~done]] += 1
        active = act[~done]
    found: dict[tuple[float, float], int] = {}
    for c, k in zip(map(tuple, means), intensity, strict=True):
        if k:
            found[(float(c[0]), float(c[1]))] = int(k)
    if not found:
        raise CvgraphError("mean_shift: no seed kept a point in its window")
    ranked = sorted(found.items(), key=lambda item: (item[1], item[0]), reverse=True)
    centers = np.array([c for c, _ in ranked])
    near = (
        ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2) <= r2
    ).tolist()
    unique = [True] * len(centers)
    for i, row in enumerate(near):
        if unique[i]:
            unique = [u and not c for u, c in zip(unique, row, strict=True)]
            unique[i] = True
    centers = centers[np.array(unique, dtype=bool)]
    labels = ((x[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2).argmin(axis=1)
    return centers, labels


def _sample_cov(points: np.ndarray) -> np.ndarray:
    """The sample covariance of ``points (n, 2)``, n > 1: ``np.cov``'s
    arithmetic step for step (the same bits), without its overhead."""
    x = np.array(points.T, dtype=np.float64)
    x -= x.mean(axis=1)[:, None]
    c = np.dot(x, x.T)
    c *= np.true_divide(1, x.shape[1] - 1)
    return c


def _sklearn_mean_shift(points: np.ndarray, bandwidth: float):
    from sklearn.cluster import MeanShift

    model = MeanShift(bandwidth=bandwidth).fit(points)
    return model.cluster_centers_, model.labels_


def cluster_fixes(
    xy: object,
    bandwidth: float,
    indices: np.ndarray | None = None,
    backend: str = "numpy",
) -> tuple[Fix, ...]:
    """Cluster retrieved geotags ``xy (k, 2)`` (in retrieval order) into fixes.

    Fixes are ranked by support, ties broken by the best retrieval rank among
    their members, so ``fixes[0]`` is "the largest cluster" of the paper.
    ``indices`` are the aerial-image ids of the rows (default ``0..k-1``).
    """
    pts = float_array(xy, "cluster_fixes xy", ndim=2)
    if pts.shape[0] == 0 or pts.shape[1] != 2:
        raise CvgraphError(
            f"cluster_fixes xy: expected shape (k≥1, 2), got {pts.shape}"
        )
    bw = positive(bandwidth, "mean-shift bandwidth")
    ids = np.arange(len(pts)) if indices is None else np.asarray(indices)
    if backend == "numpy":
        centers, labels = mean_shift(pts, bw)
    elif backend == "sklearn":
        centers, labels = _sklearn_mean_shift(pts, bw)
    else:
        raise CvgraphError(f"mean-shift backend: '{backend}' is not numpy or sklearn")
    clusters = []
    for label in np.unique(labels):
        rows = np.flatnonzero(labels == label)
        member_xy = pts[rows]
        cov = _sample_cov(member_xy) if len(rows) > 1 else np.zeros((2, 2))
        mean = member_xy.mean(axis=0)
        clusters.append((-len(rows), rows[0], mean, cov, rows, centers[label]))
    clusters.sort(key=lambda c: (c[0], c[1]))
    return tuple(
        Fix(
            mean=mean,
            cov=cov,
            support=len(rows),
            members=ids[rows],
            center=np.asarray(center, dtype=np.float64),
            k=len(pts),
        )
        for _, _, mean, cov, rows, center in clusters
    )


@dataclass
class FixModel:
    """How a mean-shift fix becomes a position measurement (the robust fix
    model: the graph's priors and the ``RobustFix`` likelihood).

    The covariance is the standard error of the cluster mean — the members'
    spread, never below the pairing noise, over the support — times
    ``spread_weight`` (retrievals of neighbouring images are not independent),
    plus ``floor_sigma``² per axis for what averaging cannot remove; all of it
    times ``correlation_steps``: consecutive queries retrieve overlapping
    images, so their fixes err together, and a run of L correlated fixes
    carries about the information of one. On synthcity the fix errors'
    autocorrelation is 0.65 at one step and 0.28 at fifteen (integrated time
    ≈ 35 steps); 15 is the default. A fix with fewer than ``min_support``
    members is not used; ``clusters`` is how many of a step's largest
    clusters are.
    """

    k: int = 20
    bandwidth: float = DEFAULT_BANDWIDTH
    pairing_sigma: float = PAPER_PAIRING_SIGMA
    floor_sigma: float = 3.0
    min_support: int = 3
    clusters: int = 1
    spread_weight: float = 4.0
    correlation_steps: float = 15.0

    @classmethod
    def from_config(cls, conf: object, ppf: object | None = None) -> FixModel:
        """From any settings object, with the fix's ``k`` and ``bandwidth``
        from the PPF's when given (the graph and the PPF share one fix)."""
        own = settings_for(cls, conf)
        if ppf is not None:
            own.update({n: getattr(ppf, n) for n in ("k", "bandwidth")})
        return cls(**own)

    def used(self, fixes: tuple[Fix, ...]) -> list[Fix]:
        """The fixes of one step this model uses, largest first."""
        return [f for f in fixes[: self.clusters] if f.support >= self.min_support]

    def select(self, evidence) -> tuple[list[Fix], Fix | None, str | None]:
        """One step's used fixes (largest first), the largest cluster, and why
        none is used; a used fix that is not finite is an error."""
        found = evidence.fixes(self.k, self.bandwidth)
        used = self.used(found)
        if any(not np.isfinite(f.mean).all() for f in used):
            raise CvgraphError("fix model: a fix is not finite")
        if used:
            return used, used[0], None
        first = found[0] if found else None
        n = first.support if first else 0
        return [], first, f"largest cluster has {n} < {self.min_support}"

    def covariance(self, fix: Fix) -> np.ndarray:
        """The measurement covariance of ``fix`` (m²)."""
        n = max(fix.support, 1)
        spread = np.maximum(fix.cov, 0.0) if fix.support > 1 else np.zeros((2, 2))
        spread = spread + np.eye(2) * max(
            0.0, self.pairing_sigma**2 - np.trace(spread) / 2
        )
        cov = self.spread_weight * spread / n + np.eye(2) * self.floor_sigma**2
        return self.correlation_steps * cov
