"""Ground/aerial image pairs of a split, in memory, for training and embedding."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..data.dataset import Dataset, Drive, read_images


@dataclass(frozen=True, eq=False)
class Pairs:
    """``ground (N, H, W, 3)`` and ``aerial (N, h, w, 3)`` uint8, the aerial
    geotags ``xy (N, 2)``, the pose positions ``pose_xy (N, 2)`` and, where
    known, the aerial cameras' headings ``yaw (N,)`` in radians."""

    ground: np.ndarray
    aerial: np.ndarray
    xy: np.ndarray
    pose_xy: np.ndarray
    yaw: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ground)

    def take(self, idx: np.ndarray) -> Pairs:
        return Pairs(
            self.ground[idx],
            self.aerial[idx],
            self.xy[idx],
            self.pose_xy[idx],
            None if self.yaw is None else self.yaw[idx],
        )


def read_ground(seq: Drive, variant: str, rows: np.ndarray | None = None) -> np.ndarray:
    rows = np.arange(len(seq)) if rows is None else rows
    return read_images([seq.image_path(variant, i) for i in rows])


def read_aerial(
    ds: Dataset, variant: str, rows: np.ndarray | None = None
) -> np.ndarray:
    aerial = ds.aerial(variant)
    rows = np.arange(len(aerial)) if rows is None else rows
    return read_images([aerial.image_path(i) for i in rows])


def load_pairs(ds: Dataset, seq: Drive, ground: str, aerial: str) -> Pairs:
    """Every pose of ``seq`` with its paired aerial image."""
    amap = ds.aerial(aerial)
    rows = amap.positions(seq.aerial_id)
    return Pairs(
        read_ground(seq, ground),
        read_aerial(ds, aerial, rows),
        amap.xy[rows],
        seq.xy,
        amap.yaw[rows],
    )


def shifted(pairs: Pairs, offset: np.ndarray) -> Pairs:
    """``pairs`` with its geotags and poses moved by ``offset (2,)`` metres."""
    return replace(pairs, xy=pairs.xy + offset, pose_xy=pairs.pose_xy + offset)


def concat_pairs(parts: list[Pairs]) -> Pairs:
    """One ``Pairs`` of all of ``parts``, in order."""
    yaws = [p.yaw for p in parts]
    return Pairs(
        *(
            np.concatenate([getattr(p, f) for p in parts])
            for f in ("ground", "aerial", "xy", "pose_xy")
        ),
        None if any(y is None for y in yaws) else np.concatenate(yaws),
    )


def training_pairs(ds: Dataset, ground: str, aerial: str) -> Pairs:
    """The train split of the drive plus the extra training-only poses."""
    parts = [load_pairs(ds, ds.split("train"), ground, aerial)]
    if ds.extra is not None:
        parts.append(load_pairs(ds, ds.extra, ground, aerial))
    return concat_pairs(parts)
