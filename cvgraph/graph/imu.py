"""Raw-IMU mode: Pose3 / velocity / bias states at fix times, GTSAM IMU
preintegration between them (``ImuFactor`` and a bias random walk), and
position fixes as ``GPSFactor``s (GPS, or cross-view fixes lifted to 3-D)."""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, V, X

from cvgraph_pf import (
    Belief,
    MixturePrior,
    PositionPrior,
    settings_for,
)
from cvgraph_pf._validate import one_of, positive_int

from ..errors import CvgraphError
from .noise import gaussian, robust
from .vehicle import chord_heading, nhc_factor, plane_factor

OPTIMIZERS = ("gauss-newton", "dogleg")  # ImuLocalizer's iSAM2 step


@dataclass
class _Held:
    """A key's mixture, the hypothesis it holds (None: the null) and that
    hypothesis' factor's index in the iSAM2 (None: no factor)."""

    key: int
    mix: MixturePrior
    choice: int | None
    index: int | None = None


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

    ``window_steps``: every that many keys a fresh iSAM2 starts from the newest
    key's joint marginal (pose, velocity, bias), so that a step's cost stays
    that of a short drive; None holds the whole drive, whose relinearisations
    then touch ever more keys (steps of 0.2–0.4 s late in a synthcity drive).

    ``redecide_steps``: a mixture's hypothesis is committed at the IMU's
    prediction of its key; with this set, after each update the mixtures of
    the last that many keys (since the current iSAM2 started) are assigned
    again at their keys' new estimates, and a key whose choice changed has its
    factor swapped (iSAM2's factor removal) — a max-mixture's re-choice, made
    once per step in Python instead of at every relinearisation. None: never.

    ``optimizer``: iSAM2's step, ``"gauss-newton"`` or ``"dogleg"`` (Powell's
    trust region, which bounds a step where fixes far off pull the stiff
    chain hard, as the paper's untrusted Gaussian does).
    """

    def __init__(
        self,
        noise: ImuNoise | None = None,
        kernel: str | None = None,
        window_steps: int | None = None,
        redecide_steps: int | None = None,
        optimizer: str = "gauss-newton",
    ) -> None:
        if window_steps is not None:
            window_steps = positive_int(window_steps, "imu.window_steps")
        if redecide_steps is not None:
            redecide_steps = positive_int(redecide_steps, "imu.redecide_steps")
        self.noise = noise or ImuNoise()
        self.kernel, self.window_steps = kernel, window_steps
        self.redecide_steps = redecide_steps
        self.optimizer = one_of(optimizer, OPTIMIZERS, "imu.optimizer")
        self.redecisions = 0  # choices the re-choice changed (each a factor swap)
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
        self._anchor = 0  # the key the current iSAM2 started from
        self._held: list[_Held] = []  # the mixtures a re-choice may revisit
        params = gtsam.ISAM2Params()
        params.setFactorization("QR")  # bias sigmas of 1e-6 make Cholesky fragile
        # Back-substitute only where the update moved the solution by > 1 cm:
        # at the default 1 mm the whole drive is revisited every step and the
        # step's cost grows with the drive (9.5 ms after 1500 synthcity steps,
        # 2.9 ms with 1 cm, the same track to the millimetre).
        step = (
            gtsam.ISAM2DoglegParams()
            if self.optimizer == "dogleg"
            else gtsam.ISAM2GaussNewtonParams()
        )
        step.setWildfireThreshold(0.01)
        params.setOptimizationParams(step)
        self._isam_params = params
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
        self._ahead = None  # predict's preintegration, for step to reuse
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
        ahead, self._ahead = self._ahead, None
        if ahead is not None and ahead[0] == t and ahead[1] is acc:
            pim, dts = ahead[2:]  # predict integrated these very samples
        else:
            pim, dts = self._preintegrate(t, imu_t, acc, gyro)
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
            graph.add(
                nhc_factor(
                    k,
                    pim.deltaRij(),
                    length,
                    self.noise.nhc_sigma,
                    self._chord_heading(acc, gyro, dts),
                )
            )
        if self.noise.plane_sigma is not None:
            graph.add(
                plane_factor(
                    k, pred.pose().translation(), self._height, self.noise.plane_sigma
                )
            )
        if fix is not None:
            graph.add(self._gps(k, fix, fix_cov, self.kernel, None))
        held, slots = [], []  # this key's mixtures; (held, place in graph)
        for prior in priors:
            if isinstance(prior, MixturePrior):
                # Committed at the IMU's prediction (a max-mixture factor would
                # cost a Python call per relinearisation); redecide_steps
                # assigns it again once per step.
                h = _Held(k, prior, prior.choice_at(pred.pose().translation()[:2]))
                if h.choice is not None:
                    slots.append((h, graph.size()))
                    graph.add(self._hypothesis(h))
                held.append(h)
                continue
            graph.add(
                self._gps(k, prior.mean, prior.cov, prior.kernel, prior.kernel_width)
            )
        try:
            added = self._isam.update(graph, values).getNewFactorsIndices()
            for h, slot in slots:
                h.index = added[slot]
            if self.redecide_steps is None:
                self._held = held  # the newest key's only: nothing is redone
            else:
                self._held += held
                self._redecide(k)
            # The latest key only: the whole estimate would grow with the drive.
            pose = self._isam.calculateEstimatePose3(X(k))
            velocity = self._isam.calculateEstimateVector(V(k))
            self._bias = self._isam.calculateEstimateConstantBias(B(k))
        except RuntimeError as exc:
            raise CvgraphError(f"imu: GTSAM could not solve key {k} ({exc})") from None
        self._state = gtsam.NavState(pose, velocity)
        self.t = float(t)
        belief = self._belief()
        if self.window_steps is not None and k - self._anchor >= self.window_steps:
            self._restart()
        return belief

    def _redecide(self, k: int) -> None:
        """Assign the last ``redecide_steps`` keys' mixtures again at their
        keys' estimates, swapping the factors of those whose choice changed."""
        first = max(k - self.redecide_steps, self._anchor + 1)
        self._held = [h for h in self._held if h.key >= first]
        graph, remove, slots, changed = gtsam.NonlinearFactorGraph(), [], [], 0
        for h in self._held:
            xy = self._isam.calculateEstimatePose3(X(h.key)).translation()[:2]
            c = h.mix.choice_at(xy)
            if c == h.choice:
                continue
            changed += 1
            if h.index is not None:
                remove.append(h.index)
            h.choice, h.index = c, None
            if c is not None:
                slots.append((h, graph.size()))
                graph.add(self._hypothesis(h))
        if not changed:
            return
        self.redecisions += changed
        added = self._isam.update(graph, gtsam.Values(), remove).getNewFactorsIndices()
        for h, slot in slots:
            h.index = added[slot]

    def predict(self, t: float, imu_t, acc, gyro) -> np.ndarray:
        """The position (2,) that the IMU samples since the last key predict
        for a key at ``t``, from the current estimate and bias (what ``step``
        starts its key from; a ``step`` to ``t`` with these samples next
        reuses the integration)."""
        pim, dts = self._preintegrate(t, imu_t, acc, gyro)
        self._ahead = (t, acc, pim, dts)
        return pim.predict(self._state, self._bias).pose().translation()[:2]

    def _preintegrate(self, t: float, imu_t, acc, gyro):
        if not np.isfinite(acc).all() or not np.isfinite(gyro).all():
            raise CvgraphError(f"imu: non-finite IMU samples before t = {t}")
        if t <= self.t:
            raise CvgraphError(f"imu: key time {t} is not after {self.t}")
        pim = gtsam.PreintegratedImuMeasurements(self._params, self._bias)
        # Sample i holds from its time to the next sample's (the last one to t).
        dts = np.diff(np.r_[np.clip(imu_t, self.t, t), t])
        for i in range(len(acc)):
            if dts[i] > 0:
                pim.integrateMeasurement(acc[i], gyro[i], dts[i])
        if pim.deltaTij() <= 0:
            raise CvgraphError(f"imu: no IMU samples between t = {self.t} and {t}")
        return pim, dts

    def _restart(self) -> None:
        """A fresh iSAM2 holding the newest key alone, from its joint marginal
        over pose, velocity and bias (a linear factor at the estimate)."""
        k = self.k
        keys = [X(k), V(k), B(k)]
        joint = self._isam.jointMarginalInformation(gtsam.KeyVector(keys))
        info = np.block([[joint.at(a, b) for b in keys] for a in keys])
        w, vecs = np.linalg.eigh(0.5 * (info + info.T))
        r = np.sqrt(np.clip(w, 0.0, None))[:, None] * vecs.T  # info = rᵀ r
        at = gtsam.Values()
        at.insert(X(k), self._state.pose())
        at.insert(V(k), self._state.velocity())
        at.insert(B(k), self._bias)
        linear = gtsam.JacobianFactor(
            X(k),
            r[:, :6],
            V(k),
            r[:, 6:9],
            B(k),
            r[:, 9:],
            np.zeros(15),
            gtsam.noiseModel.Unit.Create(15),
        )
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.LinearContainerFactor(linear, at))
        self._isam = gtsam.ISAM2(self._isam_params)
        self._isam.update(graph, at)
        self._anchor = k
        self._held = []

    def _chord_heading(self, acc, gyro, dts) -> float | None:
        """The step's chord direction from its samples (``chord_heading``)."""
        forward = self._state.pose().rotation().unrotate(self._state.velocity())[0]
        return chord_heading(
            np.asarray(gyro)[:, 2] - self._bias.gyroscope()[2],
            np.asarray(acc)[:, 0] - self._bias.accelerometer()[0],
            dts,
            float(forward),
        )

    def _hypothesis(self, h: _Held):
        """The hypothesis ``h`` holds as its key's position factor."""
        m = h.mix
        return self._gps(
            h.key, m.means[h.choice], m.covs[h.choice], m.kernel, m.kernel_width
        )

    @staticmethod
    def _gps(k: int, fix, fix_cov, kernel, width):
        f = np.zeros(3)
        f[: len(fix)] = fix
        cov = np.eye(3) * 1e4  # a 2-D fix says nothing of height
        cov[: len(fix), : len(fix)] = fix_cov
        return gtsam.GPSFactor(X(k), f, robust(gaussian(cov), kernel, width))

    @property
    def speed(self) -> float:
        """The newest key's horizontal speed estimate (m/s)."""
        return float(np.linalg.norm(self._state.velocity()[:2]))

    def _belief(self) -> Belief:
        """The newest key's belief: its estimate (``_state``, read once per
        step) and its marginal."""
        pose = self._state.pose()
        cov = world_position_covariance(pose, self._isam.marginalCovariance(X(self.k)))
        return Belief(pose.translation()[:2], cov)
