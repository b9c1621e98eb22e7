"""The small value types every estimator speaks: priors, odometry, beliefs."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._validate import covariance2, positive, vector2

if TYPE_CHECKING:
    from .fixes import Fix


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _isotropic(sigma: float, name: str) -> np.ndarray:
    s = positive(sigma, name, allow_zero=True)
    return np.eye(2) * s * s


@dataclass(frozen=True, eq=False)
class Gaussian:
    """A 2-D Gaussian over position: ``mean (2,)`` in metres, ``cov (2,2)`` in m²."""

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _frozen(vector2(self.mean, "Gaussian.mean")))
        object.__setattr__(self, "cov", _frozen(covariance2(self.cov, "Gaussian.cov")))

    @classmethod
    def isotropic(cls, mean: object, sigma: float) -> Gaussian:
        """A Gaussian with standard deviation ``sigma`` (m) on both axes."""
        return cls(mean, _isotropic(sigma, "Gaussian sigma"))


@dataclass(frozen=True, eq=False)
class Motion:
    """One odometry increment: displacement ``delta (2,)`` in the world frame (m)
    and its covariance ``cov (2,2)`` (m²)."""

    delta: np.ndarray
    cov: np.ndarray
    chol: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "delta", _frozen(vector2(self.delta, "Motion.delta")))
        cov = covariance2(self.cov, "Motion.cov")
        object.__setattr__(self, "cov", _frozen(cov))
        # Cholesky of a semi-definite matrix: eigen-decomposition tolerates zeros.
        w, v = np.linalg.eigh(cov)
        object.__setattr__(self, "chol", _frozen(v * np.sqrt(np.clip(w, 0.0, None))))

    @classmethod
    def isotropic(cls, delta: object, sigma: float) -> Motion:
        """An increment with standard deviation ``sigma`` (m) on both axes.

        Cheap in a loop: the covariance and its factor are built once per
        ``sigma`` (the same arrays the general constructor would build)."""
        s = positive(sigma, "Motion sigma", allow_zero=True)
        cov, chol = _isotropic_factors(s)
        motion = object.__new__(cls)
        object.__setattr__(motion, "delta", _frozen(vector2(delta, "Motion.delta")))
        object.__setattr__(motion, "cov", cov)
        object.__setattr__(motion, "chol", chol)
        return motion


@dataclass(frozen=True, eq=False)
class ImuSegment:
    """The raw IMU between two image times ``t0`` < ``t1`` (s): sample times
    ``t (n,)``, specific force ``acc (n, 3)`` (m/s²) and rates ``gyro (n, 3)``
    (rad/s) in the body frame; sample i holds until the next (the last to
    ``t1``), the first from ``t0``."""

    t0: float
    t1: float
    t: np.ndarray
    acc: np.ndarray
    gyro: np.ndarray


@dataclass(frozen=True, eq=False)
class ImuMotion(Motion):
    """An odometry increment that also carries the raw IMU between its two
    image times, for an estimator that integrates the IMU itself."""

    imu: ImuSegment | None = None

    @classmethod
    def of(cls, motion: Motion, imu: ImuSegment) -> ImuMotion:
        """``motion`` with ``imu`` attached (its arrays shared, not rebuilt)."""
        out = object.__new__(cls)
        for name in ("delta", "cov", "chol"):
            object.__setattr__(out, name, getattr(motion, name))
        object.__setattr__(out, "imu", imu)
        return out


@functools.lru_cache(maxsize=64)
def _isotropic_factors(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    probe = Motion(np.zeros(2), _isotropic(sigma, "Motion sigma"))
    return probe.cov, probe.chol


@dataclass(frozen=True, eq=False)
class Belief:
    """An estimator's answer at one step: ``mean (2,)`` and ``cov (2,2)`` in the
    world frame, so ``±3·sqrt(diag(cov))`` is the band on x and y.

    ``degenerate`` is True when the step's evidence could not be used (the belief
    is then the prediction alone) and ``reason`` says why; ``fix`` is the
    position fix the step used, if any; ``ess`` is the effective sample size
    after the update (particle filters only).
    """

    mean: np.ndarray
    cov: np.ndarray
    fix: Fix | None = None
    degenerate: bool = False
    reason: str | None = None
    ess: float = float("nan")

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=np.float64)
        cov = np.asarray(self.cov, dtype=np.float64)
        if mean.shape != (2,) or cov.shape != (2, 2):
            from .errors import CvgraphError

            raise CvgraphError(
                f"Belief: expected mean (2,) and cov (2, 2), got {mean.shape} "
                f"and {cov.shape}"
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    @classmethod
    def of_arrays(
        cls,
        mean: np.ndarray,
        cov: np.ndarray,
        fix: Fix | None,
        degenerate: bool,
        reason: str | None,
        ess: float,
    ) -> Belief:
        """A belief from float64 arrays of shapes (2,) and (2, 2), as an
        estimator's own arithmetic makes them: no checks, no copies."""
        out = object.__new__(cls)
        # Frozen: assignment is refused, so the fields go in all at once.
        out.__dict__.update(
            mean=mean, cov=cov, fix=fix, degenerate=degenerate, reason=reason, ess=ess
        )
        return out

    @property
    def std(self) -> np.ndarray:
        """Standard deviation on x and y (m)."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))
