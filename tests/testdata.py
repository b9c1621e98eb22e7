"""Helpers shared by the tests: small datasets and a filter loop."""

import json

import cv2
import numpy as np

from cvgraph.config import SynthCityConfig
from cvgraph.data.tables import write_table

TINY_CITY = SynthCityConfig(
    size_m=420.0,
    drive_poses=200,
    test_poses=60,
    extra_poses=60,
    extra_min_distance=30.0,
    ground_height_px=16,
    ground_width_px=32,
    aerial_px=24,
)


# Command-line settings for a tiny network that trains in seconds.
TINY_TRAIN = [
    "--set",
    "train.preset=tiny",
    "--set",
    "train.epochs=2",
    "--set",
    "train.kmeans_init=false",
    "--set",
    "train.val_poses=20",
]


def write_tiny(root):
    """A hand-made three-pose dataset, valid in every respect."""
    root.mkdir(parents=True, exist_ok=True)
    manifest = {
        "format_version": 1,
        "name": "tiny",
        "frame": {"units": "m", "origin": None},
        "ground_variants": {"fov120": {"width": 8, "height": 4}},
        "aerial_variants": {"alt50_pitch-50": {"width": 6, "height": 6}},
    }
    (root / "manifest.json").write_text(json.dumps(manifest))
    write_table(
        root / "poses.csv",
        {
            "id": np.array([0, 1, 2]),
            "t": np.array([0.0, 0.2, 0.4]),
            "x": np.array([0.0, 2.0, 4.0]),
            "y": np.zeros(3),
            "z": np.full(3, 2.0),
            "yaw": np.zeros(3),
            "split": np.array(["train", "train", "test"]),
            "aerial_id": np.array([10, 11, 12]),
        },
    )
    write_table(
        root / "aerial.csv",
        {
            "id": np.array([10, 11, 12]),
            "x": np.array([0.5, 2.5, 4.5]),
            "y": np.ones(3),
            "z": np.full(3, 50.0),
            "yaw": np.zeros(3),
            "pitch": np.full(3, -50.0),
            "altitude": np.full(3, 50.0),
            "variant": np.array(["alt50_pitch-50"] * 3),
        },
    )
    (root / "ground" / "fov120").mkdir(parents=True)
    (root / "aerial" / "alt50_pitch-50").mkdir(parents=True)
    for i in range(3):
        cv2.imwrite(
            str(root / "ground" / "fov120" / f"{i:06d}.png"),
            np.full((4, 8, 3), 40 * i, np.uint8),
        )
        cv2.imwrite(
            str(root / "aerial" / "alt50_pitch-50" / f"{10 + i:06d}.png"),
            np.full((6, 6, 3), 40 * i, np.uint8),
        )
    return root


def run_filter(filt, truth, motions, queries, prior):
    """Run ``filt`` over a drive; return estimates, stds and dead reckoning."""
    b = filt.start(prior)
    est, std, dr = [b.mean], [b.std], [prior.mean.copy()]
    for t in range(1, len(truth)):
        b = filt.step(motions[t - 1], queries[t])
        est.append(b.mean)
        std.append(b.std)
        dr.append(dr[-1] + motions[t - 1].delta)
    return np.array(est), np.array(std), np.array(dr)


def custom_estimator(cfg, aerial_map, rng):
    """A user's estimator for ``compare.custom``: dead reckoning under another name."""
    from cvgraph.harness.methods import DeadReckoning

    return DeadReckoning()


def write_line_dataset(root, n_train=12, n_test=6, n_extra=4):
    """A hand-made dataset along a line: train poses, then test poses, 10 m
    apart, and extra training-only poses; each pose's aerial image has id
    ``100 + pose id``. Images are flat grey (for loaders, not for networks)."""
    root.mkdir(parents=True, exist_ok=True)
    n = n_train + n_test
    manifest = {
        "format_version": 1,
        "name": "line",
        "frame": {"units": "m", "origin": None},
        "ground_variants": {"fov120": {"width": 8, "height": 4}},
        "aerial_variants": {"alt50_pitch-50": {"width": 6, "height": 6}},
    }
    (root / "manifest.json").write_text(json.dumps(manifest))

    def poses(ids, x, y, split):
        return {
            "id": ids,
            "t": ids * 0.2,
            "x": x,
            "y": y,
            "z": np.full(len(ids), 2.0),
            "yaw": np.zeros(len(ids)),
            "split": np.array(split),
            "aerial_id": 100 + ids,
        }

    ids = np.arange(n)
    write_table(
        root / "poses.csv",
        poses(ids, 10.0 * ids, np.zeros(n), ["train"] * n_train + ["test"] * n_test),
    )
    extra = n + np.arange(n_extra)
    write_table(
        root / "extra_poses.csv",
        poses(extra, 10.0 * (extra - n), np.full(n_extra, 200.0), ["extra"] * n_extra),
    )
    every = np.arange(n + n_extra)
    x = np.r_[10.0 * ids, 10.0 * (extra - n)]
    y = np.r_[np.zeros(n), np.full(n_extra, 200.0)]
    write_table(
        root / "aerial.csv",
        {
            "id": 100 + every,
            "x": x,
            "y": y,
            "z": np.full(len(every), 50.0),
            "yaw": np.zeros(len(every)),
            "pitch": np.full(len(every), -50.0),
            "altitude": np.full(len(every), 50.0),
            "variant": np.array(["alt50_pitch-50"] * len(every)),
        },
    )
    (root / "ground" / "fov120").mkdir(parents=True)
    (root / "aerial" / "alt50_pitch-50").mkdir(parents=True)
    for i in every:
        cv2.imwrite(
            str(root / "ground" / "fov120" / f"{i:06d}.png"),
            np.full((4, 8, 3), 100, np.uint8),
        )
        cv2.imwrite(
            str(root / "aerial" / "alt50_pitch-50" / f"{100 + i:06d}.png"),
            np.full((6, 6, 3), 100, np.uint8),
        )
    return root
