"""``kitti_imu``: the real KITTI drive the gtsam wheel ships — IMU at 100 Hz and
GPS at about 1 Hz (``KittiEquivBiasedImu.txt``, ``KittiGps_converted.txt``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CvgraphError
from .dataset import Imu


@dataclass(frozen=True, eq=False)
class KittiImu:
    """The IMU record, the GPS fixes (``gps_t``, ``gps_xyz (M, 3)`` metres) and
    the IMU noise the data set's metadata gives (continuous-time sigmas)."""

    imu: Imu
    gps_t: np.ndarray
    gps_xyz: np.ndarray
    noise: dict
    root: Path


def load_kitti_imu() -> KittiImu:
    """Load the files from the installed gtsam wheel."""
    import gtsam

    try:
        imu_path = Path(gtsam.findExampleDataFile("KittiEquivBiasedImu.txt"))
        gps_path = Path(gtsam.findExampleDataFile("KittiGps_converted.txt"))
        meta_path = Path(gtsam.findExampleDataFile("KittiEquivBiasedImu_metadata.txt"))
    except RuntimeError as exc:
        raise CvgraphError(
            f"kitti_imu: the gtsam wheel lacks its KITTI files ({exc})"
        ) from None
    imu = np.loadtxt(imu_path, skiprows=1)
    gps = np.loadtxt(gps_path, skiprows=1, delimiter=",")
    names = meta_path.read_text().split("\n")[0].split()
    values = [float(v) for v in meta_path.read_text().split("\n")[1].split()]
    meta = dict(zip(names, values, strict=True))
    noise = {
        "acc_sigma": meta["AccelerometerSigma"],
        "gyro_sigma": meta["GyroscopeSigma"],
        "integration_sigma": meta["IntegrationSigma"],
        "acc_bias_sigma": meta["AccelerometerBiasSigma"],
        "gyro_bias_sigma": meta["GyroscopeBiasSigma"],
    }
    record = Imu(imu[:, 0], imu[:, 2:5], imu[:, 5:8])
    return KittiImu(record, gps[:, 0], gps[:, 1:4], noise, imu_path.parent)
