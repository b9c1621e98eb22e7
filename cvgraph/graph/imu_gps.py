"""The IMU graph with GPS as its fixes: KITTI's drive through
``ImuLocalizer``, some of its fixes withheld to see the drift."""

from __future__ import annotations

import time

import numpy as np

from .imu import ImuLocalizer, ImuNoise


def fuse_gps(
    kitti,
    gps_sigma: float = 1.0,
    withhold: tuple[float, float] | None = None,
    start: int = 1,
) -> dict:
    """Run ``ImuLocalizer`` over the KITTI drive with its GPS as position fixes,
    optionally withholding the fixes between ``withhold`` seconds (from the
    start). Returns keys' times, beliefs (mean, cov), the GPS, the withheld
    mask and the seconds per key. ``start`` skips the first GPS fix, which
    precedes a 2 s gap in the IMU record."""
    gps_t, gps = kitti.gps_t[start:], kitti.gps_xyz[start:]
    v0 = (gps[1] - gps[0]) / (gps_t[1] - gps_t[0])
    loc = ImuLocalizer(ImuNoise(**kitti.noise))
    loc.start(gps_t[0], gps[0], np.eye(3) * gps_sigma**2, v0)
    t = kitti.imu.t
    held = np.zeros(len(gps_t), dtype=bool)
    if withhold is not None:
        rel = gps_t - gps_t[0]
        held = (rel > withhold[0]) & (rel < withhold[1])
    means, covs, secs = [], [], []
    lo = np.searchsorted(t, gps_t[0], side="right")
    for i in range(1, len(gps_t)):
        hi = np.searchsorted(t, gps_t[i], side="right")
        t0 = time.perf_counter()
        fix = None if held[i] else gps[i]
        b = loc.step(
            gps_t[i],
            t[lo:hi],
            kitti.imu.acc[lo:hi],
            kitti.imu.gyro[lo:hi],
            fix,
            np.eye(3) * gps_sigma**2,
        )
        secs.append(time.perf_counter() - t0)
        means.append(b.mean)
        covs.append(b.cov)
        lo = hi
    return {
        "t": gps_t[1:],
        "mean": np.array(means),
        "cov": np.array(covs),
        "gps": gps[1:, :2],
        "withheld": held[1:],
        "step_s": np.array(secs),
    }
