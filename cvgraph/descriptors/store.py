"""Descriptor sets on disk (float32 npz, no pickle; a large aerial part as a
memory-mappable .npy beside it) and import from other tools.

A set holds ``ground (T, D)`` — one row per pose of the drive, in poses.csv
order, optionally followed by the extra poses — and ``aerial (N, D)``, one row
per aerial image of one variant in aerial.csv order, plus the identity of the
model that made them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CvgraphError
from ..io import atomic_file

GROUND_KEYS = ("ground", "grd_global_descriptor", "grd_descriptors", "query")
AERIAL_KEYS = ("aerial", "sat_global_descriptor", "sat_descriptors", "database")


@dataclass(frozen=True, eq=False)
class Descriptors:
    """Ground and aerial descriptors of one dataset variant, and their origin."""

    ground: np.ndarray
    aerial: np.ndarray
    model: dict = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return self.ground.shape[1]

    def save(self, path: Path) -> Path:
        """Write the set; an aerial part of ``LARGE_AERIAL`` rows or more goes
        to ``<path>.aerial.npy`` beside it (float16 where it came as float16),
        which ``load_descriptors`` opens as a read-only memory map."""
        arrays = {"ground": self.ground.astype(np.float32)}
        if len(self.aerial) >= LARGE_AERIAL:
            dtype = np.float16 if self.aerial.dtype == np.float16 else np.float32
            side = aerial_file(path)
            if not _maps(self.aerial, side):  # else written there already
                with atomic_file(side) as tmp, tmp.open("wb") as fh:
                    np.save(fh, np.asarray(self.aerial, dtype=dtype))
            arrays["aerial_file"] = np.array(side.name)
        else:
            arrays["aerial"] = self.aerial.astype(np.float32)
        # A file object: np.savez would append ".npz" to a temporary's name.
        with atomic_file(path) as tmp, tmp.open("wb") as fh:
            np.savez(fh, **arrays, model=np.array(json.dumps(self.model)))
        return path


# Aerial sets this large are stored apart and memory-mapped, not loaded whole.
LARGE_AERIAL = 200_000


def _maps(arr: np.ndarray, path: Path) -> bool:
    """Whether ``arr`` is (a view of) a read-only memory map of ``path``."""
    base = arr
    while base is not None and not isinstance(base, np.memmap):
        base = base.base
    name = getattr(base, "filename", None)
    return (
        name is not None
        and base.shape == arr.shape
        and base.dtype == arr.dtype
        and path.is_file()
        and Path(name).resolve() == path.resolve()
        and not arr.flags.writeable
    )


def aerial_file(path: Path) -> Path:
    """Where a large set's aerial descriptors live beside ``path``."""
    return path.with_name(path.name + ".aerial.npy")


def load_descriptors(path: Path) -> Descriptors:
    """A set saved by ``Descriptors.save`` (a large aerial part memory-mapped)."""
    with np.load(path, allow_pickle=False) as f:
        model = json.loads(str(f["model"]))
        if "aerial" in f:
            return Descriptors(f["ground"], f["aerial"], model)
        side = path.with_name(str(f["aerial_file"]))
        ground = f["ground"]
    if not side.is_file():
        raise CvgraphError(f"{path}: its aerial descriptors {side} are missing")
    return Descriptors(ground, np.load(side, mmap_mode="r", allow_pickle=False), model)


def _pick(keys: list[str], wanted: tuple[str, ...], path: Path, what: str) -> str:
    for k in wanted:
        if k in keys:
            return k
    raise CvgraphError(
        f"{path}: no {what} descriptors (looked for {', '.join(wanted)}; "
        f"found {', '.join(keys) or 'nothing'})"
    )


def read_external(
    path: Path, aerial_path: Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(ground, aerial)`` arrays from .npz, .npy (+ ``aerial_path``), HDF5 or
    the .mat files of the original CVM-Net code (MATLAB v5 or v7.3)."""
    if not path.is_file():
        raise CvgraphError(f"{path}: file not found")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            if aerial_path is None:
                raise CvgraphError(
                    f"{path}: a .npy holds one array; give --aerial FILE.npy"
                )
            return np.load(path, allow_pickle=False), np.load(
                aerial_path, mmap_mode="r", allow_pickle=False
            )
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                keys = list(f.keys())
                return (
                    f[_pick(keys, GROUND_KEYS, path, "ground")],
                    f[_pick(keys, AERIAL_KEYS, path, "aerial")],
                )
        if suffix in (".h5", ".hdf5", ".mat"):
            if suffix == ".mat":
                import h5py

                if h5py.is_hdf5(path):  # MATLAB v7.3 is HDF5, stored transposed
                    g, a = _read_h5(path)
                    return g.T, a.T
                try:
                    from scipy.io import loadmat

                    m = loadmat(path)
                    keys = [k for k in m if not k.startswith("__")]
                    return (
                        m[_pick(keys, GROUND_KEYS, path, "ground")],
                        m[_pick(keys, AERIAL_KEYS, path, "aerial")],
                    )
                except NotImplementedError as exc:
                    raise CvgraphError(
                        f"{path}: cannot read this .mat ({exc})"
                    ) from None
            return _read_h5(path)
    except (OSError, ValueError) as exc:
        raise CvgraphError(f"{path}: cannot read descriptors ({exc})") from None
    raise CvgraphError(f"{path}: unknown descriptor file type (.npy, .npz, .h5, .mat)")


def _read_h5(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import h5py

    with h5py.File(path, "r") as f:
        keys = list(f.keys())
        return (
            np.asarray(f[_pick(keys, GROUND_KEYS, path, "ground")]),
            np.asarray(f[_pick(keys, AERIAL_KEYS, path, "aerial")]),
        )


def check_against(
    ground: np.ndarray,
    aerial: np.ndarray,
    n_drive: int,
    n_extra: int,
    n_aerial: int,
    path: Path,
) -> tuple[np.ndarray, np.ndarray]:
    """Counts, dimension and finiteness against the dataset; float32 out. A
    ground set with the extra poses too is cut to the drive."""
    for name, arr in (("ground", ground), ("aerial", aerial)):
        if arr.ndim != 2 or arr.shape[1] == 0:
            raise CvgraphError(
                f"{path}: {name} descriptors must be 2-D (N, D ≥ 1), got {arr.shape}"
            )
        if not np.issubdtype(arr.dtype, np.floating):
            raise CvgraphError(
                f"{path}: {name} descriptors are {arr.dtype}, not floats"
            )
        for start in range(0, len(arr), 1 << 16):  # a memory map read once
            bad = ~np.isfinite(arr[start : start + (1 << 16)])
            if bad.any():
                row = start + int(np.argwhere(bad)[0][0])
                raise CvgraphError(f"{path}: {name} descriptor row {row} is not finite")
    if ground.shape[1] != aerial.shape[1]:
        raise CvgraphError(
            f"{path}: ground dimension {ground.shape[1]} != aerial {aerial.shape[1]}"
        )
    if len(ground) not in (n_drive, n_drive + n_extra):
        raise CvgraphError(
            f"{path}: {len(ground)} ground descriptors; the dataset has {n_drive} "
            f"drive poses (or {n_drive + n_extra} with the extra poses)"
        )
    if len(aerial) != n_aerial:
        raise CvgraphError(
            f"{path}: {len(aerial)} aerial descriptors for {n_aerial} aerial images"
        )
    if len(aerial) >= LARGE_AERIAL and aerial.dtype in (np.float16, np.float32):
        return ground[:n_drive].astype(np.float32), aerial  # kept, not copied
    return ground[:n_drive].astype(np.float32), aerial.astype(np.float32)
