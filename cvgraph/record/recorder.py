"""``cvgraph record airsim``: drive AirSim's official client (ComputerVision
mode) through a route and write the project's dataset format.

For each pose the vehicle is set at ground height and the ground camera's
image grabbed, then set at altitude and the aerial camera's (pitched) image
grabbed. Images go to ``<out>.partial/`` one file at a time, each written
atomically, so a killed recording continues where it stopped; the tables,
manifest and checksums are written when the last pose is in, the folder is
validated by the loader (every image decoded), and only then renamed to
``<out>``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..data.dataset import load_dataset, png_size
from ..data.manifest import FORMAT_VERSION
from ..data.synthcity.make import aerial_variant, ground_variant
from ..data.synthcity.motion import IMU_NOTE, kinematics
from ..data.tables import aerial_rows, imu_rows, pose_rows, velocity_rows, write_table
from ..data.verify import record_checksums, verify
from ..errors import CvgraphError
from ..io import atomic_file, remove_leftovers, write_json
from .frames import enu_to_ned, yaw_enu_to_ned
from .route import Route, read_route
from .settings import airsim_settings

logger = logging.getLogger("cvgraph")
GENERATOR = "cvgraph record airsim 1"
STATE = ".recording.json"  # hidden: the checksums and the loader pass it by
CLIENT_VERSION = 1  # what airsim 1.8.1's client reports
INSTALL = (
    "pip install rpc-msgpack && "
    "pip install --no-deps --no-build-isolation airsim==1.8.1"
)
# The settings a partial recording must share with the command that resumes it.
SAME_ON_RESUME = (
    "vehicle",
    "ground_camera",
    "aerial_camera",
    "ground_height",
    "fov",
    "altitude",
    "pitch",
    "aerial_fov",
    "test_share",
    "pairing_sigma",
    "imu_rate",
    "imu_noise",
    "seed",
)


@dataclass(frozen=True)
class Recording:
    """What a recording wrote: the dataset folder, its poses, how many of them
    this command recorded (the rest were there from an interrupted run), and
    the poses per second through the client."""

    path: Path
    poses: int
    recorded: int
    seconds: float
    poses_per_s: float


def partial_dir(out: Path) -> Path:
    """Where a recording into ``out`` keeps its images until it is complete."""
    return out.with_name(out.name + ".partial")


def write_settings(path: str | Path, cfg) -> Path:
    """Write the AirSim settings.json a recording with ``cfg`` expects."""
    return write_json(path, airsim_settings(cfg))


def connect(cfg):
    """The AirSim client, connected and version-checked, or a one-line error
    saying what to install or what to start."""
    try:
        import airsim
        import msgpackrpc
    except ImportError:
        raise CvgraphError(f"the AirSim client is not installed: {INSTALL}") from None
    client = airsim.VehicleClient(cfg.host, cfg.port, timeout_value=cfg.timeout_s)
    try:
        client.ping()
        server = int(client.getServerVersion())
        needed = int(client.getMinRequiredClientVersion())
    except msgpackrpc.error.TransportError:
        raise CvgraphError(
            f"no AirSim server at {cfg.host}:{cfg.port}: start AirSim in "
            "ComputerVision mode with the settings.json of `cvgraph record airsim "
            "--settings-only FILE` (ApiServerPort "
            f"{cfg.port}) and run this again"
        ) from None
    except msgpackrpc.error.RPCError as exc:
        raise CvgraphError(
            f"AirSim at {cfg.host}:{cfg.port} refused the handshake: {exc}"
        ) from None
    if needed > CLIENT_VERSION:
        raise CvgraphError(
            f"AirSim at {cfg.host}:{cfg.port} (server version {server}) needs client "
            f"version {needed}; airsim 1.8.1 is version {CLIENT_VERSION}"
        )
    return client, server


def record_airsim(route_path, out, cfg, progress: bool = True) -> Recording:
    """Record ``route_path`` (CSV ``t,x,y[,yaw,split]``) into the dataset
    folder ``out`` with the ``record`` section ``cfg``."""
    route = read_route(route_path, cfg.test_share)
    out = Path(out)
    if (out / "manifest.json").exists():
        raise CvgraphError(f"{out}: already holds a recording; choose another --out")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CvgraphError(f"{out}: exists and is not an empty folder")
    client, server = connect(cfg)
    import airsim
    import msgpackrpc

    work = partial_dir(out)
    state = _open_partial(work, route, cfg, server)
    session = _Session(client, airsim, cfg, work)
    geotags = route.xy + pairing_offsets(len(route), cfg)
    try:
        session.aim_cameras()
        recorded, seconds = session.run(route, geotags, progress)
    except msgpackrpc.error.RPCError as exc:
        raise CvgraphError(
            f"AirSim at {cfg.host}:{cfg.port} failed during the recording ({exc}); "
            f"what is recorded is kept in {work}: run the same command to continue"
        ) from None
    _finish(work, route, geotags, cfg, state, session.sizes)
    (work / STATE).unlink()
    os.replace(work, out)
    rate = recorded / seconds if seconds > 0 else float("nan")
    return Recording(out, len(route), recorded, seconds, rate)


def _open_partial(work: Path, route: Route, cfg, server: int) -> dict:
    """Create ``work`` or check that it belongs to this route and settings."""
    wanted = {
        "generator": GENERATOR,
        "route": str(route.path),
        "route_sha256": route.sha256,
        "settings": {k: getattr(cfg, k) for k in SAME_ON_RESUME},
        "server_version": server,
    }
    path = work / STATE
    if path.is_file():
        have = json.loads(path.read_text())
        for key in ("route_sha256", "settings"):
            if have.get(key) != wanted[key]:
                raise CvgraphError(
                    f"{work}: an interrupted recording with another "
                    f"{key.split('_')[0]} ({have.get(key)}); remove that folder or "
                    "record with its settings"
                )
        for folder in work.rglob("*"):
            if folder.is_dir():
                remove_leftovers(folder)
        return have
    if work.exists():
        shutil.rmtree(work)  # a folder without its state file holds nothing trusted
    work.mkdir(parents=True)
    write_json(path, wanted)
    return wanted


class _Session:
    """The client calls of one recording and the image files they produce."""

    def __init__(self, client, airsim, cfg, work: Path):
        self.client, self.airsim, self.cfg = client, airsim, cfg
        self.folders = {
            "ground": work / "ground" / ground_variant(cfg.fov),
            "aerial": work / "aerial" / aerial_variant(cfg.altitude, cfg.pitch),
        }
        self.sizes: dict[str, tuple[int, int]] = {}

    def aim_cameras(self) -> None:
        a, c = self.airsim, self.cfg
        for camera, fov, pitch in (
            (c.ground_camera, c.fov, 0.0),
            (c.aerial_camera, c.aerial_fov, c.pitch),
        ):
            pose = a.Pose(a.Vector3r(0, 0, 0), a.to_quaternion(np.radians(pitch), 0, 0))
            self.client.simSetCameraPose(camera, pose, c.vehicle)
            self.client.simSetCameraFov(camera, float(fov), c.vehicle)

    def run(self, route: Route, geotags, progress: bool) -> tuple[int, float]:
        """Grab every view not on disk yet: (poses grabbed, seconds)."""
        c = self.cfg
        have = {}
        for kind in ("ground", "aerial"):  # one listing each, not a stat a pose
            folder = self.folders[kind]
            folder.mkdir(parents=True, exist_ok=True)
            have[kind] = {int(p.stem) for p in folder.glob("*.png")}
            if have[kind]:
                first = self._file(kind, min(have[kind])).read_bytes()[:24]
                self.sizes[kind] = png_size(first)
        todo = [
            i
            for i in range(len(route))
            if i not in have["ground"] or i not in have["aerial"]
        ]
        bar = tqdm(
            total=len(route),
            initial=len(route) - len(todo),
            desc="airsim",
            unit="pose",
            disable=not progress or None,
        )
        t0 = time.perf_counter()
        for i in todo:
            yaw = float(yaw_enu_to_ned(route.yaw[i]))
            if i not in have["ground"]:
                x, y = route.xy[i]
                self._grab("ground", i, x, y, c.ground_height, yaw, c.ground_camera)
            if i not in have["aerial"]:
                gx, gy = geotags[i]
                self._grab("aerial", i, gx, gy, c.altitude, yaw, c.aerial_camera)
            bar.update(1)
        bar.close()
        return len(todo), time.perf_counter() - t0

    def _file(self, kind: str, i: int) -> Path:
        return self.folders[kind] / f"{i:06d}.png"

    def _grab(self, kind, i, x, y, height, yaw_ned, camera) -> None:
        a, c = self.airsim, self.cfg
        path = self._file(kind, i)
        xn, yn, zn = enu_to_ned(float(x), float(y), float(height))
        pose = a.Pose(a.Vector3r(xn, yn, zn), a.to_quaternion(0, 0, yaw_ned))
        self.client.simSetVehiclePose(pose, True, c.vehicle)
        request = a.ImageRequest(camera, a.ImageType.Scene, False, True)
        responses = self.client.simGetImages([request], c.vehicle)
        where = f"pose {i}, {kind} camera '{camera}'"
        if len(responses) != 1:
            raise CvgraphError(
                f"AirSim: {where}: {len(responses)} images for 1 request"
            )
        data = responses[0].image_data_uint8
        data = bytes(data) if isinstance(data, (bytes, bytearray, list)) else b""
        size = png_size(data[:24])
        if size is None:
            message = getattr(responses[0], "message", "") or "no PNG data"
            raise CvgraphError(f"AirSim: {where}: not a PNG ({message})")
        first = self.sizes.setdefault(kind, size)
        if size != first:
            raise CvgraphError(
                f"AirSim: {where}: image is {size[0]}×{size[1]}, earlier ones "
                f"{first[0]}×{first[1]}"
            )
        with atomic_file(path) as tmp:
            tmp.write_bytes(data)


def pairing_offsets(n: int, cfg) -> np.ndarray:
    """The aerial geotag offsets ``(n, 2)`` (zero unless ``pairing_sigma``)."""
    rng = np.random.default_rng([cfg.seed, 1])
    return (
        rng.normal(0.0, cfg.pairing_sigma, (n, 2))
        if cfg.pairing_sigma
        else np.zeros((n, 2))
    )


def _finish(work: Path, route: Route, geotags, cfg, state: dict, sizes: dict) -> None:
    """Tables, settings, manifest and checksums; then the loader's full check."""
    n = len(route)
    ids = np.arange(n)
    rng = np.random.default_rng([cfg.seed, 2])
    vel, (t_imu, acc, gyro) = kinematics(
        route.t, route.xy, cfg.imu_rate, rng, noisy=cfg.imu_noise
    )
    write_table(
        work / "poses.csv",
        pose_rows(
            ids, route.t, route.xy, cfg.ground_height, route.yaw, route.split, ids
        ),
    )
    av, gv = aerial_variant(cfg.altitude, cfg.pitch), ground_variant(cfg.fov)
    xy = {"x": geotags[:, 0], "y": geotags[:, 1]}
    write_table(
        work / "aerial.csv",
        aerial_rows(ids, xy, cfg.altitude, route.yaw, cfg.pitch, cfg.altitude, av),
    )
    write_table(work / "velocity.csv", velocity_rows(route.t, vel))
    write_table(work / "imu.csv", imu_rows(t_imu, acc, gyro))
    (gw, gh), (aw, ah) = sizes["ground"], sizes["aerial"]
    used = dataclasses.replace(cfg, ground_width=gw, ground_height_px=gh, aerial_px=aw)
    write_json(work / "settings.json", airsim_settings(used, aerial_height=ah))
    manifest = {
        "format_version": FORMAT_VERSION,
        "name": work.name.removesuffix(".partial"),
        "frame": {
            "units": "m",
            "axes": "x east, y north, z up; origin AirSim's PlayerStart "
            "(x = y_ned, y = x_ned, z = -z_ned)",
            "origin": None,
        },
        "ground_variants": {
            gv: {
                "fov_deg": cfg.fov,
                "width": gw,
                "height": gh,
                "camera_height_m": cfg.ground_height,
            }
        },
        "aerial_variants": {
            av: {
                "altitude_m": cfg.altitude,
                "pitch_deg": cfg.pitch,
                "fov_deg": cfg.aerial_fov,
                "width": aw,
                "height": ah,
            }
        },
        "counts": {
            "poses": n,
            "train": int((route.split == "train").sum()),
            "test": int((route.split == "test").sum()),
            "extra": 0,
        },
        "imu": {
            **IMU_NOTE,
            "source": "synthesised from the route (ComputerVision mode has no IMU)",
            "noisy": cfg.imu_noise,
        },
        "source": {
            **state,
            "client": "airsim 1.8.1",
            "host": cfg.host,
            "port": cfg.port,
        },
    }
    write_json(work / "manifest.json", manifest)
    for folder in (work, work / "ground" / gv, work / "aerial" / av):
        record_checksums(folder)
    report = verify(load_dataset(work))
    if not report.ok:
        raise CvgraphError(
            f"{work}: the recording fails its check: {report.problems[0]}"
        )
