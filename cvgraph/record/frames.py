"""AirSim's frame and ours.

AirSim is NED: x north, y east, z down, metres from PlayerStart, yaw clockwise
from north. cvgraph is east-north-up: x east, y north, z up, yaw
counter-clockwise from east. Orientations on the wire are quaternions
(w, x, y, z) of the rotation yaw about z, then pitch about y, then roll about
x — the convention of ``airsim.to_quaternion(pitch, roll, yaw)``.
"""

from __future__ import annotations

import math

import numpy as np


def enu_to_ned(x, y, z):
    """East-north-up metres → AirSim's north-east-down metres."""
    return y, x, -z


def ned_to_enu(x_ned, y_ned, z_ned):
    """AirSim's north-east-down metres → east-north-up metres."""
    return y_ned, x_ned, -z_ned


def yaw_enu_to_ned(yaw):
    """Heading counter-clockwise from east → clockwise from north (wrapped to ±π)."""
    return _wrap(np.pi / 2 - np.asarray(yaw, dtype=float))


def yaw_ned_to_enu(yaw_ned):
    """Heading clockwise from north → counter-clockwise from east (wrapped to ±π)."""
    return _wrap(np.pi / 2 - np.asarray(yaw_ned, dtype=float))


def _wrap(a):
    out = (a + np.pi) % (2 * np.pi) - np.pi
    return float(out) if np.ndim(out) == 0 else out


def quaternion(pitch: float, roll: float, yaw: float) -> dict:
    """The wire quaternion of (pitch, roll, yaw) in radians (NED, yaw first)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return {
        "w_val": cy * cr * cp + sy * sr * sp,
        "x_val": cy * sr * cp - sy * cr * sp,
        "y_val": cy * cr * sp + sy * sr * cp,
        "z_val": sy * cr * cp - cy * sr * sp,
    }


def euler(q: dict) -> tuple[float, float, float]:
    """(pitch, roll, yaw), radians, of a wire quaternion (``quaternion`` undone)."""
    w, x, y, z = (float(q[k]) for k in ("w_val", "x_val", "y_val", "z_val"))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return pitch, roll, yaw


def wire_pose(x_ned: float, y_ned: float, z_ned: float, q: dict) -> dict:
    """A ``Pose`` as the client sends it: position and orientation maps."""
    return {
        "position": {
            "x_val": float(x_ned),
            "y_val": float(y_ned),
            "z_val": float(z_ned),
        },
        "orientation": {k: float(v) for k, v in q.items()},
    }
