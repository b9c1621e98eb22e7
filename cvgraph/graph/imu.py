"""Raw-IMU mode: Pose3 / velocity / bias states at fix times, GTSAM IMU
preintegration between them (``ImuFactor`` and a bias random walk), and
position fixes as ``GPSFactor``s (GPS, or cross-view fixes lifted to 3-D)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, V, X

from cvgraph_pf import (
    Belief,
    Gaussian,
    ImuMotion,
    MixtureFix,
    MixturePrior,
    PositionPrior,
    settings_for,
)
from cvgraph_pf.kernels import kernel_width

from ..errors import CvgraphError
from .noise import gaussian, robust
from .vehicle import nhc_factor, plane_factor


@dataclass
class ImuNoise:
    """Continuous-time IMU noise: white noise and bias random-walk sigmas
    (the walk's per sample), and the prior sigmas of the initial biases; and
    what a ground vehicle's motion adds (None: nothing): ``level_sigma``
    (rad), the start's roll and pitch known to be level, and ``nhc_sigma``
    (m per key), the non-holonomic constraint (``nhc_factor``), and
    ``plane_sigma`` (m), every key's height the start's: a drive on a plane."""

    acc_sigma: float = 0.01
    gyro_sigma: float = 1.75e-4
    integration_sigma: float = 1e-4
    acc_bias_sigma: float = 1.67e-4
    gyro_bias_sigma: float = 2.91e-6
    gravity: float = 9.8
    acc_bias_prior: float = 0.1
    gyro_bias_prior: float = 5e-5
    level_sigma: float | None = None
    nhc_sigma: float | None = None
    plane_sigma: float | None = None

    @classmethod
    def from_config(cls, conf: object) -> ImuNoise:
        """From any settings object with (some of) the field names."""
        return cls(**settings_for(cls, conf))


def _params(n: ImuNoise) -> gtsam.PreintegrationParams:
    p = gtsam.PreintegrationParams.MakeSharedU(n.gravity)
    p.setAccelerometerCovariance(np.eye(3) * n.acc_sigma**2)
    p.setGyroscopeCovariance(np.eye(3) * n.gyro_sigma**2)
    p.setIntegrationCovariance(np.eye(3) * max(n.integration_sigma, 1e-6) ** 2)
    return p


def world_position_covariance(pose: gtsam.Pose3, marginal6: np.ndarray) -> np.ndarray:
    """The x-y block of a Pose3 marginal in the world frame: GTSAM expresses it
    in the body frame (rotation first, then translation), so rotate it."""
    r = pose.rotation().matrix()
    cov_t = marginal6[3:, 3:]
    return (r @ cov_t @ r.T)[:2, :2]


class ImuLocalizer:
    """iSAM2 over IMU preintegration with position fixes, one key per fix time.

    ``start(t0, position, yaw, speed)``; ``step(t, acc, gyro, fix, fix_cov)``
    with the IMU samples since the previous key (``fix`` None adds the IMU
    factor only); ``step`` returns the key's belief in the world frame.
    """

    def __init__(
        self, noise: ImuNoise | None = None, kernel: str | None = None
    ) -> None:
        self.noise = noise or ImuNoise()
        self.kernel = kernel
        self._params = _params(self.noise)

    def start(
        self,
        t0: float,
        position: np.ndarray,
        cov: np.ndarray,
        velocity: np.ndarray | None = None,
        yaw: float = 0.0,
        velocity_sigma: float = 1.0,
    ) -> Belief:
        """The first key: ``position`` (3,) with ``cov`` (3, 3); ``velocity`` (3,)
        when known (else 0 with a 1000 m/s σ); ``yaw`` of the body frame."""
        self.k, self.t = 0, float(t0)
        self._height = float(position[2])
        v0 = np.zeros(3) if velocity is None else np.asarray(velocity, float)
        v_sigma = 1000.0 if velocity is None else velocity_sigma
        params = gtsam.ISAM2Params()
        params.setFactorization("QR")  # bias sigmas of 1e-6 make Cholesky fragile
        # Back-substitute only where the update moved the solution by > 1 cm:
        # at the default 1 mm the whole drive is revisited every step and the
        # step's cost grows with the drive (9.5 ms after 1500 synthcity steps,
        # 2.9 ms with 1 cm, the same track to the millimetre).
        gauss_newton = gtsam.ISAM2GaussNewtonParams()
        gauss_newton.setWildfireThreshold(0.01)
        params.setOptimizationParams(gauss_newton)
        self._isam = gtsam.ISAM2(params)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        pose = gtsam.Pose3(gtsam.Rot3.Yaw(yaw), np.asarray(position, float))
        # Orientation and velocity unknown at first: weak priors, the data decide.
        level = self.noise.level_sigma
        level = 1.0 if level is None else level  # roll and pitch
        pose_sigmas = np.r_[level, level, 1.0, np.sqrt(np.diag(cov))]
        graph.add(
            gtsam.PriorFactorPose3(
                X(0), pose, gtsam.noiseModel.Diagonal.Sigmas(pose_sigmas)
            )
        )
        graph.add(
            gtsam.PriorFactorVector(
                V(0), v0, gtsam.noiseModel.Isotropic.Sigma(3, v_sigma)
            )
        )
        bias_sigmas = np.r_[
            np.ones(3) * self.noise.acc_bias_prior,
            np.ones(3) * self.noise.gyro_bias_prior,
        ]
        graph.add(
            gtsam.PriorFactorConstantBias(
                B(0),
                gtsam.imuBias.ConstantBias(),
                gtsam.noiseModel.Diagonal.Sigmas(bias_sigmas),
            )
        )
        values.insert(X(0), pose)
        values.insert(V(0), v0)
        values.insert(B(0), gtsam.imuBias.ConstantBias())
        self._isam.update(graph, values)
        self._state = gtsam.NavState(pose, v0)
        self._bias = gtsam.imuBias.ConstantBias()
        return self._belief()

    def step(
        self,
        t: float,
        imu_t: np.ndarray,
        acc: np.ndarray,
        gyro: np.ndarray,
        fix: np.ndarray | None = None,
        fix_cov: np.ndarray | None = None,
        priors: tuple[PositionPrior | MixturePrior, ...] = (),
    ) -> Belief:
        """One key at ``t``: the IMU samples since the last key, a ``fix``
        (with ``fix_cov``) and ``priors``, a mixture's hypothesis chosen at the
        IMU's prediction of this key."""
        if not np.isfinite(acc).all() or not np.isfinite(gyro).all():
            raise CvgraphError(f"imu: non-finite IMU samples before t = {t}")
        if t <= self.t:
            raise CvgraphError(f"imu: key time {t} is not after {self.t}")
        pim = gtsam.PreintegratedImuMeasurements(self._params, self._bias)
        # Sample i holds from its time to the next sample's (the last one to t).
        stamps = np.r_[np.clip(imu_t, self.t, t), t]
        for i in range(len(acc)):
            dt = stamps[i + 1] - stamps[i]
            if dt > 0:
                pim.integrateMeasurement(acc[i], gyro[i], dt)
        if pim.deltaTij() <= 0:
            raise CvgraphError(f"imu: no IMU samples between t = {self.t} and {t}")
        self.k += 1
        k = self.k
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.ImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), pim))
        # The data set's bias sigmas are per sample: the walk grows as √samples.
        walk = np.r_[
            np.ones(3) * self.noise.acc_bias_sigma,
            np.ones(3) * self.noise.gyro_bias_sigma,
        ] * np.sqrt(max(len(acc), 1))
        graph.add(
            gtsam.BetweenFactorConstantBias(
                B(k - 1),
                B(k),
                gtsam.imuBias.ConstantBias(),
                gtsam.noiseModel.Diagonal.Sigmas(walk),
            )
        )
        pred = pim.predict(self._state, self._bias)
        values.insert(X(k), pred.pose())
        values.insert(V(k), pred.velocity())
        values.insert(B(k), self._bias)
        if self.noise.nhc_sigma is not None:
            moved = pred.pose().translation() - self._state.pose().translation()
            length = float(np.linalg.norm(moved))
            graph.add(nhc_factor(k, pim.deltaRij(), length, self.noise.nhc_sigma))
        if self.noise.plane_sigma is not None:
            graph.add(
                plane_factor(
                    k, pred.pose().translation(), self._height, self.noise.plane_sigma
                )
            )
        if fix is not None:
            graph.add(self._gps(k, fix, fix_cov, self.kernel, None))
        for prior in priors:
            if isinstance(prior, MixturePrior):
                # Committed at the IMU's prediction, never chosen again: a
                # max-mixture factor would cost a Python call per relinearisation.
                prior = prior.chosen_at(pred.pose().translation()[:2])
                if prior is None:
                    continue
            graph.add(
                self._gps(k, prior.mean, prior.cov, prior.kernel, prior.kernel_width)
            )
        try:
            self._isam.update(graph, values)
            # The latest key only: the whole estimate would grow with the drive.
            pose = self._isam.calculateEstimatePose3(X(k))
            velocity = self._isam.calculateEstimateVector(V(k))
            self._bias = self._isam.calculateEstimateConstantBias(B(k))
        except RuntimeError as exc:
            raise CvgraphError(f"imu: GTSAM could not solve key {k} ({exc})") from None
        self._state = gtsam.NavState(pose, velocity)
        self.t = float(t)
        return self._belief()

    @staticmethod
    def _gps(k: int, fix, fix_cov, kernel, width):
        f = np.zeros(3)
        f[: len(fix)] = fix
        cov = np.eye(3) * 1e4  # a 2-D fix says nothing of height
        cov[: len(fix), : len(fix)] = fix_cov
        return gtsam.GPSFactor(X(k), f, robust(gaussian(cov), kernel, width))

    def _belief(self) -> Belief:
        k = self.k
        pose = self._isam.calculateEstimatePose3(X(k))
        cov = world_position_covariance(pose, self._isam.marginalCovariance(X(k)))
        return Belief(pose.translation()[:2], cov)


# What a fix's kernel measures its disagreement against (ImuGraph's kernel_by).
KERNEL_BY = ("fix", "innovation")


class ImuGraph:
    """The estimator contract over ``ImuLocalizer``: each step's ``ImuMotion``
    brings the raw IMU since the previous image, and the measurement model's
    position priors become GPS-like factors. Heading and speed come from the
    IMU: only the start is set from the first increment (its direction and
    speed, weakly held), as a driver's first seconds of odometry would give
    them. The first image's evidence, before any IMU, is not used.

    A stiff IMU chain that a run of wrong fixes has pulled off cannot come
    back: the kernel then discards every later fix. So when the last
    ``lost_steps`` fixes all lie beyond the χ²₂ 99.7 % gate of the estimate
    (by the fix's covariance, as the kernel weighs it) and most of them (60 %)
    agree once carried to one time by the odometry (within ``agree_m``), the
    graph starts again at the latest fix, with the heading and speed of the
    last ten increments; ``reanchors`` counts it. ``lost_steps`` None turns
    it off: on the repetitive city a run of wrong fixes along a parallel
    street can pass the test too (README, "The raw-IMU graph").

    ``kernel_by`` says what a fix's robust kernel measures its disagreement
    against: ``"fix"`` the fix's own covariance (as the velocity graph does),
    ``"innovation"`` the fix's covariance plus the prediction's — the kernel's
    width grows by the largest ratio of the two's standard deviations, so a
    fix is discarded only when it disagrees with the estimate beyond both
    their uncertainties, and a chain that has drifted (its covariance grown)
    takes fixes again.

    With the ``mh`` model (``MixtureFix``) each key takes the hypothesis that
    the IMU's prediction of it is assigned, or none for the null, and keeps
    it (``ImuLocalizer.step``); its hypotheses keep their kernels' widths.
    """

    GATE2 = 11.83  # χ²₂ 99.73 %: a 3σ disagreement in two dimensions

    def __init__(
        self,
        model,
        noise: ImuNoise | None = None,
        aerial_map=None,
        lost_steps: int | None = 25,
        agree_m: float = 20.0,
        kernel_by: str = "fix",
    ) -> None:
        fix_like = not getattr(model, "needs_prediction", False) or isinstance(
            model, MixtureFix
        )
        if not fix_like or not callable(getattr(model, "priors", None)):
            raise CvgraphError(
                f"imu: the IMU graph takes fix-like models (fix, ppf, mh), "
                f"not {model!r}"
            )
        self.model, self.noise, self.aerial_map = model, noise or ImuNoise(), aerial_map
        self.lost_steps, self.agree_m = lost_steps, agree_m
        if kernel_by not in KERNEL_BY:
            raise CvgraphError(
                f"imu.kernel_by: '{kernel_by}' is not one of {', '.join(KERNEL_BY)}"
            )
        self.kernel_by = kernel_by
        self._loc: ImuLocalizer | None = None

    def start(self, prior: Gaussian) -> Belief:
        self._prior, self._loc = prior, None
        self._last = Belief(np.asarray(prior.mean), np.asarray(prior.cov))
        self._odometry = np.zeros(2)  # the increments' sum so far
        self._recent: list[np.ndarray] = []  # the latest motions' increments
        self._off: list[tuple[np.ndarray, np.ndarray]] = []  # (fix, odometry)
        self.reanchors = 0
        return self._last

    def _begin(self, seg, mean, cov2, deltas, motion_cov) -> None:
        dt = seg.t1 - seg.t0
        v = np.r_[np.mean(deltas, axis=0) / dt, 0.0]
        yaw = float(np.arctan2(v[1], v[0]))
        cov = np.eye(3)
        cov[:2, :2] = cov2
        self._loc = ImuLocalizer(self.noise)
        v_sigma = float(np.sqrt(np.trace(motion_cov) / 2 / len(deltas))) / dt + 0.1
        self._loc.start(seg.t0, np.r_[mean, 0.0], cov, v, yaw, v_sigma)

    def step(self, motion, evidence) -> Belief:
        if motion is None:
            return self._last
        if not isinstance(motion, ImuMotion) or motion.imu is None:
            raise CvgraphError(
                "imu: this method needs the drive's IMU (an ImuMotion per step); "
                "the data set has no imu.csv"
            )
        seg = motion.imu
        self._odometry = self._odometry + motion.delta
        self._recent = [*self._recent[-9:], np.asarray(motion.delta)]
        if self._loc is None:
            self._begin(
                seg, self._prior.mean, self._prior.cov, [motion.delta], motion.cov
            )
        priors = ()
        if evidence is not None and getattr(evidence, "valid", True):
            predicted = Gaussian(self._last.mean, self._last.cov + motion.cov)
            answer = self.model.priors(evidence, self.aerial_map, predicted)
            priors = answer.priors
            if self.kernel_by == "innovation":
                priors = [widened(p, predicted.cov) for p in priors]
            candidates = _hypotheses(priors[0]) if priors else []
            if self._lost(candidates, predicted):
                latest = candidates[0]
                self.reanchors += 1
                self._off = []
                self._begin(seg, latest.mean, latest.cov, self._recent, motion.cov)
        self._last = self._loc.step(
            seg.t1, seg.t, seg.acc, seg.gyro, priors=tuple(priors)
        )
        return self._last

    def _lost(self, candidates: list[PositionPrior], predicted: Gaussian) -> bool:
        """Whether the last ``lost_steps`` fixes disagree with the estimate and
        agree with each other (``candidates``: this step's fix, or a mixture's
        hypotheses, largest first, all of which must disagree)."""
        if not candidates or self.lost_steps is None:
            return False
        # Judged as the kernel judges a fix: by the fix's own covariance (the
        # estimate's grows without bound once it is off).
        first = candidates[0]
        far = all(
            (c.mean - predicted.mean) @ np.linalg.solve(c.cov, c.mean - predicted.mean)
            > self.GATE2
            for c in candidates
        )
        if not far:
            self._off = []
            return False
        self._off = [*self._off[-(self.lost_steps - 1) :], (first.mean, self._odometry)]
        if len(self._off) < self.lost_steps:
            return False
        # Each fix carried to now by the odometry since it was taken; most of
        # them (wrong fixes come in too) must agree on one place.
        here = np.array([f + (self._odometry - o) for f, o in self._off])
        near = np.linalg.norm(here - np.median(here, axis=0), axis=1) <= self.agree_m
        return bool(near.mean() >= 0.6)


def _hypotheses(prior: PositionPrior | MixturePrior) -> list[PositionPrior]:
    """A prior as its hypotheses, largest first (a fix is its own one)."""
    if isinstance(prior, MixturePrior):
        return [
            PositionPrior(m, c, prior.kernel, prior.kernel_width)
            for m, c in zip(prior.means, prior.covs, strict=True)
        ]
    return [prior]


def widened(prior: PositionPrior | MixturePrior, predicted_cov: np.ndarray):
    """``prior`` with its kernel's width scaled so that the kernel measures a
    disagreement against the fix's covariance plus ``predicted_cov``: by the
    square root of the largest eigenvalue of cov⁻¹ (cov + predicted_cov), the
    worst direction's ratio of the two standard deviations."""
    if prior.kernel is None or isinstance(prior, MixturePrior):
        return prior  # a mixture's hypotheses keep their kernels (ImuGraph)
    ratio = np.linalg.eigvals(np.linalg.solve(prior.cov, prior.cov + predicted_cov))
    scale = float(np.sqrt(np.max(ratio.real)))
    return replace(
        prior, kernel_width=kernel_width(prior.kernel, prior.kernel_width) * scale
    )
