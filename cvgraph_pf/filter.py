"""The particle filter of the paper: predict with odometry, weight with
cross-view evidence, resample, and report the weighted mean and covariance."""

from __future__ import annotations

import logging
import re

import numpy as np

from ._config import settings_for
from ._validate import float_array, positive, positive_int
from .aerial_map import AerialMap
from .errors import CvgraphError
from .evidence import as_evidence
from .fixes import DEFAULT_BANDWIDTH, Fix
from .likelihoods import Likelihood
from .resampling import ess, get_resampler
from .state import Belief, Gaussian, Motion

logger = logging.getLogger("cvgraph_pf")


def _generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (
        isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)
    ):
        return np.random.default_rng(rng)
    raise CvgraphError(f"rng: expected a numpy Generator or an int seed, got {rng!r}")


def prior_from_query(
    aerial_map: AerialMap,
    q: object,
    k: int = 20,
    sigma: float = 9.0,
    bandwidth: float = DEFAULT_BANDWIDTH,
) -> tuple[Gaussian, Fix]:
    """The paper's unknown-start prior: the mean of the largest mean-shift cluster
    of the first query's top-``k`` geotags, with ``sigma`` metres on each axis."""
    evidence = as_evidence(aerial_map, q)
    if evidence is None or not evidence.valid:
        raise CvgraphError("start_from_query: the first query has no usable descriptor")
    k = min(positive_int(k, "start_from_query k"), len(aerial_map))
    fix = evidence.fixes(k, bandwidth)[0]
    return Gaussian.isotropic(fix.mean, sigma), fix


class ParticleFilter:
    """A 2-D particle filter over position, weights kept as log-weights.

    ``likelihood`` is ``PPF`` or ``CAPF`` (or anything with their
    ``log_likelihood``). ``resampler`` names a scheme of ``cvgraph_pf.resampling``;
    ``resample_below_ess`` None resamples every step (the paper), a fraction
    f in (0, 1] resamples only when ESS < f·M. A step whose evidence cannot be
    used (NaN query, every weight zero, a rejected fix) keeps the prediction
    alone and returns a belief flagged ``degenerate`` with the reason.
    """

    def __init__(
        self,
        aerial_map: AerialMap,
        likelihood: Likelihood,
        n_particles: int = 200,
        resampler: str = "sus",
        resample_below_ess: float | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        if not isinstance(aerial_map, AerialMap):
            raise CvgraphError(
                "ParticleFilter: aerial_map must be an AerialMap, got "
                f"{type(aerial_map).__name__}"
            )
        if not callable(getattr(likelihood, "log_likelihood", None)):
            raise CvgraphError(
                f"ParticleFilter: likelihood {likelihood!r} has no log_likelihood"
            )
        self.aerial_map = aerial_map
        self.likelihood = likelihood
        self.n_particles = positive_int(n_particles, "n_particles")
        self.resampler_name = resampler
        self._resample = get_resampler(resampler)
        if resample_below_ess is not None:
            resample_below_ess = positive(resample_below_ess, "resample_below_ess")
            if resample_below_ess > 1:
                raise CvgraphError(
                    "resample_below_ess: expected a fraction in (0, 1], got "
                    f"{resample_below_ess}"
                )
        self.resample_below_ess = resample_below_ess
        self.rng = _generator(rng)
        self._particles: np.ndarray | None = None
        self._log_w: np.ndarray | None = None
        self._fix: Fix | None = None
        self._reason: str | None = None
        self._degenerate = False
        self._ess = float("nan")
        self.degenerate_steps = 0
        self._warned: set[str] = set()

    @classmethod
    def from_config(
        cls,
        conf: object,
        aerial_map: AerialMap,
        likelihood: Likelihood,
        rng: np.random.Generator | int | None = None,
    ) -> ParticleFilter:
        """``n_particles``, ``resampler`` and ``resample_below_ess`` from any
        object or mapping that has them (the rest keep their defaults)."""
        own = settings_for(cls.__init__, conf, ("aerial_map", "likelihood", "rng"))
        return cls(aerial_map, likelihood, rng=rng, **own)

    # --- state -----------------------------------------------------------------
    def _require_started(self) -> None:
        if self._particles is None:
            raise CvgraphError(
                "ParticleFilter: call start() or start_from_query() first"
            )

    @property
    def particles(self) -> np.ndarray:
        """Particle positions ``(M, 2)`` (read-only view)."""
        self._require_started()
        view = self._particles.view()
        view.flags.writeable = False
        return view

    @property
    def weights(self) -> np.ndarray:
        """Normalised particle weights ``(M,)``."""
        self._require_started()
        return np.exp(self._log_w)

    # --- the steps -------------------------------------------------------------
    def start(self, prior: Gaussian) -> Belief:
        """Draw M particles from ``prior`` with equal weights."""
        if not isinstance(prior, Gaussian):
            raise CvgraphError(
                f"start: prior must be a Gaussian, got {type(prior).__name__}"
            )
        z = self.rng.standard_normal((self.n_particles, 2))
        w, v = np.linalg.eigh(prior.cov)
        self._particles = prior.mean + z @ (v * np.sqrt(np.clip(w, 0.0, None))).T
        self._log_w = np.full(self.n_particles, -np.log(self.n_particles))
        self._set_info(None, None, False, float(self.n_particles))
        return self.estimate()

    def set_particles(self, particles: object, weights: object | None = None) -> Belief:
        """Start from given particles ``(M, 2)`` and optional weights ``(M,)``."""
        p = float_array(particles, "set_particles particles", ndim=2)
        if p.shape != (self.n_particles, 2):
            raise CvgraphError(
                f"set_particles: expected shape ({self.n_particles}, 2), got {p.shape}"
            )
        if weights is None:
            log_w = np.full(self.n_particles, -np.log(self.n_particles))
        else:
            w = float_array(weights, "set_particles weights", ndim=1)
            if w.shape != (self.n_particles,) or (w < 0).any() or w.sum() <= 0:
                raise CvgraphError(
                    f"set_particles weights: expected {self.n_particles} weights ≥ 0 "
                    "with a positive sum"
                )
            with np.errstate(divide="ignore"):
                log_w = np.log(w / w.sum())
        self._particles = p.copy()
        self._log_w = log_w
        self._set_info(None, None, False, self._current_ess())
        return self.estimate()

    def start_from_query(
        self, q: object, k: int = 20, sigma: float = 9.0, bandwidth: float | None = None
    ) -> Belief:
        """Start around the fix of the first query (the paper's unknown start)."""
        if bandwidth is None:
            bandwidth = getattr(self.likelihood, "bandwidth", DEFAULT_BANDWIDTH)
        prior, fix = prior_from_query(self.aerial_map, q, k, sigma, bandwidth)
        self.start(prior)
        self._fix = fix
        return self.estimate()

    def predict(self, motion: Motion) -> None:
        """Move every particle by the odometry increment plus its noise."""
        self._require_started()
        if not isinstance(motion, Motion):
            raise CvgraphError(
                f"predict: expected a Motion, got {type(motion).__name__}"
            )
        noise = self.rng.standard_normal((self.n_particles, 2)) @ motion.chol.T
        self._particles += motion.delta
        self._particles += noise

    def update(self, q: object) -> None:
        """Re-weight the particles with one step's evidence (a descriptor or an
        Evidence object; None means no evidence this step)."""
        self._require_started()
        evidence = as_evidence(self.aerial_map, q)
        if self._without_evidence(evidence):
            return
        upd = self.likelihood.log_likelihood(self._particles, evidence, self.aerial_map)
        log_w = self._weighed(upd)
        if log_w is None:
            return
        top = log_w.max()
        w = np.exp(log_w - top)
        total = w.sum()
        log_w -= top + np.log(total)
        self._log_w = log_w
        self._set_info(upd.fix, None, False, ess(w, validate=False))

    def _without_evidence(self, evidence) -> bool:
        """True (the step flagged) when there is no usable evidence to weigh by."""
        if evidence is None:
            self._set_info(None, "no evidence", False, self._current_ess())
            return True
        if not evidence.valid:
            self._fallback(None, "query descriptor is not finite")
            return True
        return False

    def _weighed(self, upd) -> np.ndarray | None:
        """The unnormalised log-weights after ``upd``, or None when the step
        keeps the prediction alone (the fallback is taken and flagged)."""
        if upd.log_w is None:
            self._fallback(upd.fix, upd.reason or "likelihood gave no weights")
            return None
        ll = np.asarray(upd.log_w, dtype=np.float64)
        if ll.shape != (self.n_particles,):
            raise CvgraphError(
                f"likelihood returned log-weights of shape {ll.shape}, "
                f"expected ({self.n_particles},)"
            )
        if not (ll < np.inf).all():  # NaN compares False too
            self._fallback(upd.fix, "non-finite log-likelihood")
            return None
        log_w = self._log_w + ll
        if not np.isfinite(log_w.max()):
            self._fallback(upd.fix, "every particle weight is zero")
            return None
        return log_w

    def resample(self) -> None:
        """Draw M particles by the configured scheme; weights become equal."""
        self._require_started()
        idx = self._resample(np.exp(self._log_w), self.rng, validate=False)
        self._particles = self._particles[idx]
        self._log_w = np.full(self.n_particles, -np.log(self.n_particles))

    def estimate(self) -> Belief:
        """Weighted particle mean and covariance, with the latest step's flags."""
        self._require_started()
        w = np.exp(self._log_w)
        mean = w @ self._particles
        d = self._particles - mean
        cov = (d * w[:, None]).T @ d
        return Belief(mean, cov, self._fix, self._degenerate, self._reason, self._ess)

    def step(self, motion: Motion | None, q: object) -> Belief:
        """One time step: predict (if ``motion``), update, resample, estimate."""
        if motion is not None:
            self.predict(motion)
        self.update(q)
        self.resample_if_due()
        return self.estimate()

    def resample_if_due(self) -> None:
        """Resample every step, or with ``resample_below_ess`` only when the
        effective sample size has fallen below that share of M."""
        if self.resample_below_ess is None or (
            self._ess < self.resample_below_ess * self.n_particles
        ):
            self.resample()

    # --- bookkeeping -----------------------------------------------------------
    def _current_ess(self) -> float:
        return ess(np.exp(self._log_w), validate=False)

    def _set_info(
        self, fix: Fix | None, reason: str | None, degenerate: bool, ess: float
    ) -> None:
        self._fix, self._reason, self._degenerate, self._ess = (
            fix,
            reason,
            degenerate,
            ess,
        )

    def _fallback(self, fix: Fix | None, reason: str) -> None:
        self.degenerate_steps += 1
        # Once per kind of reason: the numbers in a message (a cluster's
        # support, say) change from step to step.
        kind = re.sub(r"\d+(\.\d+)?", "#", reason)
        log = logger.debug if kind in self._warned else logger.warning
        self._warned.add(kind)
        log("particle filter: prediction only this step (%s)", reason)
        self._set_info(fix, reason, True, self._current_ess())
