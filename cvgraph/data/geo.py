"""Lat/lon geotags to the local metric frame (x east, y north, metres)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CvgraphError


def latlon_to_local(
    lat: np.ndarray, lon: np.ndarray, origin: dict | None, path: Path
) -> tuple[np.ndarray, dict]:
    """UTM coordinates relative to ``origin`` ({lat, lon}; default: the first
    point), all in the origin's UTM zone. Returns ``(xy, origin)``."""
    import utm

    if (np.abs(lat) > 84).any() or (np.abs(lon) > 180).any():
        raise CvgraphError(f"{path}: lat/lon out of range (UTM covers |lat| ≤ 84°)")
    if origin is None:
        origin = {"lat": float(lat[0]), "lon": float(lon[0])}
    try:
        ox, oy, zone, letter = utm.from_latlon(origin["lat"], origin["lon"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CvgraphError(f"{path}: bad frame origin {origin!r} ({exc})") from None
    x, y, _, _ = utm.from_latlon(
        lat, lon, force_zone_number=zone, force_zone_letter=letter
    )
    origin = {
        "lat": float(origin["lat"]),
        "lon": float(origin["lon"]),
        "utm_zone": f"{zone}{letter}",
    }
    return np.c_[x - ox, y - oy], origin


def turn_between(a, b):
    """``|a − b|`` of two headings in radians, wrapped to [0, π] (elementwise)."""
    return np.abs((np.asarray(a) - b + np.pi) % (2 * np.pi) - np.pi)
