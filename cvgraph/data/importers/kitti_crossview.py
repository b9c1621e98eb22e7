"""``kitti-crossview``: the layout of the KITTI cross-view benchmark.

::

    ROOT/raw_data/<date>/calib_cam_to_cam.txt
    ROOT/raw_data/<date>/<drive>/image_02/data/<frame>.png
    ROOT/raw_data/<date>/<drive>/oxts/data/<frame>.txt   (30 values, one line)
    ROOT/raw_data/<date>/<drive>/oxts/timestamps.txt     (optional)
    ROOT/satmap/<date>/<drive>/<frame>.png               (a tile centred on the frame)
    ROOT/train_files.txt, ROOT/test1_files.txt, ROOT/test2_files.txt
        one frame a line: <date>/<drive>/<frame>.png [shift_x shift_y theta]

One drive becomes one dataset: the frames the split files list, in time
order, GPS as lat/lon, velocity from (ve, vn, vu), the IMU from (ax, ay, az)
and (wx, wy, wz) in the body frame (x forward, y left, z up) at the frame
rate, each frame's satellite tile as its aerial image (north up).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ...errors import CvgraphError
from ..tables import velocity_rows
from .writer import Imported, tile_rows

SPLIT_FILES = {
    "train_files.txt": "train",
    "test1_files.txt": "test",
    "test2_files.txt": "test",
}
OXTS_VALUES = 30
# Columns of an OXTS line (the KITTI raw data's dataformat.txt), those we read.
LAT, LON, ALT, ROLL, PITCH, YAW = range(6)
VN, VE, VU = 6, 7, 10
AX, AY, AZ = 11, 12, 13
WX, WY, WZ = 17, 18, 19
FRAME_RATE = 10.0  # Hz, KITTI's synced data


def _split_lists(root: Path) -> dict[str, str]:
    """Frame path → split, from every split file present."""
    found = {name: root / name for name in SPLIT_FILES if (root / name).is_file()}
    if not found:
        raise CvgraphError(
            f"{root}: no train_files.txt / test1_files.txt / test2_files.txt "
            "(not the KITTI cross-view layout?)"
        )
    out: dict[str, str] = {}
    for name, path in found.items():
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            parts = line.split()
            if not parts:
                continue
            frame = parts[0]
            bits = frame.split("/")
            if len(bits) != 3 or not bits[2].endswith(".png"):
                raise CvgraphError(
                    f"{path} line {i}: '{frame}' is not <date>/<drive>/<frame>.png"
                )
            out[frame] = SPLIT_FILES[name]
    return out


def _oxts(path: Path) -> np.ndarray:
    if not path.is_file():
        raise CvgraphError(f"{path}: file not found (each frame needs its OXTS line)")
    text = path.read_text().split()
    if len(text) != OXTS_VALUES:
        raise CvgraphError(
            f"{path}: {len(text)} values, an OXTS line has {OXTS_VALUES}"
        )
    try:
        values = np.array([float(v) for v in text])
    except ValueError:
        raise CvgraphError(f"{path}: not all values are numbers") from None
    if not np.isfinite(values).all():
        raise CvgraphError(f"{path}: non-finite value")
    return values


def _timestamps(drive_dir: Path, frames: list[int]) -> np.ndarray:
    """Seconds since the drive's first timestamp (oxts/timestamps.txt), or
    ``frame / 10 Hz`` where the file is absent."""
    path = drive_dir / "oxts" / "timestamps.txt"
    if not path.is_file():
        return np.array(frames, float) / FRAME_RATE
    lines = path.read_text().splitlines()
    out = []
    for f in frames:
        if f >= len(lines):
            raise CvgraphError(f"{path}: no line for frame {f} ({len(lines)} lines)")
        stamp = lines[f].strip()
        try:
            day, frac = [*stamp.split("."), "0"][:2]
            day_t = datetime.strptime(day, "%Y-%m-%d %H:%M:%S")
            t = day_t.replace(tzinfo=UTC).timestamp()
            out.append(t + float("0." + frac))
        except ValueError:
            raise CvgraphError(
                f"{path} line {f + 1}: '{stamp}' is not a timestamp"
            ) from None
    t = np.array(out)
    return t - t[0]


def _fov(calib: Path) -> float:
    """Horizontal FOV (degrees) of camera 02 from ``P_rect_02`` and ``S_rect_02``."""
    if not calib.is_file():
        raise CvgraphError(f"{calib}: file not found (camera 02's intrinsics)")
    rows = {}
    for line in calib.read_text().splitlines():
        key, _, rest = line.partition(":")
        rows[key.strip()] = rest.split()
    try:
        fx = float(rows["P_rect_02"][0])
        width = float(rows["S_rect_02"][0])
    except (KeyError, IndexError, ValueError):
        raise CvgraphError(f"{calib}: no readable P_rect_02 and S_rect_02") from None
    return math.degrees(2 * math.atan(width / 2 / fx))


def read_kitti_crossview(root, cfg) -> Imported:
    """Parse one drive of the layout at ``root`` (``cfg.drive`` picks it when
    the split files list several)."""
    root = Path(root)
    if not root.is_dir():
        raise CvgraphError(f"{root}: not a folder")
    splits = _split_lists(root)
    drives = sorted({"/".join(f.split("/")[:2]) for f in splits})
    if cfg.drive is None and len(drives) > 1:
        names = ", ".join(d.split("/")[1] for d in drives)
        raise CvgraphError(
            f"{root}: the split files list {len(drives)} drives ({names}); choose "
            "one with --set importer.drive=NAME"
        )
    chosen = drives[0] if cfg.drive is None else None
    for d in drives:
        if cfg.drive in (d, d.split("/")[1]):
            chosen = d
    if chosen is None:
        raise CvgraphError(f"{root}: drive '{cfg.drive}' is not in the split files")
    date, drive = chosen.split("/")
    drive_dir = root / "raw_data" / date / drive
    names = sorted(f for f in splits if f.startswith(chosen + "/"))
    frames = []
    for f in names:
        stem = f.split("/")[2].removesuffix(".png")
        if not stem.isdigit():
            raise CvgraphError(f"{root}: frame '{f}' is not numbered")
        frames.append(int(stem))
    order = np.argsort(frames)
    names, frames = [names[i] for i in order], [frames[i] for i in order]
    oxts = np.stack(
        [_oxts(drive_dir / "oxts" / "data" / f"{f:010d}.txt") for f in frames]
    )
    ground = [drive_dir / "image_02" / "data" / f"{f:010d}.png" for f in frames]
    aerial = [root / "satmap" / date / drive / f"{f:010d}.png" for f in frames]
    for path in (*ground, *aerial):
        if not path.is_file():
            raise CvgraphError(f"{path}: file not found")
    t = _timestamps(drive_dir, frames)
    if (np.diff(t) <= 0).any():
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise CvgraphError(
            f"{drive_dir / 'oxts' / 'timestamps.txt'}: frame {frames[i + 1]} is not "
            f"after frame {frames[i]}"
        )
    split = np.array([splits[f] for f in names])
    notes = {"drive": chosen, "frames": [frames[0], frames[-1]]}
    if not (split == "test").any():
        n_test = round(len(split) * cfg.test_share)
        split[len(split) - n_test :] = "test"
        notes["split"] = f"no test frames listed: the last {n_test} frames are test"
    n = len(frames)
    ids = np.arange(n)
    poses = {
        "id": ids,
        "t": t,
        "lat": oxts[:, LAT],
        "lon": oxts[:, LON],
        "z": np.full(n, cfg.camera_height),
        "yaw": oxts[:, YAW],  # OXTS heading: 0 east, counter-clockwise
        "split": split,
        "aerial_id": ids,
    }
    tiles = tile_rows({"lat": oxts[:, LAT], "lon": oxts[:, LON]}, "satmap")
    fov = _fov(root / "raw_data" / date / "calib_cam_to_cam.txt")
    velocity = velocity_rows(t, oxts[:, [VE, VN, VU]])  # east, north, up
    imu = (t, oxts[:, [AX, AY, AZ]], oxts[:, [WX, WY, WZ]])
    sources = {
        "id": ids,
        "frame": np.array(frames),
        "ground": np.array([str(p.relative_to(root)) for p in ground]),
        "aerial": np.array([str(p.relative_to(root)) for p in aerial]),
    }
    return Imported(
        name=drive,
        layout="kitti-crossview",
        root=root,
        poses=poses,
        aerial=tiles,
        ground_src=ground,
        aerial_src=aerial,
        ground_variant=f"fov{round(fov)}",
        ground_spec={"fov_deg": round(fov, 2), "camera_height_m": cfg.camera_height},
        aerial_variant="satmap",
        aerial_spec={
            "pitch_deg": -90.0,
            "note": "satellite tile centred on the frame, north up",
        },
        drive=True,
        velocity=velocity,
        imu=imu,
        notes={**notes, "imu": "OXTS at the frame rate (10 Hz), body frame"},
        tables={"sources.csv": sources},
    )
