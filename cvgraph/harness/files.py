"""The files a comparison leaves behind, readable without cvgraph: results.json,
metrics.csv, errors.csv, TUM trajectories (valid ``evo_ape`` input)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .metrics import METRIC_KEYS

METRIC_COLUMNS = ["method", "split", "runs", *METRIC_KEYS]
ERROR_COLUMNS = [
    "split",
    "method",
    "run",
    "step",
    "t",
    "ex",
    "ey",
    "sx",
    "sy",
    "lateral",
    "longitudinal",
]


def trajectory_file(split: str, method: str | None = None, run: int = 0) -> str:
    """The TUM file name of a method's track in run ``run`` (``:`` of
    ``estimator:model`` becomes ``-``, which every file system takes); without
    a method, the split's ground truth."""
    if method is None:
        return f"{split}_ground_truth.tum"
    return f"{split}_{method.replace(':', '-')}_run{run}.tum"


def write_tum(path: Path, t: np.ndarray, xy: np.ndarray, yaw: np.ndarray | None = None):
    """``timestamp tx ty tz qx qy qz qw`` per line (z = 0; heading as a yaw
    quaternion when known, else identity)."""
    yaw = np.zeros(len(t)) if yaw is None else yaw
    qz, qw = np.sin(yaw / 2), np.cos(yaw / 2)
    rows = np.c_[t, xy, np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t)), qz, qw]
    np.savetxt(path, rows, fmt="%.6f")


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(path, ndmin=2)
    return data[:, 0], data[:, 1:3]


def write_metrics_csv(path: Path, records: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, METRIC_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow(
                {k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()}
            )


def write_errors_csv(path: Path, blocks: list[dict]) -> None:
    """``blocks``: dicts of equal-length arrays per (split, method, run)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ERROR_COLUMNS)
        for b in blocks:
            n = len(b["t"])
            for i in range(n):
                w.writerow(
                    [
                        b["split"],
                        b["method"],
                        b["run"],
                        i,
                        f"{b['t'][i]:.3f}",
                        *(f"{b[k][i]:.4f}" for k in ERROR_COLUMNS[5:]),
                    ]
                )


def read_errors_csv(path: Path) -> dict:
    """errors.csv as {(split, method, run): {column: array}}."""
    out: dict = {}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            key = (row["split"], row["method"], int(row["run"]))
            block = out.setdefault(key, {c: [] for c in ERROR_COLUMNS[4:]})
            for c in ERROR_COLUMNS[4:]:
                block[c].append(float(row[c]))
    return {k: {c: np.array(v) for c, v in b.items()} for k, b in out.items()}
