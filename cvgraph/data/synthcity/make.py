"""Generate synthcity into the dataset format, only the variants asked for.

The city, the drives and the IMU are made once per configuration (its hash
names the directory); each image variant is rendered when first asked for and
added in place. Every write goes to a temporary name and is renamed, under a
lock, so a directory is never seen half-written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ...errors import CvgraphError
from ...io import (
    atomic_dir,
    atomic_file,
    file_lock,
    lock_beside,
    remove_leftovers,
    thread_map,
    write_json,
)
from ..manifest import FORMAT_VERSION
from ..tables import (
    aerial_rows,
    imu_rows,
    pose_rows,
    read_table,
    velocity_rows,
    write_table,
)
from ..verify import record_checksums
from .city import build_city
from .drive import make_drive
from .motion import IMU_NOTE, kinematics
from .render import AerialCamera, GroundCamera, prefiltered
from .streets import street_layout

logger = logging.getLogger("cvgraph")
GENERATOR = "cvgraph synthcity 4"


def ground_variant(fov: int) -> str:
    """Ground variant name: ``fov120`` or ``pano``."""
    return "pano" if fov >= 360 else f"fov{int(fov)}"


def aerial_variant(altitude: float, pitch: float) -> str:
    """Aerial variant name, e.g. ``alt50_pitch-50``."""
    return f"alt{round(altitude)}_pitch{round(pitch)}"


# Settings added after generator 4 that leave a city as it was when off: the
# city's identity (its folder's hash, its manifest's config, and so the
# networks' dataset keys) holds them only when on, so the cities and the
# shipped network made before them keep their keys.
_NAMED_WHEN_SET = {"rim_plots": False}


def identity(cfg) -> dict:
    """``cfg`` as a dict, less the later settings that are off."""
    fields = dataclasses.asdict(cfg)
    for key, off in _NAMED_WHEN_SET.items():
        if fields.get(key) == off:
            del fields[key]
    return fields


def config_hash(cfg) -> str:
    blob = json.dumps(identity(cfg), sort_keys=True).encode()
    return hashlib.sha256(blob + GENERATOR.encode()).hexdigest()[:12]


def plan(cfg):
    """The street layout and the drives of ``cfg``, without any map or image,
    and the random streams of the later stages: each stage draws from its own
    stream of the seed, so this part alone says whether a seed yields a drive."""
    seeds = np.random.SeedSequence(cfg.seed).spawn(4)
    streams = [np.random.default_rng(s) for s in seeds]
    layout = street_layout(cfg.style, cfg.size_m, streams[0])
    return layout, make_drive(layout.graph, cfg, streams[1]), streams[2:]


def world(cfg):
    """City, drive, geotags: the same for every variant of one configuration."""
    layout, drive, (city_rng, rng) = plan(cfg)
    city = build_city(
        layout, cfg.size_m, city_rng, cfg.roof_matches_facade, cfg.rim_plots
    )
    poses_xy = np.vstack([drive.route.xy, drive.extra.xy])
    geotags = poses_xy + rng.normal(0, cfg.pairing_sigma, poses_xy.shape)
    return city, drive, geotags, rng


def _write_base(cfg, target: Path) -> None:
    city, drive, geotags, rng = world(cfg)
    with atomic_dir(target) as tmp:
        route, extra = drive.route, drive.extra
        n = len(route.t)
        vel, (t_imu, acc, gyro) = kinematics(route.t, route.xy, cfg.imu_rate, rng)
        ids = np.arange(n)
        write_table(
            tmp / "poses.csv",
            pose_rows(
                ids, route.t, route.xy, cfg.camera_height, route.yaw, drive.split, ids
            ),
        )
        m = len(extra.t)
        if m:
            ids = n + np.arange(m)
            rows = pose_rows(
                ids, extra.t, extra.xy, cfg.camera_height, extra.yaw, "extra", ids
            )
            write_table(tmp / "extra_poses.csv", rows)
        write_table(tmp / "velocity.csv", velocity_rows(route.t, vel))
        write_table(tmp / "imu.csv", imu_rows(t_imu, acc, gyro))
        write_table(
            tmp / "aerial.csv",
            {
                k: np.zeros(0)
                for k in ("id", "x", "y", "z", "yaw", "pitch", "altitude", "variant")
            },
        )
        np.savez_compressed(
            tmp / "geotags.npz", xy=geotags, yaw=np.r_[route.yaw, extra.yaw]
        )
        # Top-down map, north up: row 0 is the city's northern edge.
        cv2.imwrite(str(tmp / "map.png"), city.colour[::-1, :, ::-1])
        manifest = {
            "format_version": FORMAT_VERSION,
            "name": "synthcity",
            "frame": {"units": "m", "axes": "x east, y north, z up", "origin": None},
            "ground_variants": {},
            "aerial_variants": {},
            "counts": {
                "poses": n,
                "train": int((drive.split == "train").sum()),
                "test": int((drive.split == "test").sum()),
                "extra": m,
            },
            "area_m": [cfg.size_m, cfg.size_m],
            "map": {
                "file": "map.png",
                "metres_per_px": 1.0,
                "x0": 0.0,
                "y_top": float(city.size),
            },
            "imu": IMU_NOTE,
            "source": {
                "generator": GENERATOR,
                "config": identity(cfg),
                "seed": cfg.seed,
            },
        }
        write_json(tmp / "manifest.json", manifest)
        record_checksums(tmp)


def _render_variant(cfg, target: Path, kind: str, name: str, spec: dict) -> None:
    city, drive, geotags, _ = world(cfg)
    xy = np.vstack([drive.route.xy, drive.extra.xy])
    yaw = np.r_[drive.route.yaw, drive.extra.yaw]
    ids = np.arange(len(xy))
    folder = target / kind / name
    with atomic_dir(folder) as tmp:
        bar = tqdm(
            total=len(xy),
            desc=f"synthcity {kind} {name}",
            unit="img",
            disable=None,
            leave=False,
        )

        def save(i: int, img: np.ndarray) -> None:
            img = exposed(img, cfg.capture_exposure, [cfg.seed, kind == "aerial", i])
            cv2.imwrite(str(tmp / f"{i:06d}.png"), img[..., ::-1])

        if kind == "ground":
            cam = GroundCamera(
                spec["fov_deg"], spec["width"], spec["height"], cfg.camera_height
            )

            def render_chunk(rows: np.ndarray) -> int:
                images = cam.render(city, xy[rows], yaw[rows])
                for i, img in zip(rows, images, strict=True):
                    save(i, img)
                return len(rows)

        else:
            cam = AerialCamera(
                spec["altitude_m"], spec["pitch_deg"], spec["fov_deg"], spec["width"]
            )
            ground = prefiltered(city.colour, cam.metres_per_px)

            def render_chunk(rows: np.ndarray) -> int:
                for i in rows:
                    save(i, cam.render(city, ground, geotags[i], yaw[i]))
                return len(rows)

        # Every image depends on its pose alone, so threads change only the
        # order of the writes (the ray marcher and numpy's large operations
        # release the GIL).
        chunks = [ids[s : s + 64] for s in range(0, len(ids), 64)]
        thread_map(lambda rows: bar.update(render_chunk(rows)), chunks)
        bar.close()
        record_checksums(tmp)


def exposed(img: np.ndarray, amount: float, key: list) -> np.ndarray:
    """``img`` as another camera at another hour took it: an exposure gain of
    1 ± ``amount`` and a white balance of 1 ± ``amount``/3 per channel, drawn
    from ``key`` alone (so every capture keeps its own, run after run)."""
    if amount <= 0:
        return img
    rng = np.random.default_rng([int(k) for k in key])
    gain = rng.uniform(1 - amount, 1 + amount) * rng.uniform(
        1 - amount / 3, 1 + amount / 3, 3
    )
    return np.clip(img * gain.astype(np.float32), 0, 255).astype(np.uint8)


def ensure_synthcity(
    cfg, fovs: list[int], aerials: list[tuple[float, float]], data_root: Path
) -> Path:
    """The synthcity directory for ``cfg`` holding at least these variants."""
    for fov in fovs:
        if not (30 <= fov <= 170 or fov == 360):
            raise CvgraphError(f"dataset.fov: {fov}° (a pinhole of 30–170°, or 360)")
    for alt, pitch in aerials:
        if not (5 <= alt <= 500) or not (-90 <= pitch <= -30):
            raise CvgraphError(
                f"dataset: altitude {alt} m / pitch {pitch}° outside 5–500 m, −90…−30°"
            )
    target = data_root / "synthcity" / config_hash(cfg)
    with file_lock(lock_beside(target)):
        _remove_leftovers(target)
        if not (target / "manifest.json").exists():
            logger.warning("synthcity: generating the city in %s (first use)", target)
            _write_base(cfg, target)
        manifest = json.loads((target / "manifest.json").read_text())
        for fov in fovs:
            name = ground_variant(fov)
            if name in manifest["ground_variants"]:
                continue
            width = cfg.ground_width_px * (4 if fov >= 360 else 1)
            spec = {
                "fov_deg": fov,
                "width": width,
                "height": cfg.ground_height_px,
                "camera_height_m": cfg.camera_height,
            }
            _render_variant(cfg, target, "ground", name, spec)
            manifest["ground_variants"][name] = spec
            write_json(target / "manifest.json", manifest)
        for alt, pitch in aerials:
            name = aerial_variant(alt, pitch)
            if name in manifest["aerial_variants"]:
                continue
            spec = {
                "altitude_m": alt,
                "pitch_deg": pitch,
                "fov_deg": cfg.aerial_fov,
                "width": cfg.aerial_px,
                "height": cfg.aerial_px,
            }
            _render_variant(cfg, target, "aerial", name, spec)
            _append_aerial_rows(target, name, spec)
            record_checksums(target)  # aerial.csv has grown
            manifest["aerial_variants"][name] = spec
            manifest["counts"][f"aerial_{name}"] = (
                manifest["counts"]["poses"] + manifest["counts"]["extra"]
            )
            write_json(target / "manifest.json", manifest)
    return target


def _remove_leftovers(target: Path) -> None:
    """Temporaries of a run that was killed (we hold the lock: none is live).
    The parent holds every city, each under its own lock, so only this
    city's are ours to remove there."""
    remove_leftovers(target.parent, of=target.name)
    for folder in (target, target / "ground", target / "aerial"):
        remove_leftovers(folder)


def _append_aerial_rows(target: Path, name: str, spec: dict) -> None:
    geo = np.load(target / "geotags.npz")
    n = len(geo["xy"])
    path = target / "aerial.csv"
    cols = {
        "id": int,
        "x": float,
        "y": float,
        "z": float,
        "yaw": float,
        "pitch": float,
        "altitude": float,
        "variant": str,
    }
    old = read_table(path, cols, allow_empty=True)
    alt = float(spec["altitude_m"])
    xy = {"x": geo["xy"][:, 0], "y": geo["xy"][:, 1]}
    new = aerial_rows(np.arange(n), xy, alt, geo["yaw"], spec["pitch_deg"], alt, name)
    table = {k: np.concatenate([old[k], new[k]]) for k in cols}  # widens strings
    with atomic_file(path) as tmp:
        write_table(tmp, table)
