"""A stand-in AirSim server: the wire protocol of AirSim 1.8 (msgpack-rpc over
TCP), the calls a recording makes, and images rendered from synthcity at the
pose the client set — so the recorder can be run, tested and timed with the
real client where no simulator exists. It is not a simulator: no physics, no
vehicle API, only ``ping``, the version calls, pose, camera pose, camera FOV
and ``simGetImages`` (Scene images, PNG)."""

from __future__ import annotations

import logging
import math
import socketserver
import threading
import time
from functools import cache

import cv2
import msgpack
import numpy as np

from ..data.synthcity.render import AerialCamera, GroundCamera, prefiltered
from .frames import euler, ned_to_enu, quaternion, yaw_ned_to_enu
from .settings import camera_captures

logger = logging.getLogger("cvgraph")
SERVER_VERSION = 1
LEVEL = math.radians(1.0)  # a camera within 1° of level renders as a ground camera


class StandInAirSim:
    """Serve ``city`` (a synthcity ``City``) on ``host:port`` with the cameras
    of ``settings`` (an AirSim settings.json as a dict). ``port=0`` picks a free
    port (see ``.port``). ``delay_s`` is added to every image (a slower
    renderer); after ``fail_after`` images every image call fails, as a
    simulator that crashed mid-recording. Use as a context manager, or
    ``start()`` / ``stop()``."""

    def __init__(
        self,
        city,
        settings: dict,
        host: str = "127.0.0.1",
        port: int = 0,
        delay_s: float = 0.0,
        fail_after: int | None = None,
    ):
        self.city, self.delay_s, self.fail_after = city, delay_s, fail_after
        self._prefiltered: dict[float, np.ndarray] = {}  # colour map per sampling
        self.cameras = {
            key: dict(spec) for key, spec in camera_captures(settings).items()
        }
        self.poses: dict[str, dict] = {}
        self.calls: dict[str, int] = {}
        self._lock = threading.Lock()
        self._server = _Server((host, port), _Handler)
        self._server.stand_in = self
        self.host, self.port = self._server.server_address[:2]
        self._thread: threading.Thread | None = None

    @classmethod
    def from_synthcity(cls, synthcity_cfg, settings: dict, **kw) -> StandInAirSim:
        """A stand-in serving the city of a synthcity configuration."""
        from ..data.synthcity.make import world

        return cls(world(synthcity_cfg)[0], settings, **kw)

    def start(self) -> StandInAirSim:
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._server.shutdown()
        self._server.server_close()

    def __enter__(self) -> StandInAirSim:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # The calls, by their wire names.
    def call(self, method: str, params: list):
        with self._lock:
            self.calls[method] = self.calls.get(method, 0) + 1
            handler = getattr(self, f"_rpc_{method}", None)
            if handler is None:
                raise KeyError(f"rpc: function '{method}' not found")
            return handler(*params)

    def _rpc_ping(self):
        return True

    def _rpc_getServerVersion(self):
        return SERVER_VERSION

    def _rpc_getMinRequiredClientVersion(self):
        return 1

    def _rpc_simSetVehiclePose(self, pose, ignore_collision, vehicle_name=""):
        self.poses[vehicle_name] = pose

    def _rpc_simGetVehiclePose(self, vehicle_name=""):
        return self.poses.get(vehicle_name, _origin())

    def _rpc_simSetCameraPose(self, camera, pose, vehicle_name="", external=False):
        spec = self._camera(vehicle_name, camera)
        spec["pitch"] = math.degrees(euler(pose["orientation"])[0])
        spec["offset"] = pose["position"]

    def _rpc_simSetCameraFov(self, camera, fov, vehicle_name="", external=False):
        self._camera(vehicle_name, camera)["fov"] = float(fov)

    def _rpc_simGetImages(self, requests, vehicle_name="", external=False):
        if self.fail_after is not None and self.calls["simGetImages"] > self.fail_after:
            raise RuntimeError("the stand-in stopped rendering (fail_after)")
        if self.delay_s:
            time.sleep(self.delay_s)
        return [self._image(vehicle_name, r) for r in requests]

    def _camera(self, vehicle: str, camera: str) -> dict:
        names = [k for k in self.cameras if k[1] == str(camera)]
        key = (vehicle, str(camera)) if vehicle else (names[0] if names else None)
        if key not in self.cameras:
            raise KeyError(f"camera '{camera}' of vehicle '{vehicle}' not found")
        return self.cameras[key]

    def _image(self, vehicle: str, request: dict) -> dict:
        cam = self._camera(vehicle, request["camera_name"])
        if request.get("image_type", 0) != 0 or request.get("pixels_as_float"):
            raise ValueError("the stand-in renders Scene images as uint8 only")
        pose = self.poses.get(vehicle, _origin())
        p, o = pose["position"], pose["orientation"]
        off = cam.get("offset", {"x_val": 0.0, "y_val": 0.0, "z_val": 0.0})
        x, y, z = ned_to_enu(
            p["x_val"] + off["x_val"],
            p["y_val"] + off["y_val"],
            p["z_val"] + off["z_val"],
        )
        yaw = yaw_ned_to_enu(euler(o)[2])
        w, h, fov, pitch = cam["width"], cam["height"], cam["fov"], cam["pitch"]
        if abs(math.radians(pitch)) < LEVEL:
            img = _ground(fov, w, h, z).render(
                self.city, np.array([[x, y]]), np.array([yaw])
            )[0]
        else:
            aerial = _aerial(z, pitch, fov, max(w, h))
            key = round(aerial.metres_per_px, 9)
            if key not in self._prefiltered:  # per city, so per stand-in
                self._prefiltered[key] = prefiltered(self.city.colour, key)
            ground = self._prefiltered[key]
            img = aerial.render(self.city, ground, np.array([x, y]), yaw)
            if (w, h) != img.shape[1::-1]:
                img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        _, png = cv2.imencode(".png", img[..., ::-1])
        return {
            "image_data_uint8": png.tobytes()
            if request.get("compress", True)
            else img.tobytes(),
            "image_data_float": [],
            "camera_position": {
                "x_val": p["x_val"],
                "y_val": p["y_val"],
                "z_val": p["z_val"],
            },
            "camera_orientation": quaternion(math.radians(pitch), 0.0, euler(o)[2]),
            "time_stamp": 0,
            "message": "",
            "pixels_as_float": False,
            "compress": bool(request.get("compress", True)),
            "width": w,
            "height": h,
            "image_type": 0,
        }


def _origin() -> dict:
    return {
        "position": {"x_val": 0.0, "y_val": 0.0, "z_val": 0.0},
        "orientation": quaternion(0.0, 0.0, 0.0),
    }


@cache
def _ground(fov: float, width: int, height: int, z: float) -> GroundCamera:
    return GroundCamera(fov, width, height, z)


@cache
def _aerial(altitude: float, pitch: float, fov: float, size: int) -> AerialCamera:
    return AerialCamera(altitude, pitch, fov, size)


class _Server(socketserver.ThreadingTCPServer):
    allow_reuse_address = True
    daemon_threads = True


class _Handler(socketserver.BaseRequestHandler):
    """One connection: requests ``[0, id, method, params]`` in, replies
    ``[1, id, error, result]`` out (an error is a string, as rpclib sends)."""

    def handle(self) -> None:
        unpacker = msgpack.Unpacker(raw=False)
        while True:
            try:
                data = self.request.recv(1 << 16)
            except OSError:
                return
            if not data:
                return
            unpacker.feed(data)
            for message in unpacker:
                kind, msgid, method, params = message
                if kind != 0:
                    continue
                try:
                    result, error = self.server.stand_in.call(method, params), None
                except Exception as exc:  # the client receives it as RPCError
                    result, error = None, str(exc.args[0] if exc.args else exc)
                reply = msgpack.packb([1, msgid, error, result], use_bin_type=True)
                try:
                    self.request.sendall(reply)
                except OSError:
                    return
