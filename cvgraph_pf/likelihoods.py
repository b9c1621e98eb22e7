"""Measurement models: the paper's two ways of weighting particles with
cross-view evidence (PPF, CAPF) and the robust fix model (``RobustFix``).

Each model answers both estimator families: ``log_likelihood`` weights a
particle filter's particles, ``priors`` gives a factor graph its position
priors for the same step (``cvgraph_pf.priors``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ._config import settings_for
from ._validate import covariance2, float_array, positive, positive_int
from .aerial_map import AerialMap
from .errors import CvgraphError
from .evidence import Evidence
from .fixes import DEFAULT_BANDWIDTH, Fix
from .priors import PositionPrior, Priors, site_from_likelihood
from .state import Gaussian


@dataclass(frozen=True, eq=False)
class Update:
    """A likelihood's answer for one step.

    ``log_w (M,)`` holds the log-likelihood of each particle (up to a constant),
    or None when the evidence says nothing this step, with ``reason`` saying why.
    ``fix`` is the position fix used, for likelihoods that use one.
    """

    log_w: np.ndarray | None
    fix: Fix | None = None
    reason: str | None = None


class Likelihood(Protocol):
    """Weights particles ``(M, 2)`` given one step's evidence."""

    def log_likelihood(
        self, particles: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> Update: ...


class MeasurementModel(Likelihood, Protocol):
    """A likelihood that can also give a factor graph its position priors,
    given the graph's prediction for the step."""

    def priors(
        self, evidence: Evidence, aerial_map: AerialMap | None, predicted: Gaussian
    ) -> Priors: ...


def mahalanobis2(r: np.ndarray, info: np.ndarray) -> np.ndarray:
    a, b, c = info[0, 0], info[0, 1], info[1, 1]
    return a * r[:, 0] ** 2 + 2.0 * b * r[:, 0] * r[:, 1] + c * r[:, 1] ** 2


def measurement_cov(sigma_o: object, sigma_o_is: str = "variance") -> np.ndarray:
    """Σo from a scalar variance, two diagonal variances, or a 2×2 matrix (m²);
    with ``sigma_o_is="std"``, from one or two standard deviations (m)."""
    arr = float_array(sigma_o, "PPF sigma_o")
    if sigma_o_is not in ("variance", "std"):
        raise CvgraphError(f"PPF sigma_o_is: 'variance' or 'std', got {sigma_o_is!r}")
    if sigma_o_is == "std":
        if arr.ndim == 2:
            raise CvgraphError("PPF sigma_o: as std, give a scalar or two values")
        arr = arr * arr
    if arr.ndim == 0:
        arr = np.eye(2) * positive(float(arr), "PPF sigma_o")
    elif arr.shape == (2,):
        arr = np.diag(arr)
    cov = covariance2(arr, "PPF sigma_o")
    if np.linalg.eigvalsh(cov)[0] <= 0:
        raise CvgraphError("PPF sigma_o: must be positive definite")
    return cov


class PPF:
    """Prediction-based weighting: ``w_i ∝ exp(-½ (z − p_i)ᵀ Σo⁻¹ (z − p_i))``.

    ``z`` is the mean of the largest mean-shift cluster of the top-``k`` geotags.
    ``sigma_o`` is Σo in m² (the paper's diag(3, 3) read as variances), or
    standard deviations in m with ``sigma_o_is="std"``.
    Options beyond the paper, off by default: ``min_support`` rejects a fix whose
    cluster has fewer members; ``gate`` rejects a fix more than ``gate``
    Mahalanobis units from every particle. A rejected fix leaves the step to
    prediction alone. ``last_fix`` is the fix of the latest call.
    """

    def __init__(
        self,
        k: int = 20,
        sigma_o: object = 3.0,
        bandwidth: float = DEFAULT_BANDWIDTH,
        min_support: int = 1,
        gate: float | None = None,
        sigma_o_is: str = "variance",
    ) -> None:
        self.k = positive_int(k, "PPF k")
        self.sigma_o = measurement_cov(sigma_o, sigma_o_is)
        self.bandwidth = positive(bandwidth, "PPF bandwidth")
        self.min_support = positive_int(min_support, "PPF min_support")
        self.gate = None if gate is None else positive(gate, "PPF gate")
        self._info = np.linalg.inv(self.sigma_o)
        self.last_fix: Fix | None = None

    @classmethod
    def from_config(cls, conf: object) -> PPF:
        """From any object or mapping with (some of) the constructor's names."""
        return cls(**settings_for(cls.__init__, conf))

    def __repr__(self) -> str:
        return (
            f"PPF(k={self.k}, sigma_o={self.sigma_o.tolist()}, "
            f"bandwidth={self.bandwidth}, min_support={self.min_support}, "
            f"gate={self.gate})"
        )

    @property
    def per_particle(self) -> bool:
        """Each particle's log-likelihood depends on it alone (not with a
        gate, which looks at all of them): runs may be weighted in one call."""
        return self.gate is None

    def _largest(
        self, evidence: Evidence, aerial_map: AerialMap | None
    ) -> tuple[Fix, str | None]:
        """The largest cluster of the top-k (k at most the map's size), and
        why it is not used when its support is too small."""
        k = self.k if aerial_map is None else min(self.k, len(aerial_map))
        fix = evidence.fixes(k, self.bandwidth)[0]
        if fix.support < self.min_support:
            return fix, f"largest cluster has {fix.support} < {self.min_support}"
        return fix, None

    def log_likelihood(
        self, particles: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> Update:
        fix, reason = self._largest(evidence, aerial_map)
        self.last_fix = fix
        if reason is not None:
            return Update(None, fix, reason)
        maha2 = mahalanobis2(particles - fix.mean, self._info)
        if self.gate is not None and maha2.min() > self.gate**2:
            return Update(
                None, fix, f"fix outside the {self.gate}σ gate of all particles"
            )
        return Update(-0.5 * maha2, fix)

    def priors(
        self, evidence: Evidence, aerial_map: AerialMap | None, predicted: Gaussian
    ) -> Priors:
        """The fix as a Gaussian prior of covariance Σo, no kernel; the gate is
        taken against the prediction (its covariance plus Σo)."""
        fix, reason = self._largest(evidence, aerial_map)
        if reason is not None:
            return Priors((), fix, reason)
        if self.gate is not None:
            info = np.linalg.inv(np.asarray(predicted.cov) + self.sigma_o)
            r = (fix.mean - np.asarray(predicted.mean))[None, :]
            if mahalanobis2(r, info)[0] > self.gate**2:
                return Priors((), fix, f"fix outside the {self.gate}σ gate")
        return Priors((PositionPrior(fix.mean, self.sigma_o),), fix)


class CAPF:
    """Compare-all weighting: ``w_i ∝ 1 / ‖I_q − I_i‖₂``, with ``I_i`` the
    descriptor of the aerial image whose geotag is nearest particle ``i``.

    A distance of exactly zero is clipped to ``eps`` so the weight stays finite.
    ``max_reach`` (m, off by default) gives zero weight to a particle whose
    nearest aerial image is farther than that: it stands outside the map.
    A factor graph gets the compare-all likelihood near its prediction as a
    moment-matched Gaussian (``priors``), so it needs the prediction.
    """

    needs_prediction = True

    def __init__(self, max_reach: float | None = None, eps: float = 1e-12) -> None:
        self.max_reach = (
            None if max_reach is None else positive(max_reach, "CAPF max_reach")
        )
        self.eps = positive(eps, "CAPF eps")

    @classmethod
    def from_config(cls, conf: object) -> CAPF:
        """From any object or mapping with (some of) the constructor's names."""
        return cls(**settings_for(cls.__init__, conf))

    def __repr__(self) -> str:
        return f"CAPF(max_reach={self.max_reach})"

    def log_likelihood(
        self, particles: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> Update:
        if self.max_reach is None:
            idx = aerial_map.nearest_index(particles)
            return Update(-np.log(np.maximum(evidence.distances(idx), self.eps)))
        idx, metres = aerial_map.nearest(particles)
        near = metres <= self.max_reach
        if not near.any():
            return Update(None, None, f"no aerial image within {self.max_reach} m")
        log_w = np.full(len(particles), -np.inf)
        log_w[near] = -np.log(np.maximum(evidence.distances(idx[near]), self.eps))
        return Update(log_w)

    def log_likelihoods(
        self, runs: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> np.ndarray | None:
        """The log-weights ``(R, M)`` that ``log_likelihood`` gives each run's
        particles ``runs (R, M, 2)``: one nearest-tile lookup for all of them,
        then each run's distances asked in run order, so every run gets what
        it would get alone. None where the runs must be asked one by one
        (a reach limit, whose answer may have no weights)."""
        if self.max_reach is not None:
            return None
        r, m = runs.shape[:2]
        idx = aerial_map.nearest_index(runs.reshape(r * m, 2))
        idx = idx.reshape(r, m)
        in_turn = getattr(evidence, "distances_in_turn", None)
        if in_turn is not None:
            dist = in_turn(idx)
        else:
            dist = np.stack([evidence.distances(i) for i in idx])
        return -np.log(np.maximum(dist, self.eps))

    def priors(
        self, evidence: Evidence, aerial_map: AerialMap | None, predicted: Gaussian
    ) -> Priors:
        """The compare-all likelihood over the aerial images near the
        prediction, as the Gaussian site that moment matching gives."""
        if aerial_map is None:
            raise CvgraphError(
                "CAPF priors: the compare-all model needs the aerial map"
            )
        site = site_from_likelihood(
            lambda pts: self.log_likelihood(pts, evidence, aerial_map).log_w,
            predicted,
        )
        if site is None:
            return Priors((), None, "compare-all likelihood flat near the prediction")
        return Priors((site,))
