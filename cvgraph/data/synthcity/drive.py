"""Drives along the city's streets: the complete route with its test stretch on
streets the training part never drives, the interleaved split, and extra
training-only poses away from the test drive."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial import cKDTree

from ...errors import CvgraphError
from .city import City


@dataclass(frozen=True, eq=False)
class Poses:
    """Poses in time order: ``t`` s, ``xy`` m, ``yaw`` rad (heading, CCW from east)."""

    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray


def _nodes(city: City) -> np.ndarray:
    """Intersection positions ``(nx, ny, 2)`` of the wobbly streets."""
    nx, ny = len(city.x_streets), len(city.y_streets)
    out = np.zeros((nx, ny, 2))
    for i, sx in enumerate(city.x_streets):
        for j, sy in enumerate(city.y_streets):
            x, y = sx.base, sy.base
            for _ in range(8):
                x, y = float(sx.at(np.array(y))), float(sy.at(np.array(x)))
            out[i, j] = x, y
    return out


def _edges(city: City) -> dict[frozenset, tuple[str, int, int]]:
    nx, ny = len(city.x_streets), len(city.y_streets)
    edges = {}
    for i in range(nx):
        for j in range(ny - 1):
            if ("x", i, j) not in city.removed:
                edges[frozenset({(i, j), (i, j + 1)})] = ("x", i, j)
    for j in range(ny):
        for i in range(nx - 1):
            if ("y", j, i) not in city.removed:
                edges[frozenset({(i, j), (i + 1, j)})] = ("y", j, i)
    return edges


def _neighbours(edges, node):
    i, j = node
    for n in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
        if frozenset({node, n}) in edges:
            yield n


def _walk(edges, start, length_m, nodes, rng, banned=frozenset(), prev=None):
    """A walk from ``start`` of at least ``length_m`` metres that prefers unused
    edges and going straight, never using ``banned`` edges."""
    path, used, total = [start], set(), 0.0
    node = start
    while total < length_m:
        options = [
            n for n in _neighbours(edges, node) if frozenset({node, n}) not in banned
        ]
        if not options:
            raise CvgraphError("synthcity: the street graph is too small for the drive")
        fresh = [n for n in options if frozenset({node, n}) not in used and n != prev]
        pool = fresh or [n for n in options if n != prev] or options
        if prev is not None:
            straight = (2 * node[0] - prev[0], 2 * node[1] - prev[1])
            if straight in pool and rng.random() < 0.5:
                pool = [straight]
        nxt = pool[rng.integers(len(pool))]
        used.add(frozenset({node, nxt}))
        total += float(np.linalg.norm(nodes[nxt] - nodes[node]))
        prev, node = node, nxt
        path.append(node)
    return path, used


def _polyline(
    city: City, nodes: np.ndarray, path: list, lane: float = 3.0
) -> tuple[np.ndarray, list[int]]:
    """Dense (1 m) points along a node path on the right-hand lane, corners
    rounded, and the index in it of each node of the path."""
    pts, starts = [], [0]
    for a, b in itertools.pairwise(path):
        pa, pb = nodes[a], nodes[b]
        n = max(int(np.linalg.norm(pb - pa)), 2)
        s = np.linspace(0, 1, n, endpoint=False)
        if a[0] == b[0]:  # along x-street a[0]: x follows the wobble of y
            y = pa[1] + s * (pb[1] - pa[1])
            seg = np.c_[city.x_streets[a[0]].at(y), y]
        else:
            x = pa[0] + s * (pb[0] - pa[0])
            seg = np.c_[x, city.y_streets[a[1]].at(x)]
        pts.append(seg)
        starts.append(starts[-1] + len(seg))
    pts.append(nodes[path[-1]][None])
    line = np.vstack(pts)
    line = uniform_filter1d(line, size=25, axis=0, mode="nearest")  # rounded corners
    tangent = np.gradient(line, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    right = np.c_[tangent[:, 1], -tangent[:, 0]]
    # Smooth again: the inner lane of a right turn would otherwise kink.
    return uniform_filter1d(
        line + lane * right, size=15, axis=0, mode="nearest"
    ), starts


def _sample(line: np.ndarray, n: int, rate: float, rng: np.random.Generator) -> Poses:
    """``n`` poses at ``rate`` Hz along ``line``, slower through curves."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    heading = np.unwrap(np.arctan2(*np.gradient(line, axis=0).T[::-1]))
    curvature = np.abs(np.gradient(heading, s, edge_order=1))
    speed = np.clip(np.sqrt(2.5 / np.maximum(curvature, 1e-6)), 6.0, 12.0)
    speed = uniform_filter1d(speed, size=25, mode="nearest")
    speed *= 1 + 0.05 * np.sin(s / rng.uniform(80, 200))
    pos = [0.0]
    for _ in range(n - 1):
        pos.append(pos[-1] + float(np.interp(pos[-1], s, speed)) / rate)
    pos = np.array(pos)
    if pos[-1] > s[-1]:
        raise CvgraphError("synthcity: route too short for the requested poses")
    xy = np.c_[np.interp(pos, s, line[:, 0]), np.interp(pos, s, line[:, 1])]
    yaw = np.interp(pos, s, heading)
    return Poses(np.arange(n) / rate, xy, (yaw + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True, eq=False)
class Drive:
    """The complete route (``split`` per pose) and the extra training poses."""

    route: Poses
    split: np.ndarray
    extra: Poses


def make_drive(city: City, cfg, rng: np.random.Generator) -> Drive:
    """The paper's protocol: ``drive_poses`` poses, the last ``test_poses`` of them
    a test stretch on streets the first part never drives."""
    nodes = _nodes(city)
    edges = _edges(city)
    n_test, n_all = cfg.test_poses, cfg.drive_poses
    n_train = n_all - n_test
    if n_train < 1 or n_test < 1:
        raise CvgraphError("synthcity: need 0 < test_poses < drive_poses")
    metres = 2.6 * 12.0 / cfg.image_rate  # generous: poses are at most 2.4 m apart
    nx, ny = nodes.shape[:2]
    if nx < 3 or ny < 3:
        raise CvgraphError(
            f"synthcity: a {cfg.size_m:.0f} m city has too few streets ({nx}×{ny}); "
            "use size_m ≥ 400"
        )
    junction = (int(rng.integers(1, nx - 1)), int(rng.integers(1, ny - 1)))
    test_path, test_edges = _walk(
        edges, junction, n_test * metres / 2.4 * 1.1, nodes, rng
    )
    train_path, _ = _walk(
        edges,
        junction,
        n_train * metres / 2.4 * 1.1,
        nodes,
        rng,
        banned=frozenset(test_edges),
    )
    line, starts = _polyline(city, nodes, train_path[::-1] + test_path[1:])
    at = starts[len(train_path) - 1]  # the junction
    # Sample the test stretch forwards from the junction and the training part
    # backwards from it, so the two meet there on one smooth line.
    test = _sample(line[at:], n_test + 1, cfg.image_rate, rng)
    back = _sample(line[: at + 1][::-1], n_train + 1, cfg.image_rate, rng)
    xy = np.vstack([back.xy[:0:-1], test.xy[:-1]])
    yaw = np.r_[(back.yaw[:0:-1] + np.pi), test.yaw[:-1]]
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    route = Poses(np.arange(n_all) / cfg.image_rate, xy, yaw)
    if cfg.split == "paper":
        split = np.array(["train"] * n_train + ["test"] * n_test)
    else:
        block = np.arange(n_all) // cfg.interleave_block
        split = np.where(block % 3 == 2, "test", "train")
    extra = _extra(
        city,
        nodes,
        edges,
        route.xy[split == "test"],
        cfg,
        rng,
        frozenset(test_edges) if cfg.split == "paper" else frozenset(),
    )
    return Drive(route, split, extra)


def _extra(city, nodes, edges, test_xy, cfg, rng, banned) -> Poses:
    if cfg.extra_poses == 0:
        return Poses(np.zeros(0), np.zeros((0, 2)), np.zeros(0))
    tree = cKDTree(test_xy)
    xs, yaws = [], []
    have, tries = 0, 0
    nx, ny = nodes.shape[:2]
    while have < cfg.extra_poses and tries < 200:
        tries += 1
        start = (int(rng.integers(nx)), int(rng.integers(ny)))
        try:
            path, _ = _walk(edges, start, 1500.0, nodes, rng, banned=banned)
        except CvgraphError:
            continue
        line, _ = _polyline(city, nodes, path)
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        poses = _sample(line, int(length / 2.5), cfg.image_rate, rng)
        far = tree.query(poses.xy)[0] >= cfg.extra_min_distance
        xs.append(poses.xy[far])
        yaws.append(poses.yaw[far])
        have += int(far.sum())
    if have < cfg.extra_poses:
        raise CvgraphError("synthcity: could not place the extra training poses")
    xy = np.vstack(xs)[: cfg.extra_poses]
    yaw = np.concatenate(yaws)[: cfg.extra_poses]
    return Poses(np.arange(len(xy)) / cfg.image_rate, xy, yaw)
