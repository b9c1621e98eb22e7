"""Rendering synthcity views: ground cameras by ray-marching the height map
column by column, aerial cameras by marching every pixel's ray through it.

Ground: each image column is a vertical plane (the camera is level), so its
rays share one march; the running maximum of ``(h − z_cam) / d`` along the
march is non-decreasing, and the first sample whose maximum reaches a ray's
slope ``tan(elevation)`` is that ray's first hit (exact on the 2.5-D map, to
the march's sampling). One ``searchsorted`` answers every ray of a batch.
"""

from __future__ import annotations

import threading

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


class AerialCamera:
    """A pinhole camera ``altitude`` m above a geotag, pitched ``pitch`` degrees
    (−90 straight down), yawed along the heading, ``fov`` degrees wide.

    Each pixel's ray is marched through the height map cell by cell (``march``),
    so the view is the perspective one: roofs and ground where a ray comes down
    on them, and every facade a ray meets on its way — those lining the street
    as well as those facing the camera — with its material and windows."""

    def __init__(self, altitude: float, pitch: float, fov: float, size: int):
        self.altitude, self.pitch, self.fov, self.size = altitude, pitch, fov, size
        self.focal = (size / 2) / np.tan(np.radians(fov) / 2)

    @property
    def metres_per_px(self) -> float:
        """The ground sampling of the image's centre row when looking straight
        down: what ``prefiltered`` should blur the colour map to."""
        return 2 * self.altitude * np.tan(np.radians(self.fov) / 2) / self.size

    def rays(self, yaw: float) -> np.ndarray:
        """World directions ``(size², 3)`` of the pixels, row by row."""
        p = np.radians(self.pitch)
        fwd = np.array([np.cos(p) * np.cos(yaw), np.cos(p) * np.sin(yaw), np.sin(p)])
        right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
        up = np.cross(right, fwd)
        c = (self.size - 1) / 2
        v, u = np.mgrid[0 : self.size, 0 : self.size].reshape(2, -1) - c
        d = self.focal * fwd + u[:, None] * right - v[:, None] * up
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def render(
        self, city: City, ground: np.ndarray, xy: np.ndarray, yaw: float
    ) -> np.ndarray:
        """One image at geotag ``xy``; ``ground`` is the colour map the rays
        that come down on roofs and ground read (``prefiltered`` for this
        camera's resolution)."""
        cam = np.array([xy[0], xy[1], self.altitude])
        rays = self.rays(yaw)
        hit, ix, iy, z, along, normal = march(city.height, cam, rays)
        n = city.size
        inside = (ix >= 0) & (ix < n) & (iy >= 0) & (iy < n)
        cx, cy = np.clip(ix, 0, n - 1), np.clip(iy, 0, n - 1)
        out = ground[cy, cx].astype(np.float32)
        out[~inside] = OUTSIDE
        side = (hit == 1) & inside
        kind = city.kind[cy, cx]
        wall = side & (kind == BUILDING)
        if wall.any():
            bid = city.building[cy[wall], cx[wall]]
            light = 0.62 + 0.38 * np.clip(np.cos(normal[wall] - np.radians(-45)), 0, 1)
            out[wall] = facade_colour(
                city, bid, z[wall], along[wall], light[:, None].astype(np.float32)
            )
        leaf = side & (kind == TREE)
        out[leaf] = city.colour[cy[leaf], cx[leaf]] * np.float32(0.8)
        t = np.clip(-np.arcsin(np.clip(rays[:, 2], -1, 1)) / 0.8, 0, 1)
        sky = hit == 2
        out[sky] = SKY_HORIZON * (1 - t[sky, None]) + SKY_TOP * t[sky, None]
        img = out.reshape(self.size, self.size, 3)
        return np.clip(img, 0, 255).astype(np.uint8)


def _march_kernel():
    """The ray marcher, compiled by numba on first use (and cached)."""
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(height, cam, dirs, max_dist):
        n = height.shape[0]
        r = dirs.shape[0]
        hit = np.full(r, 2, np.int8)  # 0 came down on top, 1 met a side, 2 sky
        hx = np.zeros(r, np.int64)
        hy = np.zeros(r, np.int64)
        hz = np.zeros(r, np.float64)
        along = np.zeros(r, np.float64)
        normal = np.zeros(r, np.float64)
        ox, oy, oz = cam[0], cam[1], cam[2]
        for k in range(r):
            dx, dy, dz = dirs[k, 0], dirs[k, 1], dirs[k, 2]
            flat = np.hypot(dx, dy)
            ix, iy = int(np.floor(ox)), int(np.floor(oy))
            if flat < 1e-9:  # straight down: the cell below
                h = height[iy, ix] if 0 <= ix < n and 0 <= iy < n else 0.0
                hit[k], hx[k], hy[k], hz[k] = 0, ix, iy, h
                continue
            ux, uy, slope = dx / flat, dy / flat, dz / flat  # per horizontal metre
            step_x = 1 if ux > 0 else -1
            step_y = 1 if uy > 0 else -1
            t_dx = abs(1.0 / ux) if ux != 0 else 1e30
            t_dy = abs(1.0 / uy) if uy != 0 else 1e30
            next_x = (ix + 1 - ox) if ux > 0 else (ox - ix)
            next_y = (iy + 1 - oy) if uy > 0 else (oy - iy)
            t_x = next_x * t_dx if ux != 0 else 1e30
            t_y = next_y * t_dy if uy != 0 else 1e30
            t, face = 0.0, -1  # face crossed into this cell: 0 x, 1 y
            while t < max_dist:
                h = height[iy, ix] if 0 <= ix < n and 0 <= iy < n else 0.0
                z_in = oz + slope * t
                t_out = min(t_x, t_y)
                z_out = oz + slope * t_out
                if face >= 0 and h >= z_in:  # the ray meets this cell's side
                    hit[k], hx[k], hy[k], hz[k] = 1, ix, iy, z_in
                    if face == 0:
                        along[k] = oy + uy * t
                        normal[k] = np.pi if step_x > 0 else 0.0
                    else:
                        along[k] = ox + ux * t
                        normal[k] = -np.pi / 2 if step_y > 0 else np.pi / 2
                    break
                if h >= z_out and slope < 0:  # comes down on this cell's top
                    hit[k], hx[k], hy[k], hz[k] = 0, ix, iy, h
                    break
                if t_x < t_y:
                    t, t_x, ix, face = t_x, t_x + t_dx, ix + step_x, 0
                else:
                    t, t_y, iy, face = t_y, t_y + t_dy, iy + step_y, 1
        return hit, hx, hy, hz, along, normal

    return kernel


_KERNEL = None
_KERNEL_LOCK = threading.Lock()  # threads render at once: compile it once


def march(height: np.ndarray, cam: np.ndarray, dirs: np.ndarray, max_dist=2000.0):
    """First hit of each ray ``dirs (R, 3)`` from ``cam (3,)`` on the 2.5-D map
    ``height`` (cells 1 m wide, zero outside): per ray ``(kind, ix, iy, z,
    along, normal)`` — kind 0 on a top (roof or ground), 1 on a side (a facade
    at height z, ``along`` m across it, facing ``normal`` rad), 2 nothing."""
    global _KERNEL
    with _KERNEL_LOCK:
        if _KERNEL is None:
            _KERNEL = _march_kernel()
    return _KERNEL(
        np.ascontiguousarray(height, dtype=np.float32),
        np.asarray(cam, dtype=np.float64),
        np.ascontiguousarray(dirs, dtype=np.float64),
        float(max_dist),
    )


def prefiltered(source: np.ndarray, metres_per_px: float) -> np.ndarray:
    """``source`` blurred for sampling at ``metres_per_px`` (anti-aliasing)."""
    sigma = max(0.0, 0.5 * (metres_per_px - 1.0))
    if sigma < 0.3:
        return source
    return cv2.GaussianBlur(source, (0, 0), sigma)
