"""Writing an imported layout: images resized to one size per variant and
re-encoded as PNG, the tables, the manifest and the checksums, all into a
temporary folder that is validated by the loader and only then renamed."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ...errors import CvgraphError
from ...io import atomic_dir, write_json
from ..dataset import load_dataset
from ..geo import latlon_to_local
from ..manifest import FORMAT_VERSION
from ..registry import imports_root
from ..tables import aerial_rows, imu_rows, write_table
from ..verify import record_checksums

logger = logging.getLogger("cvgraph")
# Degrees to 1e-9 (0.1 mm): the tables' default 6 decimals would be 0.1 m.
LATLON_FORMAT = "%.9f"


@dataclass(eq=False)
class Imported:
    """A layout read into the format's tables, images still at their source.

    ``poses`` and ``aerial`` are the columns of poses.csv and aerial.csv
    (positions as ``lat, lon`` or ``x, y``); ``ground_src[i]`` is pose i's
    image, ``aerial_src[j]`` aerial row j's. ``drive`` says whether poses.csv
    is a time-ordered drive (False: pairs only, for training and recall)."""

    name: str
    layout: str
    root: Path
    poses: dict
    aerial: dict
    ground_src: list[Path]
    aerial_src: list[Path]
    ground_variant: str
    ground_spec: dict
    aerial_variant: str
    aerial_spec: dict
    drive: bool
    velocity: dict | None = None
    imu: tuple | None = None  # (t, acc (n, 3), gyro (n, 3))
    notes: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)  # further CSVs: name -> columns


def tile_rows(position: dict, variant: str) -> dict[str, np.ndarray]:
    """aerial.csv's columns for north-up top-down tiles (satellite or map
    tiles: pitch −90°, no altitude) at ``position`` ({x, y} or {lat, lon})."""
    n = len(next(iter(position.values())))
    return aerial_rows(np.arange(n), position, 0.0, np.pi / 2, -90.0, 0.0, variant)


def out_path(name: str) -> Path:
    """``--out``: a bare name goes under ``imports_root()``; a path stays a path."""
    p = Path(name).expanduser()
    return p if ("/" in name or p.is_absolute()) else imports_root() / name


def write_imported(imp: Imported, out: Path, cfg, progress: bool = True) -> Path:
    """Write ``imp`` as the dataset folder ``out`` (which must not exist)."""
    out = Path(out)
    if out.exists():
        raise CvgraphError(f"{out}: exists already; remove it or choose another --out")
    ground_size = (cfg.ground_width, cfg.ground_height_px)
    aerial_size = (cfg.aerial_px, cfg.aerial_px)
    with atomic_dir(out) as tmp:
        g_wh = _images(
            imp.ground_src,
            imp.poses["id"],
            tmp / "ground" / imp.ground_variant,
            ground_size,
            progress,
            "ground",
        )
        a_wh = _images(
            imp.aerial_src,
            imp.aerial["id"],
            tmp / "aerial" / imp.aerial_variant,
            aerial_size,
            progress,
            "aerial",
        )
        latlon = "lat" in imp.poses
        fmt = LATLON_FORMAT if latlon else "%.6f"
        write_table(tmp / "poses.csv", imp.poses, fmt)
        write_table(tmp / "aerial.csv", imp.aerial, fmt)
        if imp.velocity is not None:
            write_table(tmp / "velocity.csv", imp.velocity)
        if imp.imu is not None:
            write_table(tmp / "imu.csv", imu_rows(*imp.imu))
        for name, table in imp.tables.items():
            write_table(tmp / name, table)
        split = np.asarray(imp.poses["split"])
        origin = None
        if latlon:  # the loader's own default: UTM metres from the first pose
            lat, lon = imp.poses["lat"], imp.poses["lon"]
            _, origin = latlon_to_local(lat, lon, None, tmp / "poses.csv")
        manifest = {
            "format_version": FORMAT_VERSION,
            "name": out.name,
            "frame": {"units": "m", "axes": "x east, y north, z up", "origin": origin},
            "drive": imp.drive,
            "ground_variants": {
                imp.ground_variant: {
                    **imp.ground_spec,
                    "width": g_wh[0],
                    "height": g_wh[1],
                }
            },
            "aerial_variants": {
                imp.aerial_variant: {
                    **imp.aerial_spec,
                    "width": a_wh[0],
                    "height": a_wh[1],
                }
            },
            "counts": {
                "poses": len(split),
                "train": int((split == "train").sum()),
                "test": int((split == "test").sum()),
                "extra": 0,
            },
            "source": {"layout": imp.layout, "root": str(imp.root), **imp.notes},
        }
        write_json(tmp / "manifest.json", manifest)
        for folder in (
            tmp,
            tmp / "ground" / imp.ground_variant,
            tmp / "aerial" / imp.aerial_variant,
        ):
            record_checksums(folder)
        load_dataset(tmp)  # every check the loader makes, before it is published
    return out


def _images(sources, ids, folder: Path, size, progress: bool, kind: str):
    """Re-encode ``sources`` as ``folder/<id>.png``, all at one size: ``size``
    (width, height; None keeps the first image's, a None height its aspect).
    Returns (width, height)."""
    folder.mkdir(parents=True)
    target = None
    bar = tqdm(sources, desc=f"import {kind}", unit="img", disable=not progress or None)
    for src, i in zip(bar, ids, strict=True):
        img = cv2.imread(str(src), cv2.IMREAD_COLOR)
        if img is None:
            raise CvgraphError(f"{src}: cannot read image")
        if target is None:
            h, w = img.shape[:2]
            width = size[0] or w
            height = size[1] or max(1, round(width * h / w))
            target = (int(width), int(height))
        if img.shape[1::-1] != target:
            img = cv2.resize(img, target, interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(folder / f"{int(i):06d}.png"), img)
    if target is None:
        raise CvgraphError(f"{folder}: no {kind} images to import")
    return target
