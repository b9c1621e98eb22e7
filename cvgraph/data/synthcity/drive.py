"""Drives along the city's streets: the complete route with its test stretch on
streets the training part never drives, the interleaved split, and extra
training-only poses away from the test drive."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial import cKDTree

from ...errors import CvgraphError
from ..geo import turn_between
from .streets import StreetGraph


@dataclass(frozen=True, eq=False)
class Poses:
    """Poses in time order: ``t`` s, ``xy`` m, ``yaw`` rad (heading, CCW from east)."""

    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray


@dataclass(frozen=True, eq=False)
class Walk:
    """A walk on the street graph: ``nodes`` visited and the ``edges`` between
    consecutive ones."""

    nodes: list[int]
    edges: list[int]

    def reversed(self) -> Walk:
        return Walk(self.nodes[::-1], self.edges[::-1])


class Stuck(Exception):
    """A walk reached a node it cannot leave (every street there is banned or
    a turn too sharp to drive)."""


# A car takes no turn sharper than this at a junction: the hairpins of acute
# junctions and the U-turn at a dead end would be a reversal within one image
# step at the speeds below.
MAX_TURN = np.radians(120)
# A calm driver: bends at this lateral acceleration, braking before them and
# speeding up after them at the along-track one, never over V_MAX.
A_LAT, A_LON = 2.5, 1.5  # m/s²
V_MIN, V_MAX = 2.0, 12.0  # m/s


def _drivable(g: StreetGraph, node: int, heading, banned) -> list[tuple[int, int]]:
    """``(neighbour, edge)`` pairs a car arriving at ``node`` with ``heading``
    (None: standing) can take: not banned, the turn no sharper than MAX_TURN."""
    return [
        (n, e)
        for n, e in g.neighbours(node)
        if e not in banned
        and (heading is None or turn_between(g.heading(e, node), heading) <= MAX_TURN)
    ]


def _walk(
    g: StreetGraph,
    start: int,
    length_m: float,
    rng: np.random.Generator,
    banned: frozenset = frozenset(),
    heading: float | None = None,
) -> Walk:
    """A walk from ``start`` (arriving there with ``heading``, None: from
    standing) of at least ``length_m`` metres that prefers streets not yet
    driven and going straight on, never using ``banned``, never turning
    sharper than MAX_TURN and never into a street it could not leave."""
    nodes, edges, used = [start], [], set()
    node, prev, total = start, None, 0.0
    while total < length_m:
        options = [
            (n, e)
            for n, e in _drivable(g, node, heading, banned)
            if _drivable(g, n, g.heading(e, node, at_end=True), banned)
        ]
        if not options:
            raise Stuck
        fresh = [o for o in options if o[1] not in used and o[0] != prev]
        pool = fresh or [o for o in options if o[0] != prev] or options
        if heading is not None:
            turns = [turn_between(g.heading(e, node), heading) for _, e in pool]
            best = int(np.argmin(turns))
            if turns[best] < np.radians(35) and rng.random() < 0.5:
                pool = [pool[best]]
        nxt, e = pool[rng.integers(len(pool))]
        used.add(e)
        total += g.length(e)
        heading = g.heading(e, node, at_end=True)
        prev, node = node, nxt
        nodes.append(node)
        edges.append(e)
    return Walk(nodes, edges)


def _polyline(
    g: StreetGraph, walk: Walk, lane: float = 3.0
) -> tuple[np.ndarray, list[int]]:
    """Dense (1 m) points along a walk on the right-hand lane, corners
    rounded, and the index in it of each node of the walk."""
    pts, starts = [], [0]
    for node, e in zip(walk.nodes, walk.edges, strict=False):
        seg = g.line(e, node)[:-1]
        pts.append(seg)
        starts.append(starts[-1] + len(seg))
    pts.append(g.nodes[walk.nodes[-1]][None])
    line = np.vstack(pts)
    line = uniform_filter1d(line, size=25, axis=0, mode="nearest")  # rounded corners
    tangent = np.gradient(line, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    right = np.c_[tangent[:, 1], -tangent[:, 0]]
    # Smooth again: the inner lane of a right turn would otherwise kink.
    return uniform_filter1d(
        line + lane * right, size=15, axis=0, mode="nearest"
    ), starts


def _speed(s: np.ndarray, heading: np.ndarray, rng: np.random.Generator):
    """Speed (m/s) at the arc lengths ``s`` of a line with ``heading``: a
    cruising speed that drifts by ±5 %, no more than A_LAT allows in a bend,
    and reached from and left towards the bends at A_LON."""
    curvature = np.abs(np.gradient(heading, s, edge_order=1))
    cruise = V_MAX * (0.95 + 0.05 * np.sin(s / rng.uniform(80, 200)))
    v2 = np.clip(A_LAT / np.maximum(curvature, 1e-6), V_MIN**2, cruise**2)
    room = 2 * A_LON * np.diff(s)
    for i in range(1, len(v2)):  # speeding up out of a bend
        v2[i] = min(v2[i], v2[i - 1] + room[i - 1])
    for i in range(len(v2) - 2, -1, -1):  # braking before one
        v2[i] = min(v2[i], v2[i + 1] + room[i])
    return np.sqrt(v2)


def _sample(line: np.ndarray, n: int, rate: float, rng: np.random.Generator) -> Poses:
    """``n`` poses at ``rate`` Hz along ``line``, slower through bends."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    heading = np.unwrap(np.arctan2(*np.gradient(line, axis=0).T[::-1]))
    speed = _speed(s, heading, rng)
    pos = [0.0]
    for _ in range(n - 1):
        pos.append(pos[-1] + float(np.interp(pos[-1], s, speed)) / rate)
    pos = np.array(pos)
    if pos[-1] > s[-1]:
        raise Stuck  # the route is too short for the poses
    xy = np.c_[np.interp(pos, s, line[:, 0]), np.interp(pos, s, line[:, 1])]
    yaw = np.interp(pos, s, heading)
    return Poses(np.arange(n) / rate, xy, (yaw + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True, eq=False)
class Drive:
    """The complete route (``split`` per pose) and the extra training poses."""

    route: Poses
    split: np.ndarray
    extra: Poses


def make_drive(g: StreetGraph, cfg, rng: np.random.Generator) -> Drive:
    """The paper's protocol: ``drive_poses`` poses, the last ``test_poses`` of them
    a test stretch on streets the first part never drives.

    The test walk leaves a junction and the training walk leaves it the other
    way on streets the test walk does not use. Where a junction cannot hold
    both (the training walk is shut in, or keeps driving the same few
    streets), another junction is tried; the drive that drives the most
    distinct street is kept, so every city yields a drive."""
    n_test, n_all = cfg.test_poses, cfg.drive_poses
    n_train = n_all - n_test
    if n_train < 1 or n_test < 1:
        raise CvgraphError("synthcity: need 0 < test_poses < drive_poses")
    candidates = [n for n in g.interior_nodes(60.0) if len(g.neighbours(n)) >= 3]
    if not candidates:
        candidates = [n for n in range(len(g.nodes)) if len(g.neighbours(n)) >= 2]
    if not candidates:
        raise CvgraphError(
            f"synthcity: a {cfg.size_m:.0f} m city has too few streets; "
            "use size_m ≥ 400"
        )
    best = None
    for attempt in range(41):
        # The last attempt, if nothing held, lets the training walk share streets.
        share = attempt == 40 and best is None
        junction = int(candidates[rng.integers(len(candidates))])
        try:
            found = _route(g, junction, n_train, n_test, cfg.image_rate, rng, share)
        except Stuck:
            continue
        if best is None or found[2] > best[2]:
            best = found
        if found[2] > 0.8:
            break
    if best is None:
        raise CvgraphError("synthcity: the streets cannot hold a drive (too few?)")
    route, test_walk, _ = best
    if cfg.split == "paper":
        split = np.array(["train"] * n_train + ["test"] * n_test)
    else:
        block = np.arange(n_all) // cfg.interleave_block
        split = np.where(block % 3 == 2, "test", "train")
    banned = frozenset(test_walk.edges) if cfg.split == "paper" else frozenset()
    extra = _extra(g, route.xy[split == "test"], cfg, rng, banned)
    return Drive(route, split, extra)


def _route(g, junction, n_train, n_test, rate, rng, share=False):
    """The drive through ``junction``: ``(poses, test walk, share of its street
    length driven once)``; raises ``Stuck`` where the junction cannot hold it."""
    metres = 2.6 * 12.0 / rate  # generous: poses are at most 2.4 m apart
    test_walk = _walk(g, junction, n_test * metres / 2.4 * 1.1, rng)
    banned = frozenset() if share else frozenset(test_walk.edges)
    # The drive arrives along the training walk's first street, reversed, and
    # leaves along the test walk's: the training walk starts as if it had
    # arrived against the test walk's direction, which bounds that turn.
    away = g.heading(test_walk.edges[0], junction) + np.pi
    train_walk = _walk(g, junction, n_train * metres / 2.4 * 1.1, rng, banned, away)
    edges = train_walk.edges + test_walk.edges
    distinct = sum(g.length(e) for e in set(edges))
    walk = Walk(
        train_walk.reversed().nodes + test_walk.nodes[1:],
        train_walk.reversed().edges + test_walk.edges,
    )
    line, starts = _polyline(g, walk)
    at = starts[len(train_walk.nodes) - 1]  # the junction
    # Sample the test stretch forwards from the junction and the training part
    # backwards from it, so the two meet there on one smooth line.
    test = _sample(line[at:], n_test + 1, rate, rng)
    back = _sample(line[: at + 1][::-1], n_train + 1, rate, rng)
    xy = np.vstack([back.xy[:0:-1], test.xy[:-1]])
    yaw = np.r_[(back.yaw[:0:-1] + np.pi), test.yaw[:-1]]
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    route = Poses(np.arange(len(xy)) / rate, xy, yaw)
    return route, test_walk, distinct / sum(g.length(e) for e in edges)


def _extra(g: StreetGraph, test_xy, cfg, rng, banned) -> Poses:
    """``extra_poses`` training-only poses on walks that avoid the test
    streets, each at least ``extra_min_distance`` from every test pose."""
    if cfg.extra_poses == 0:
        return Poses(np.zeros(0), np.zeros((0, 2)), np.zeros(0))
    tree = cKDTree(test_xy)
    xs, yaws = [], []
    have, tries = 0, 0
    starts = [n for n in range(len(g.nodes)) if g.neighbours(n)]
    while have < cfg.extra_poses and tries < 400:
        tries += 1
        start = starts[rng.integers(len(starts))]
        try:
            walk = _walk(g, start, 1500.0, rng, banned=banned)
        except Stuck:
            continue
        line, _ = _polyline(g, walk)
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        poses = _sample(line, int(length / 2.5), cfg.image_rate, rng)
        far = tree.query(poses.xy)[0] >= cfg.extra_min_distance
        xs.append(poses.xy[far])
        yaws.append(poses.yaw[far])
        have += int(far.sum())
    if have < cfg.extra_poses:
        raise CvgraphError(
            f"synthcity: only {have} of {cfg.extra_poses} extra training poses fit "
            f"at least {cfg.extra_min_distance:.0f} m from the test drive; lower "
            "synthcity.extra_poses or synthcity.extra_min_distance"
        )
    xy = np.vstack(xs)[: cfg.extra_poses]
    yaw = np.concatenate(yaws)[: cfg.extra_poses]
    return Poses(np.arange(len(xy)) / cfg.image_rate, xy, yaw)
