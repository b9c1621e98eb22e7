"""Velocity and raw IMU synthesised from a drive's poses."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

GRAVITY = 9.81
# White noise (per sample) and constant bias, per axis: a consumer-grade IMU.
ACC_NOISE, ACC_BIAS = 0.05, 0.05  # m/s²
GYRO_NOISE, GYRO_BIAS = 0.004, 0.002  # rad/s


def kinematics(
    t: np.ndarray,
    xy: np.ndarray,
    imu_rate: float,
    rng: np.random.Generator,
    noisy: bool = True,
):
    """World velocity at the pose times ``(T, 3)`` and an IMU record at ``imu_rate``
    Hz: ``(t_imu, acc (n, 3), gyro (n, 3))`` in the body frame (x forward, y left,
    z up), with gravity and, when ``noisy``, bias and white noise."""
    spline = CubicSpline(t, xy, axis=0)
    vel = spline(t, 1)
    t_imu = t[0] + np.arange(0.0, t[-1] - t[0] + 1e-9, 1.0 / imu_rate)
    v = spline(t_imu, 1)
    a = spline(t_imu, 2)
    yaw = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    yaw_rate = np.gradient(yaw, t_imu)
    fwd = np.c_[np.cos(yaw), np.sin(yaw)]
    left = np.c_[-np.sin(yaw), np.cos(yaw)]
    acc = np.c_[(a * fwd).sum(1), (a * left).sum(1), np.full(len(t_imu), GRAVITY)]
    gyro = np.c_[np.zeros(len(t_imu)), np.zeros(len(t_imu)), yaw_rate]
    if not noisy:
        return np.c_[vel, np.zeros(len(t))], (t_imu, acc, gyro)
    acc += rng.normal(0, ACC_BIAS, 3) + rng.normal(0, ACC_NOISE, acc.shape)
    gyro += rng.normal(0, GYRO_BIAS, 3) + rng.normal(0, GYRO_NOISE, gyro.shape)
    return np.c_[vel, np.zeros(len(t))], (t_imu, acc, gyro)


IMU_NOTE = {
    "frame": "body: x forward, y left, z up; acc is specific force (gravity included)",
    "acc_noise_per_sample": ACC_NOISE,
    "acc_bias_sigma": ACC_BIAS,
    "gyro_noise_per_sample": GYRO_NOISE,
    "gyro_bias_sigma": GYRO_BIAS,
}
