"""Rendering synthcity views: ground cameras by ray-marching the height map,
aerial cameras by warping top-down and oblique maps with OpenCV.

Ground: each image column is a vertical plane (the camera is level), so its
rays share one march; the running maximum of ``(h − z_cam) / d`` along the
march is non-decreasing, and the first sample whose maximum reaches a ray's
slope ``tan(elevation)`` is that ray's first hit (exact on the 2.5-D map, to
the march's sampling). One ``searchsorted`` answers every ray of a batch.
"""

from __future__ import annotations

import cv2
import numpy as np

from .city import BUILDING, TREE, City

SKY_TOP = np.array([110, 150, 205], np.float32)
SKY_HORIZON = np.array([205, 215, 225], np.float32)
HAZE = np.array([190, 200, 210], np.float32)
OUTSIDE = (86, 110, 70)  # what lies beyond the city's edge, RGB


class GroundCamera:
    """A level camera ``height`` m above the ground: a pinhole of horizontal
    ``fov`` degrees, or a 360° cylindrical panorama (``fov=360``)."""

    def __init__(
        self, fov: float, width: int, rows: int, height: float, samples: int = 144
    ):
        self.fov, self.width, self.rows, self.z = fov, width, rows, height
        c = np.arange(width) + 0.5 - width / 2
        r = rows / 2 - (np.arange(rows) + 0.5)
        if fov >= 360:
            self.azimuth = -2 * np.pi * c / width  # column offsets from the heading
            step = 2 * np.pi / width
            self.slope = np.tan(r * step)[None, :].repeat(width, 0)  # (W, R)
        else:
            f = (width / 2) / np.tan(np.radians(fov) / 2)
            self.azimuth = -np.arctan2(c, f)
            self.slope = r[None, :] / np.hypot(f, c)[:, None]  # (W, R)
        self.dist = np.geomspace(0.5, 320.0, samples)

    def render(self, city: City, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Images ``(B, rows, width, 3)`` uint8 for poses ``xy (B, 2)``, ``yaw``."""
        b, w, k = len(xy), self.width, len(self.dist)
        ang = yaw[:, None] + self.azimuth[None, :]  # (B, W)
        px = xy[:, None, None, 0] + np.cos(ang)[..., None] * self.dist  # (B, W, K)
        py = xy[:, None, None, 1] + np.sin(ang)[..., None] * self.dist
        ix = np.clip(px.astype(np.intp), 0, city.size - 1)
        iy = np.clip(py.astype(np.intp), 0, city.size - 1)
        inside = (px >= 0) & (px < city.size) & (py >= 0) & (py < city.size)
        h = np.where(inside, city.height[iy, ix], 0.0)
        reach = np.maximum.accumulate((h - self.z) / self.dist, axis=2)
        reach = np.clip(reach, -20.0, 20.0)
        # One searchsorted for all columns: offset each column's (sorted) run.
        offset = 64.0 * np.arange(b * w).reshape(b, w, 1)
        flat = (reach + offset).ravel()
        queries = (self.slope[None] + offset).ravel()  # (B, W, R)
        hit = np.searchsorted(flat, queries).reshape(b, w, -1) - (
            np.arange(b * w).reshape(b, w, 1) * k
        )
        sky = hit >= k
        hk = np.minimum(hit, k - 1)
        bi = np.arange(b)[:, None, None]
        wi = np.arange(w)[None, :, None]
        hx, hy = ix[bi, wi, hk], iy[bi, wi, hk]
        d = self.dist[hk]
        colour = city.colour[hy, hx].astype(np.float32)
        kind = city.kind[hy, hx]
        # Facades: material, sun shading by the facade normal, a window grid.
        fac = kind == BUILDING
        if fac.any():
            bid = city.building[hy[fac], hx[fac]]
            z_hit = self.z + d[fac] * self.slope[None].repeat(b, 0)[fac]
            normal = city.normal[hy[fac], hx[fac]]
            light = 0.62 + 0.38 * np.clip(np.cos(normal - np.radians(-45)), 0, 1)
            tangent = normal + np.pi / 2
            sx = px[bi, wi, hk][fac] * np.cos(tangent) + py[bi, wi, hk][fac] * np.sin(
                tangent
            )
            colour[fac] = facade_colour(city, bid, z_hit, sx, light[:, None])
        leaf = kind == TREE
        if leaf.any():
            colour[leaf] *= 0.8
        fog = 1.0 - np.exp(-d / 450.0)
        colour = colour * (1 - fog[..., None]) + HAZE * fog[..., None]
        t = np.clip(np.arctan(self.slope) / 0.8, 0, 1)[None].repeat(b, 0)
        sky_rgb = SKY_HORIZON * (1 - t[..., None]) + SKY_TOP * t[..., None]
        colour = np.where(sky[..., None], sky_rgb, colour)
        # (B, W, R, 3) → (B, R, W, 3)
        return np.clip(colour.transpose(0, 2, 1, 3), 0, 255).astype(np.uint8)


def facade_colour(
    city: City,
    bid: np.ndarray,
    z: np.ndarray,
    along: np.ndarray,
    light,
    lowest: float = 1.0,
) -> np.ndarray:
    """RGB of facade points of buildings ``bid`` at height ``z`` m and
    ``along`` m across the facade: the material lit by ``light``, a window
    grid (the building's glass and window size) above ``lowest`` m, and a
    shop front on the ground floor where the building has one."""
    floor_h = city.floor_h[bid]
    floor = np.mod(z, floor_h) / floor_h
    across = np.mod(along, city.win_pitch[bid]) / city.win_pitch[bid]
    ww, wh = city.win_size[bid, 0], city.win_size[bid, 1]
    window = (floor > 0.3) & (floor < 0.3 + wh)
    window &= (across > 0.5 - ww / 2) & (across < 0.5 + ww / 2) & (z > lowest)
    base = city.facade[bid] * light
    base[window] = base[window] * 0.35 + city.win_colour[bid][window] * 0.65
    shop = (city.shopfront[bid, 0] >= 0) & (z < floor_h)
    if shop.any():
        glass = shop & (across > 0.1) & (across < 0.9) & (floor > 0.15) & (floor < 0.8)
        base[shop] = city.shopfront[bid][shop] * (
            light if np.ndim(light) == 0 else light[shop]
        )
        base[glass] = base[glass] * 0.4 + city.win_colour[bid][glass] * 0.6
    return base


def extruded_map(
    city: City, direction: int, depression_deg: float = 50.0
) -> np.ndarray:
    """The city as an oblique camera looking along ``direction`` (0 east, 1
    north, 2 west, 3 south) sees it, drawn on the ground plane: each facade
    facing the camera is laid out behind its building's base, roofs are
    displaced by ``h·cot(depression)``. Nearer surfaces hide farther ones."""
    cot = 1.0 / np.tan(np.radians(depression_deg))
    # Rotate so that the camera looks along +rows.
    k = {0: 1, 1: 0, 2: 3, 3: 2}[direction]
    h = np.rot90(city.height, k)
    col = np.rot90(city.colour, k)
    kind = np.rot90(city.kind, k)
    bld = np.rot90(city.building, k)
    n = h.shape[0]
    rows = np.arange(n, dtype=np.float64)[:, None]
    reach = rows + np.where(kind == BUILDING, h, 0.0) * cot
    first = np.maximum.accumulate(reach, axis=0)
    # For ground position p, the first cell along the ray whose reach gets to p.
    src = np.empty((n, n), dtype=np.intp)
    for c in range(n):
        src[:, c] = np.searchsorted(first[:, c], np.arange(n), side="left")
    src = np.minimum(src, np.arange(n)[:, None])
    cols = np.arange(n)[None, :]
    out = col[src, cols].astype(np.float32)
    own = src < np.arange(n)[:, None]  # covered by a building nearer the camera
    roof_level = (np.arange(n)[:, None] - src) >= (h[src, cols] * cot - 0.5)
    facade = own & ~roof_level & (kind[src, cols] == BUILDING)
    bid = bld[src, cols][facade]
    z = (np.arange(n)[:, None] - src)[facade] / cot
    along = cols.repeat(n, 0)[facade]
    out[facade] = facade_colour(city, bid, z, along, np.float32(0.85), lowest=0.0)
    return np.rot90(out.astype(np.uint8), -k).copy()


class AerialCamera:
    """A pinhole camera ``altitude`` m above a geotag, pitched ``pitch`` degrees
    (−90 straight down), yawed along the heading, ``fov`` degrees wide."""

    def __init__(self, altitude: float, pitch: float, fov: float, size: int):
        self.altitude, self.pitch, self.fov, self.size = altitude, pitch, fov, size
        self.focal = (size / 2) / np.tan(np.radians(fov) / 2)

    def homography(self, xy: np.ndarray, yaw: float) -> np.ndarray:
        """Image pixel → city-map pixel, for the ground plane."""
        p = np.radians(self.pitch)
        fwd = np.array([np.cos(p) * np.cos(yaw), np.cos(p) * np.sin(yaw), np.sin(p)])
        right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
        up = np.cross(right, fwd)
        c = (self.size - 1) / 2
        a = np.column_stack([right, -up, self.focal * fwd - c * right + c * up])
        h = self.altitude
        world = np.array([[-h, 0.0, xy[0]], [0.0, -h, xy[1]], [0.0, 0.0, 1.0]])
        to_map = np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]])
        return to_map @ world @ a

    def render(self, source: np.ndarray, xy: np.ndarray, yaw: float) -> np.ndarray:
        """One image from a ground-plane ``source`` map (top-down or extruded)."""
        m = self.homography(xy, yaw)
        return cv2.warpPerspective(
            source,
            m,
            (self.size, self.size),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=OUTSIDE,
        )


def prefiltered(source: np.ndarray, metres_per_px: float) -> np.ndarray:
    """``source`` blurred for sampling at ``metres_per_px`` (anti-aliasing)."""
    sigma = max(0.0, 0.5 * (metres_per_px - 1.0))
    if sigma < 0.3:
        return source
    return cv2.GaussianBlur(source, (0, 0), sigma)
