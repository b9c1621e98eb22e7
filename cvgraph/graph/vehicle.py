"""What a ground vehicle's motion tells the raw-IMU graph beyond its IMU: it
does not slip sideways or leave the road, and on a flat city it stays at
one height (``ImuNoise``'s ``nhc_sigma`` and ``plane_sigma``)."""

from __future__ import annotations

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X


def nhc_factor(
    k: int,
    turn: gtsam.Rot3,
    length: float,
    sigma: float,
    heading: float | None = None,
) -> gtsam.BetweenFactorPose3:
    """The non-holonomic constraint between keys ``k - 1`` and ``k``: a wheeled
    vehicle neither slips sideways nor leaves the road, so its displacement
    from the previous key is a chord along its heading, ``length`` long (the
    IMU's prediction), in the direction ``heading`` of the previous key's
    frame (``chord_heading``; by default half the heading change ``turn``, an
    arc's) — to ``sigma`` m across the chord and vertically. The rotation and
    the length are left to the ``ImuFactor`` (σ 10³ here)."""
    half = 0.5 * turn.yaw() if heading is None else heading
    chord = np.array([np.cos(half), np.sin(half), 0.0]) * length
    # GTSAM measures the translation's error in the new key's frame, where the
    # chord lies at -half: the free axis is turned onto it, so that a longer
    # or shorter step is not read as a sideways one.
    along = gtsam.Rot3.Yaw(-half).matrix()
    cov = np.eye(6) * 1e6
    cov[3:, 3:] = along @ np.diag([1e6, sigma**2, sigma**2]) @ along.T
    return gtsam.BetweenFactorPose3(
        X(k - 1),
        X(k),
        gtsam.Pose3(turn, chord),
        gtsam.noiseModel.Gaussian.Covariance(cov),
    )


def chord_heading(
    gyro_z: np.ndarray, acc_x: np.ndarray, dt: np.ndarray, speed: float
) -> float | None:
    """The direction of a step's chord in its first key's frame, for a vehicle
    that does not slip: the mean of its headings along the way weighted by its
    speed, both integrated from the IMU samples (yaw rates ``gyro_z`` and
    forward accelerations ``acc_x``, bias removed, over ``dt`` s each) from the
    forward ``speed`` at the first key, each at its sample's midpoint. Half the
    turn on an arc at a steady speed; where the turn is not steady (a corner
    taken inside the step) the way the vehicle really went. ``None`` where it
    hardly moved (the direction means nothing)."""
    yaw_end = np.cumsum(gyro_z * dt)
    speed_end = speed + np.cumsum(acc_x * dt)
    yaw = yaw_end - 0.5 * gyro_z * dt
    weight = (speed_end - 0.5 * acc_x * dt) * dt
    east, north = (
        float(np.sum(weight * np.cos(yaw))),
        float(np.sum(weight * np.sin(yaw))),
    )
    if np.hypot(east, north) < 1e-3:
        return None
    return float(np.arctan2(north, east))


def plane_factor(
    k: int, predicted: np.ndarray, height: float, sigma: float
) -> gtsam.GPSFactor:
    """Key ``k``'s height held at ``height`` to ``sigma`` m, a drive on a
    plane; its x-y (at the ``predicted`` position) held to 1 km, which asks
    nothing of the fixes."""
    at = np.r_[np.asarray(predicted, float)[:2], height]
    sigmas = np.r_[1e3, 1e3, sigma]
    return gtsam.GPSFactor(X(k), at, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
