"""What a ground vehicle's motion tells the raw-IMU graph beyond its IMU: it
does not slip sideways or leave the road, and on a flat city it stays at
one height (``ImuNoise``'s ``nhc_sigma`` and ``plane_sigma``)."""

from __future__ import annotations

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X


def nhc_factor(
    k: int, turn: gtsam.Rot3, length: float, sigma: float
) -> gtsam.BetweenFactorPose3:
    """The non-holonomic constraint between keys ``k - 1`` and ``k``: a wheeled
    vehicle neither slips sideways nor leaves the road, so its displacement
    from the previous key is the chord of an arc along its heading, at half
    the heading change ``turn`` (the gyro's), ``length`` long (the IMU's
    prediction) — to ``sigma`` m across the chord and vertically. The
    rotation and the length are left to the ``ImuFactor`` (σ 10³ here)."""
    half = 0.5 * turn.yaw()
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


def plane_factor(
    k: int, predicted: np.ndarray, height: float, sigma: float
) -> gtsam.GPSFactor:
    """Key ``k``'s height held at ``height`` to ``sigma`` m, a drive on a
    plane; its x-y (at the ``predicted`` position) held to 1 km, which asks
    nothing of the fixes."""
    at = np.r_[np.asarray(predicted, float)[:2], height]
    sigmas = np.r_[1e3, 1e3, sigma]
    return gtsam.GPSFactor(X(k), at, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
