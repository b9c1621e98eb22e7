"""What a measurement model gives a factor graph: position priors.

A particle filter asks a measurement model for the log-likelihood of each
particle; a factor graph asks the same model for ``Priors``: Gaussian position
measurements, each optionally under a robust kernel. A model whose likelihood
is no Gaussian (compare-all) answers with a Gaussian *site*: what turns the
prediction into a posterior's moments — the prediction times the likelihood
on a grid (``site_from_likelihood``), or a particle filter's cloud
(``FilterSite``, as an ``InformationSite``, which may widen the belief).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ._validate import one_of
from .errors import CvgraphError
from .fixes import Fix
from .kernels import robust_loss
from .state import Gaussian


@dataclass(frozen=True, eq=False)
class PositionPrior:
    """A position measurement ``mean (2,)`` with covariance ``cov (2, 2)`` (m²),
    under the robust ``kernel`` (None: Gaussian) of ``kernel_width``."""

    mean: np.ndarray
    cov: np.ndarray
    kernel: str | None = None
    kernel_width: float | None = None


CHOICES = ("gaussian", "kernel")


@dataclass(frozen=True, eq=False)
class MixturePrior:
    """Several hypotheses for one position: Gaussians ``means (C, 2)``,
    ``covs (C, 2, 2)`` with probabilities ``weights (C,)``, and a null
    hypothesis ("none is right") of probability ``null_weight`` spread
    uniformly over ``null_area`` m². With a robust ``kernel`` each
    hypothesis' ½e² becomes the kernel's loss ρ(e).

    ``choose_by`` says how a position is assigned a hypothesis: ``"kernel"``
    weighs all of them by their kernelled terms (the density
    ``Σ w_c exp(−ρ_c) / Z_c + null``, and in a graph the least kernelled
    cost); ``"gaussian"`` assigns it to the hypothesis (or the null) whose
    plain Gaussian term is largest, and only that one's term, under the
    kernel, counts. A bounded kernel makes every far hypothesis cost about
    the same, so under ``"kernel"`` a heavy cluster far away can outweigh a
    light one at the position; ``"gaussian"`` keeps that decision with the
    distances. Without a kernel the two are the same mixture."""

    means: np.ndarray
    covs: np.ndarray
    weights: np.ndarray
    null_weight: float
    null_area: float
    kernel: str | None = None
    kernel_width: float | None = None
    choose_by: str = "kernel"

    def __post_init__(self) -> None:
        one_of(self.choose_by, CHOICES, "MixturePrior choose_by")

    def _parts(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each hypothesis' log weight over its normaliser ``(C,)`` and its
        squared Mahalanobis distance at each point ``(len(points), C)``."""
        pts = np.atleast_2d(points)
        d = pts[:, None, :] - self.means[None, :, :]
        maha2 = np.einsum("pci,cij,pcj->pc", d, np.linalg.inv(self.covs), d)
        log_norm = np.log(2 * np.pi) + 0.5 * np.linalg.slogdet(self.covs)[1]
        return np.log(self.weights) - log_norm, maha2

    def _with_null(self, terms: np.ndarray) -> np.ndarray:
        null = np.full((len(terms), 1), np.log(self.null_weight / self.null_area))
        return np.hstack([terms, null])

    def _terms(self, consts: np.ndarray, maha2: np.ndarray) -> np.ndarray:
        loss = robust_loss(maha2, self.kernel, self.kernel_width)
        return self._with_null(consts - loss)

    def log_terms(self, points: np.ndarray) -> np.ndarray:
        """``(len(points), C + 1)``: the log of each hypothesis' term of the
        density at each point, the null last."""
        return self._terms(*self._parts(points))

    def _chosen(self, consts: np.ndarray, maha2: np.ndarray) -> np.ndarray:
        """Each point's hypothesis (``C``: the null) by ``choose_by``."""
        if self.choose_by == "gaussian":
            return self._with_null(consts - 0.5 * maha2).argmax(axis=1)
        return self._terms(consts, maha2).argmax(axis=1)

    def choice_at(self, point: np.ndarray) -> int | None:
        """The index of the hypothesis ``point (2,)`` is assigned by
        ``choose_by``, or None for the null."""
        consts, maha2 = self._parts(np.asarray(point, dtype=np.float64)[None])
        c = int(self._chosen(consts, maha2)[0])
        return None if c == len(self.weights) else c

    def chosen_at(self, point: np.ndarray) -> PositionPrior | None:
        """The hypothesis ``point (2,)`` is assigned (as a max-mixture factor
        at that estimate would choose it, by ``choose_by``) as a
        ``PositionPrior`` under the kernel, or None when it is the null."""
        c = self.choice_at(point)
        if c is None:
            return None
        return PositionPrior(
            self.means[c], self.covs[c], self.kernel, self.kernel_width
        )

    def reweighted(self, scale: np.ndarray, renormalise: bool = True) -> MixturePrior:
        """The mixture with each hypothesis' weight times ``scale (C,)`` (a
        boolean mask keeps or drops), those at 0 dropped; with ``renormalise``
        the kept weights are scaled back to the hypotheses' total, so that
        the null's share stays."""
        scale = np.asarray(scale, dtype=np.float64)
        keep = scale > 0
        w = self.weights[keep] * scale[keep]
        if renormalise:
            w = w * self.weights.sum() / w.sum()
        return replace(self, means=self.means[keep], covs=self.covs[keep], weights=w)

    def log_density(self, points: np.ndarray) -> np.ndarray:
        """The log of the mixture's density at each point ``(M, 2)`` (under
        ``"gaussian"``, of the term of each point's hypothesis)."""
        consts, maha2 = self._parts(points)
        terms = self._terms(consts, maha2)
        if self.choose_by == "gaussian" and self.kernel is not None:
            chosen = self._chosen(consts, maha2)
            return terms[np.arange(len(terms)), chosen]
        top = terms.max(axis=1)
        return top + np.log(np.exp(terms - top[:, None]).sum(axis=1))


@dataclass(frozen=True, eq=False)
class Priors:
    """A model's answer to a factor graph for one step: its ``priors`` (empty
    when the evidence says nothing, with ``reason``), and the fix used."""

    priors: tuple[PositionPrior | MixturePrior | InformationSite, ...] = ()
    fix: Fix | None = None
    reason: str | None = None


def _grid(n: int, span: float) -> np.ndarray:
    u = np.linspace(-span, span, n)
    return np.stack(np.meshgrid(u, u, indexing="ij"), axis=-1).reshape(-1, 2)


def _moments(points: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = w / w.sum()
    mean = w @ points
    d = points - mean
    return mean, (d * w[:, None]).T @ d


def prediction_grid(
    predicted: Gaussian, n: int = 15, span: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """An ``n × n`` grid over ±``span`` σ of ``predicted`` along its axes: the
    points ``(n², 2)`` and the prediction's log density there (up to a
    constant)."""
    mu, cov = np.asarray(predicted.mean), np.asarray(predicted.cov)
    w_eig, v = np.linalg.eigh(cov)
    if w_eig[0] <= 0:
        raise CvgraphError("site_from_likelihood: the prediction is degenerate")
    u = _grid(n, span)
    points = mu + u @ (v * np.sqrt(w_eig)).T
    return points, -0.5 * (u * u).sum(axis=1)


def site_from_likelihood(
    log_likelihood: Callable[[np.ndarray], np.ndarray | None],
    predicted: Gaussian,
    n: int = 15,
    span: float = 3.0,
    min_gain: float = 1e-3,
) -> PositionPrior | None:
    """The Gaussian measurement that, multiplied into ``predicted``, gives the
    Gaussian fitted to ``predicted × likelihood``.

    The product is evaluated on an ``n × n`` grid over ±``span`` σ of the
    prediction; the prediction's own moments are taken on the same grid, so the
    grid's truncation cancels. A direction in which the likelihood adds less
    than ``min_gain`` of the prediction's information (or removes some) gets
    that floor of information and no pull. None when the likelihood says
    nothing (None, or flat within the grid).
    """
    points, log_prior = prediction_grid(predicted, n, span)
    ll = log_likelihood(points)
    if ll is None:
        return None
    ll = np.asarray(ll, dtype=np.float64)
    if not (ll < np.inf).all() or not np.isfinite(ll.max()):
        return None
    mu0, cov0 = _moments(points, np.exp(log_prior - log_prior.max()))
    log_post = log_prior + ll
    mu1, cov1 = _moments(points, np.exp(log_post - log_post.max()))
    return divide_gaussians(mu1, cov1, mu0, cov0, min_gain)


@dataclass(frozen=True, eq=False)
class InformationSite:
    """A Gaussian factor ``exp(−½ xᵀ info x + vectorᵀ x − ½ constant)`` on a
    position, in information form: ``info (2, 2)`` symmetric and possibly
    indefinite (a site that widens the belief in a direction where the
    evidence spread it), ``vector (2,)``. Exact where a position prior would
    have to be clipped. ``between`` sets ``constant`` so that the site's cost
    plus its prediction's is zero at its minimum, which keeps a graph's total
    cost non-negative (a least-squares solver stops at a cost ≤ 0)."""

    info: np.ndarray
    vector: np.ndarray
    constant: float = 0.0

    @classmethod
    def between(
        cls, posterior: Gaussian, prediction: Gaussian
    ) -> InformationSite | None:
        """The site that turns ``prediction`` into ``posterior`` (None when
        either covariance is not positive definite)."""
        infos = []
        for g in (posterior, prediction):
            cov = np.asarray(g.cov, float)
            if not np.isfinite(cov).all() or np.linalg.eigvalsh(cov)[0] <= 0:
                return None
            infos.append(np.linalg.inv(cov))
        info1, info0 = infos
        mu1, mu0 = np.asarray(posterior.mean), np.asarray(prediction.mean)
        # ½(x−μ₁)ᵀ info₁ (x−μ₁) − ½(x−μ₀)ᵀ info₀ (x−μ₀), expanded
        return cls(
            0.5 * ((info1 - info0) + (info1 - info0).T),
            info1 @ mu1 - info0 @ mu0,
            float(mu1 @ info1 @ mu1 - mu0 @ info0 @ mu0),
        )

    def as_position_prior(
        self, prediction: Gaussian, min_gain: float = 1e-3
    ) -> PositionPrior | None:
        """The site as a Gaussian measurement, for a graph that takes only
        those: a direction that gains less than ``min_gain`` of
        ``prediction``'s largest information gets that floor and no pull;
        None when none gains."""
        mu0 = np.asarray(prediction.mean, float)
        floor = min_gain * np.linalg.eigvalsh(np.linalg.inv(prediction.cov))[-1]
        lam, vec = np.linalg.eigh(self.info)
        kept = lam > floor
        if not kept.any():
            return None
        lam = np.where(kept, lam, floor)
        pull = vec.T @ (self.vector - self.info @ mu0)  # = vecᵀ info₁ (μ₁ − μ₀)
        offset = vec @ np.where(kept, pull / lam, 0.0)
        return PositionPrior(mu0 + offset, (vec / lam) @ vec.T)


def divide_gaussians(
    mu1: np.ndarray,
    cov1: np.ndarray,
    mu0: np.ndarray,
    cov0: np.ndarray,
    min_gain: float = 1e-3,
) -> PositionPrior | None:
    """The Gaussian site ``N(mu1, cov1) / N(mu0, cov0)``: what a measurement
    must have been to turn the prediction ``(mu0, cov0)`` into ``(mu1, cov1)``,
    clipped as ``InformationSite.as_position_prior`` clips."""
    prediction = Gaussian(mu0, cov0)
    site = InformationSite.between(Gaussian(mu1, cov1), prediction)
    return None if site is None else site.as_position_prior(prediction, min_gain)
