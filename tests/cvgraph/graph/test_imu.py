import gtsam
import numpy as np
import pytest

from cvgraph.config import load_config
from cvgraph.data.registry import resolve
from cvgraph.graph.imu import fuse_gps, world_position_covariance


@pytest.fixture(scope="module")
def kitti():
    return resolve("kitti_imu", load_config()).load()


def test_kitti_imu_is_in_the_registry(kitti):
    assert len(kitti.imu.t) > 40_000 and len(kitti.gps_t) > 400
    assert np.median(np.diff(kitti.imu.t)) == pytest.approx(0.01, rel=0.05)


def test_with_gps_the_estimate_follows_gps(kitti):
    out = fuse_gps(kitti, gps_sigma=1.0)
    err = np.linalg.norm(out["mean"] - out["gps"], axis=1)[10:]  # after convergence
    # Measured (GPS σ = 1 m): median 1.2 m, mean 2.2 m, 95th percentile 7.0 m.
    assert np.median(err) < 2.0 and err.mean() < 3.5 and np.percentile(err, 95) < 10.0


def test_without_gps_the_drift_stays_bounded_and_inside_the_band(kitti):
    out = fuse_gps(kitti, gps_sigma=1.0, withhold=(120.0, 150.0))
    held = out["withheld"]
    assert held.sum() >= 25
    err = out["mean"][held] - out["gps"][held]
    sigma = np.sqrt(np.diagonal(out["cov"][held], axis1=1, axis2=2))
    # Measured: 5.7 m mean, 17.6 m at worst after 30 s of IMU alone.
    assert np.linalg.norm(err, axis=1).max() < 30.0
    assert (np.abs(err) <= 3 * sigma).all(axis=1).mean() >= 0.95
    assert sigma[-1].min() > 5 * sigma[0].max()  # the band grows without GPS
    after = np.flatnonzero(held)[-1] + 5
    assert np.linalg.norm(out["mean"][after] - out["gps"][after]) < 5.0  # re-acquired


def test_pose_marginals_are_rotated_into_the_world_frame():
    # Body-frame translation σ = (2, 1): facing north (yaw 90°) it is σ = (1, 2).
    pose = gtsam.Pose3(gtsam.Rot3.Yaw(np.pi / 2), np.zeros(3))
    marginal = np.diag([0.1, 0.1, 0.1, 4.0, 1.0, 9.0])
    np.testing.assert_allclose(
        world_position_covariance(pose, marginal), np.diag([1.0, 4.0]), atol=1e-12
    )
