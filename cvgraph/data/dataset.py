"""The dataset format on disk (docs/dataset-format.md) and its loader.

A dataset is one directory: ``manifest.json``, ``poses.csv`` (the drive),
optionally ``extra_poses.csv`` (training-only poses elsewhere), ``aerial.csv``,
optionally ``velocity.csv`` and ``imu.csv``, and PNG images under
``ground/<variant>/<id>.png`` and ``aerial/<variant>/<id>.png``. Loading checks
everything a later stage relies on and fails with one line naming file, line
and field.
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CvgraphError
from ..io import thread_map
from .manifest import read_manifest
from .tables import read_table

SPLITS = ("train", "test")
POSE_COLUMNS = {
    "id": int,
    "t": float,
    "z": float,
    "yaw": float,
    "split": str,
    "aerial_id": int,
}
AERIAL_COLUMNS = {
    "id": int,
    "z": float,
    "yaw": float,
    "pitch": float,
    "altitude": float,
    "variant": str,
}
POSITION = {"x": float, "y": float, "lat": float, "lon": float}
VELOCITY_COLUMNS = {"t": float, "vx": float, "vy": float, "vz": float}
IMU_COLUMNS = {
    "t": float,
    "ax": float,
    "ay": float,
    "az": float,
    "gx": float,
    "gy": float,
    "gz": float,
}


@dataclass(frozen=True, eq=False)
class Imu:
    """Raw IMU in the body frame (x forward, y left, z up): m/s² and rad/s."""

    t: np.ndarray
    acc: np.ndarray
    gyro: np.ndarray


@dataclass(frozen=True, eq=False)
class Drive:
    """Ground poses of one drive or split, in time order.

    ``xy`` is ground truth in the local metric frame, ``aerial_id`` the id of
    each pose's paired aerial image, ``velocity`` the world-frame velocity at
    each pose (m/s) when the dataset has one.
    """

    name: str
    root: Path
    ids: np.ndarray
    t: np.ndarray
    xy: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    split: np.ndarray
    aerial_id: np.ndarray
    velocity: np.ndarray | None = None
    imu: Imu | None = None
    ground_variants: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.t)

    def subset(self, mask: np.ndarray, name: str) -> Drive:
        """The poses where ``mask`` holds (the IMU stays whole)."""
        take = np.asarray(mask)
        vel = None if self.velocity is None else self.velocity[take]
        return Drive(
            name,
            self.root,
            self.ids[take],
            self.t[take],
            self.xy[take],
            self.z[take],
            self.yaw[take],
            self.split[take],
            self.aerial_id[take],
            vel,
            self.imu,
            self.ground_variants,
        )

    def image_path(self, variant: str, i: int) -> Path:
        """The ground image of pose ``i`` in ``variant``."""
        if variant not in self.ground_variants:
            known = ", ".join(self.ground_variants) or "none"
            raise CvgraphError(f"{self.root}: no ground variant '{variant}' ({known})")
        return self.root / "ground" / variant / f"{int(self.ids[i]):06d}.png"

    def displacements(self) -> np.ndarray:
        """True world-frame displacement between consecutive poses ``(T-1, 2)``."""
        return np.diff(self.xy, axis=0)


@dataclass(frozen=True, eq=False)
class AerialImages:
    """The aerial images of one variant: geotags and capture metadata."""

    variant: str
    root: Path
    ids: np.ndarray
    xy: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    altitude: np.ndarray
    _index: dict[int, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._index.update({int(a): i for i, a in enumerate(self.ids)})

    def __len__(self) -> int:
        return len(self.ids)

    def positions(self, ids: np.ndarray) -> np.ndarray:
        """Row of each aerial id."""
        try:
            return np.array([self._index[int(a)] for a in ids], dtype=np.intp)
        except KeyError as exc:
            raise CvgraphError(
                f"{self.root}: aerial id {exc.args[0]} not in variant {self.variant}"
            ) from None

    def image_path(self, i: int) -> Path:
        return self.root / "aerial" / self.variant / f"{int(self.ids[i]):06d}.png"


@dataclass(frozen=True, eq=False)
class Dataset:
    """A loaded dataset directory."""

    root: Path
    manifest: dict
    drive: Drive
    extra: Drive | None
    aerial_table: dict[str, np.ndarray]
    origin: dict | None

    @property
    def name(self) -> str:
        return str(self.manifest.get("name", self.root.name))

    @property
    def ground_variants(self) -> dict:
        return self.manifest.get("ground_variants", {})

    @property
    def aerial_variants(self) -> dict:
        return self.manifest.get("aerial_variants", {})

    def split(self, name: str) -> Drive:
        """``complete`` (the whole drive), ``train``, ``test`` or ``extra``."""
        if name == "complete":
            return self.drive
        if name in SPLITS:
            return self.drive.subset(self.drive.split == name, name)
        if name == "extra":
            if self.extra is None:
                raise CvgraphError(f"{self.root}: no extra_poses.csv in this dataset")
            return self.extra
        raise CvgraphError(f"split '{name}': expected complete, train, test or extra")

    def aerial(self, variant: str) -> AerialImages:
        """The aerial images of ``variant``."""
        if variant not in self.aerial_variants:
            known = ", ".join(self.aerial_variants) or "none"
            raise CvgraphError(f"{self.root}: no aerial variant '{variant}' ({known})")
        rows = self.aerial_table["variant"] == variant
        a = {k: v[rows] for k, v in self.aerial_table.items()}
        return AerialImages(
            variant,
            self.root,
            a["id"],
            a["xy"],
            a["z"],
            a["yaw"],
            a["pitch"],
            a["altitude"],
        )


def _positions(
    path: Path, table: dict, origin: dict | None
) -> tuple[np.ndarray, dict | None]:
    if "x" in table and "y" in table:
        if "lat" in table or "lon" in table:
            raise CvgraphError(f"{path}: give either x, y or lat, lon, not both")
        return np.c_[table["x"], table["y"]], origin
    if "lat" in table and "lon" in table:
        from .geo import latlon_to_local

        return latlon_to_local(table["lat"], table["lon"], origin, path)
    raise CvgraphError(f"{path}: missing column(s) x, y (or lat, lon)")


def check_times(path: Path, t: np.ndarray) -> None:
    """Timestamps strictly increasing, or one line naming the first that is not."""
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i = int(bad[0])
        what = "duplicated" if step[i] == 0 else "goes back in time"
        raise CvgraphError(
            f"{path} line {i + 3}, column 't': timestamp {t[i + 1]} {what} "
            f"(line {i + 2} has {t[i]})"
        )


def _check_unique(path: Path, values: np.ndarray, what: str) -> None:
    uniq, counts = np.unique(values, return_counts=True)
    if (counts > 1).any():
        raise CvgraphError(f"{path}: {what} {uniq[counts > 1][0]} appears twice")


def _read_poses(root: Path, name: str, origin, manifest) -> tuple[Drive, dict | None]:
    path = root / name
    table = read_table(path, POSE_COLUMNS, POSITION)
    xy, origin = _positions(path, table, origin)
    check_times(path, table["t"])
    _check_unique(path, table["id"], "pose id")
    allowed = SPLITS if name == "poses.csv" else ("extra",)
    bad = ~np.isin(table["split"], allowed)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise CvgraphError(
            f"{path} line {i + 2}, column 'split': '{table['split'][i]}' is not "
            f"{' or '.join(allowed)}"
        )
    seq = Drive(
        name.removesuffix(".csv"),
        root,
        table["id"],
        table["t"],
        xy,
        table["z"],
        table["yaw"],
        table["split"],
        table["aerial_id"],
        ground_variants=tuple(manifest.get("ground_variants", {})),
    )
    return seq, origin


def png_size(head: bytes) -> tuple[int, int] | None:
    """(width, height) from the first 24 bytes of a PNG, or None if not a PNG."""
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", head[16:24])
    return width, height


def _png_size(path: Path) -> tuple[int, int]:
    try:
        with path.open("rb") as fh:
            head = fh.read(24)
    except OSError:
        raise CvgraphError(f"{path}: image file not found") from None
    size = png_size(head)
    if size is None:
        raise CvgraphError(f"{path}: not a readable PNG")
    return size


def check_images(paths: list[Path], width: int, height: int) -> None:
    """Every PNG exists, is a PNG, and is ``width`` × ``height``."""
    for path, size in zip(paths, thread_map(_png_size, paths), strict=True):
        if size != (width, height):
            raise CvgraphError(
                f"{path}: image is {size[0]}×{size[1]}, manifest says {width}×{height}"
            )


def load_dataset(path: str | Path, check_image_files: bool = True) -> Dataset:
    """Load and validate the dataset directory ``path``."""
    root = Path(path)
    manifest = read_manifest(root)
    origin = manifest.get("frame", {}).get("origin")
    drive, origin = _read_poses(root, "poses.csv", origin, manifest)
    extra = None
    if (root / "extra_poses.csv").exists():
        extra, origin = _read_poses(root, "extra_poses.csv", origin, manifest)
        _check_unique(root / "extra_poses.csv", np.r_[drive.ids, extra.ids], "pose id")

    apath = root / "aerial.csv"
    variants = manifest.get("aerial_variants", {})
    aerial = read_table(apath, AERIAL_COLUMNS, POSITION, allow_empty=not variants)
    aerial["xy"], origin = _positions(apath, aerial, origin)
    for key in ("x", "y", "lat", "lon"):
        aerial.pop(key, None)
    unknown = sorted(set(aerial["variant"]) - set(variants))
    if unknown:
        raise CvgraphError(f"{apath}: variant '{unknown[0]}' is not in manifest.json")
    for variant in variants:
        ids = aerial["id"][aerial["variant"] == variant]
        _check_unique(apath, ids, f"aerial id (variant {variant})")
        for seq in (drive, extra):
            if seq is None:
                continue
            missing = ~np.isin(seq.aerial_id, ids)
            if missing.any():
                i = int(np.flatnonzero(missing)[0])
                raise CvgraphError(
                    f"{root / (seq.name + '.csv')} line {i + 2}, column 'aerial_id': "
                    f"{seq.aerial_id[i]} is not in aerial.csv for variant {variant}"
                )

    if (root / "velocity.csv").exists():
        vpath = root / "velocity.csv"
        vel = read_table(vpath, VELOCITY_COLUMNS)
        if len(vel["t"]) != len(drive) or not np.allclose(vel["t"], drive.t, atol=1e-6):
            raise CvgraphError(
                f"{vpath}: rows must match poses.csv one to one (same t)"
            )
        drive = dataclasses.replace(drive, velocity=np.c_[vel["vx"], vel["vy"]])
    if (root / "imu.csv").exists():
        ipath = root / "imu.csv"
        imu = read_table(ipath, IMU_COLUMNS)
        check_times(ipath, imu["t"])
        drive = dataclasses.replace(
            drive,
            imu=Imu(
                imu["t"],
                np.c_[imu["ax"], imu["ay"], imu["az"]],
                np.c_[imu["gx"], imu["gy"], imu["gz"]],
            ),
        )

    dataset = Dataset(root, manifest, drive, extra, aerial, origin)
    if check_image_files:
        _check_all_images(dataset)
    return dataset


def _check_all_images(ds: Dataset) -> None:
    seqs = [s for s in (ds.drive, ds.extra) if s is not None]
    for variant, meta in ds.ground_variants.items():
        paths = [s.image_path(variant, i) for s in seqs for i in range(len(s))]
        check_images(paths, int(meta["width"]), int(meta["height"]))
    for variant, meta in ds.aerial_variants.items():
        a = ds.aerial(variant)
        check_images(
            [a.image_path(i) for i in range(len(a))],
            int(meta["width"]),
            int(meta["height"]),
        )


def read_image(path: Path) -> np.ndarray:
    """An image as an RGB uint8 array, or a CvgraphError naming the file."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise CvgraphError(f"{path}: cannot read image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_images(paths: list[Path]) -> np.ndarray:
    """Images of one size as ``(N, H, W, 3)`` RGB uint8, in the order of
    ``paths``, decoded on every core."""
    return np.stack(thread_map(read_image, paths))
