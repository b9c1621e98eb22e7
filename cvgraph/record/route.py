"""A route to record: ``t, x, y`` and optionally ``yaw, split`` (CSV)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.dataset import SPLITS, check_times
from ..data.tables import read_table
from ..errors import CvgraphError


@dataclass(frozen=True, eq=False)
class Route:
    """Poses in time order in our frame (metres east / north of PlayerStart),
    the heading (rad, counter-clockwise from east), the split of each pose, and
    the SHA-256 of the file they came from."""

    path: Path
    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    split: np.ndarray
    sha256: str

    def __len__(self) -> int:
        return len(self.t)


def heading_along(xy: np.ndarray) -> np.ndarray:
    """The heading that follows the route: the direction of travel at each
    pose (central differences); where the vehicle stands, the last heading."""
    d = np.gradient(xy, axis=0)
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-9
    if not moving.any():
        return np.zeros(len(xy))
    yaw = np.arctan2(d[:, 1], d[:, 0])
    first = int(np.argmax(moving))
    keep = np.maximum.accumulate(np.where(moving, np.arange(len(xy)), first))
    return yaw[keep]


def last_share_is_test(n: int, share: float) -> np.ndarray:
    """``train`` for the first poses, ``test`` for the last ``share`` of them."""
    n_test = round(n * share)
    return np.array(["train"] * (n - n_test) + ["test"] * n_test)


def read_route(path: str | Path, test_share: float = 1 / 3) -> Route:
    """Read and check ``path`` (one-line errors naming file, line and column)."""
    path = Path(path)
    table = read_table(
        path, {"t": float, "x": float, "y": float}, {"yaw": float, "split": str}
    )
    t, n = table["t"], len(table["t"])
    if n < 2:
        raise CvgraphError(f"{path}: a route needs at least 2 poses, found {n}")
    check_times(path, t)
    xy = np.c_[table["x"], table["y"]]
    yaw = table["yaw"] if "yaw" in table else heading_along(xy)
    if "split" in table:
        split = table["split"]
        bad = ~np.isin(split, SPLITS)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise CvgraphError(
                f"{path} line {i + 2}, column 'split': '{split[i]}' is not "
                "train or test"
            )
    else:
        if not 0 <= test_share < 1:
            raise CvgraphError(f"record.test_share: {test_share} is not in [0, 1)")
        split = last_share_is_test(n, test_share)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return Route(path, t, xy, np.asarray(yaw, dtype=float), split, digest)
