"""Street networks as graphs: intersections (nodes) joined by streets (edges,
each a dense polyline), for every city style. The drives walk these graphs;
the rasteriser of the varied style draws them.

``grid_streets`` is the regular style: wobbly x- and y-streets crossing on a
grid, a few segments removed. ``varied_streets`` warps an irregular lattice
with a smooth displacement field, bends some streets, removes more segments
(large blocks, dead ends) and cuts diagonal avenues through it.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from ...errors import CvgraphError

STYLES = ("varied", "grid")


@dataclass(frozen=True, eq=False)
class StreetGraph:
    """``nodes (V, 2)`` m; per edge ``ends[e] = (a, b)``, ``lines[e]`` points
    from node a to node b about 1 m apart (both ends included) and
    ``width[e]`` m."""

    nodes: np.ndarray
    ends: list[tuple[int, int]]
    lines: list[np.ndarray]
    width: np.ndarray
    adjacency: dict[int, list[tuple[int, int]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        adj = defaultdict(list)
        for e, (a, b) in enumerate(self.ends):
            adj[a].append((b, e))
            adj[b].append((a, e))
        self.adjacency.update(adj)

    def neighbours(self, node: int) -> list[tuple[int, int]]:
        """``(neighbour, edge)`` pairs of ``node``."""
        return self.adjacency.get(node, [])

    def line(self, e: int, start: int) -> np.ndarray:
        """Edge ``e``'s points, leaving from node ``start``."""
        return self.lines[e] if self.ends[e][0] == start else self.lines[e][::-1]

    def length(self, e: int) -> float:
        return float(np.linalg.norm(np.diff(self.lines[e], axis=0), axis=1).sum())

    def heading(self, e: int, start: int, at_end: bool = False) -> float:
        """Direction (rad) of edge ``e`` leaving ``start`` (or arriving at its
        other end, ``at_end``), from its first or last few metres."""
        pts = self.line(e, start)
        k = min(8, len(pts) - 1)
        d = pts[-1] - pts[-1 - k] if at_end else pts[k] - pts[0]
        return float(np.arctan2(d[1], d[0]))

    def interior_nodes(self, margin: float) -> np.ndarray:
        """Nodes at least ``margin`` m from the bounding box of all nodes."""
        lo, hi = self.nodes.min(0) + margin, self.nodes.max(0) - margin
        inside = ((self.nodes >= lo) & (self.nodes <= hi)).all(axis=1)
        return np.flatnonzero(inside)


def _sampled(points: np.ndarray) -> np.ndarray:
    """A polyline resampled about every metre, both ends kept."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(int(np.ceil(s[-1])), 2) + 1
    at = np.linspace(0.0, s[-1], n)
    return np.c_[np.interp(at, s, points[:, 0]), np.interp(at, s, points[:, 1])]


@dataclass(frozen=True, eq=False)
class Street:
    """A wobbly straight street: ``x = base + amp·sin(2π·y/wave + phase)`` for an
    x-street (constant x), the same with x and y swapped for a y-street."""

    base: float
    amp: float
    wave: float
    phase: float
    width: float

    def at(self, along: np.ndarray) -> np.ndarray:
        return self.base + self.amp * np.sin(2 * np.pi * along / self.wave + self.phase)


def _streets(rng: np.random.Generator, size: float) -> list[Street]:
    out, pos = [], rng.uniform(25, 45)
    while pos < size - 25:
        out.append(
            Street(
                pos,
                rng.uniform(0, 4),
                rng.uniform(300, 900),
                rng.uniform(0, 2 * np.pi),
                rng.uniform(10, 16),
            )
        )
        pos += rng.uniform(70, 140)
    return out


def _removed_segments(rng, nx, ny) -> set:
    removed = set()
    for i in range(1, nx - 1):
        for j in range(ny - 1):
            if rng.random() < 0.08:
                removed.add(("x", i, j))
    for j in range(1, ny - 1):
        for i in range(nx - 1):
            if rng.random() < 0.08:
                removed.add(("y", j, i))
    return removed


@dataclass(frozen=True, eq=False)
class Layout:
    """A city's streets: the graph, and for the grid style the streets and
    removed segments its rasteriser draws from (None for the varied style)."""

    graph: StreetGraph
    grid: tuple[list[Street], list[Street], set] | None = None


def street_layout(style: str, size_m: float, rng: np.random.Generator) -> Layout:
    """The street layout of a city of ``style`` (``varied`` or ``grid``)."""
    n = round(size_m)
    if style == "varied":
        return Layout(varied_streets(rng, n))
    if style != "grid":
        raise CvgraphError(f"synthcity.style: '{style}' is not one of {STYLES}")
    xs, ys = _streets(rng, n), _streets(rng, n)
    removed = _removed_segments(rng, len(xs), len(ys))
    return Layout(grid_streets(xs, ys, removed), (xs, ys, removed))


def grid_streets(x_streets, y_streets, removed: set) -> StreetGraph:
    """The grid style's graph: node ``i * ny + j`` where x-street i meets
    y-street j; edges follow each street's wobble."""
    nx, ny = len(x_streets), len(y_streets)
    nodes = np.zeros((nx * ny, 2))
    for i, sx in enumerate(x_streets):
        for j, sy in enumerate(y_streets):
            x, y = sx.base, sy.base
            for _ in range(8):  # the crossing of two wobbles: a fixed point
                x, y = float(sx.at(np.array(y))), float(sy.at(np.array(x)))
            nodes[i * ny + j] = x, y
    ends, lines, width = [], [], []
    for i, sx in enumerate(x_streets):
        for j in range(ny - 1):
            if ("x", i, j) in removed:
                continue
            a, b = nodes[i * ny + j], nodes[i * ny + j + 1]
            y = np.linspace(a[1], b[1], max(int(abs(b[1] - a[1])), 2) + 1)
            ends.append((i * ny + j, i * ny + j + 1))
            lines.append(np.c_[sx.at(y), y])
            width.append(sx.width)
    for j, sy in enumerate(y_streets):
        for i in range(nx - 1):
            if ("y", j, i) in removed:
                continue
            a, b = nodes[i * ny + j], nodes[(i + 1) * ny + j]
            x = np.linspace(a[0], b[0], max(int(abs(b[0] - a[0])), 2) + 1)
            ends.append((i * ny + j, (i + 1) * ny + j))
            lines.append(np.c_[x, sy.at(x)])
            width.append(sy.width)
    return StreetGraph(nodes, ends, lines, np.array(width))


@dataclass(frozen=True)
class Warp:
    """A smooth displacement field: a sum of plane waves, ``amp`` m each."""

    amp: np.ndarray  # (K,)
    direction: np.ndarray  # (K, 2) unit: the displacement
    wave: np.ndarray  # (K, 2): wave vector, rad / m
    phase: np.ndarray  # (K,)

    @classmethod
    def random(cls, rng: np.random.Generator, k: int = 3) -> Warp:
        amp = rng.uniform(8, 22, k)
        theta = rng.uniform(0, 2 * np.pi, k)
        phi = rng.uniform(0, 2 * np.pi, k)
        length = rng.uniform(450, 1200, k)
        wave = (2 * np.pi / length)[:, None] * np.c_[np.cos(phi), np.sin(phi)]
        return cls(
            amp, np.c_[np.cos(theta), np.sin(theta)], wave, rng.uniform(0, 6.3, k)
        )

    def __call__(self, p: np.ndarray) -> np.ndarray:
        s = np.sin(p @ self.wave.T + self.phase)  # (..., K)
        return p + (s * self.amp) @ self.direction


def _spacing(rng: np.random.Generator, size: float, lo: float, hi: float) -> np.ndarray:
    """Lattice lines across ``size`` m whose spacing drifts smoothly between
    ``lo`` and ``hi`` (districts of small and of large blocks)."""
    out, pos = [], rng.uniform(20, 40)
    level = rng.uniform(0, 1)
    while pos < size - 20:
        out.append(pos)
        level = float(np.clip(level + rng.normal(0, 0.25), 0, 1))
        pos += lo + (hi - lo) * level * rng.uniform(0.8, 1.0)
    return np.array(out)


def varied_streets(rng: np.random.Generator, size: float) -> StreetGraph:
    """A warped irregular lattice with bent streets, diagonal avenues and
    missing segments; street widths per lattice line (avenues wider)."""
    xs, ys = _spacing(rng, size, 55, 150), _spacing(rng, size, 55, 150)
    nx, ny = len(xs), len(ys)
    warp = Warp.random(rng)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)  # (nx, ny, 2)
    nodes = np.clip(warp(grid), 8.0, size - 8.0).reshape(-1, 2)

    def width_of_line() -> float:
        roll = rng.random()
        if roll < 0.15:
            return rng.uniform(18, 24)  # avenue
        if roll < 0.35:
            return rng.uniform(7, 9)  # lane
        return rng.uniform(10, 15)

    col_w = [width_of_line() for _ in range(nx)]
    row_w = [width_of_line() for _ in range(ny)]
    pairs: list[tuple[int, int, float]] = []
    for i in range(nx):
        for j in range(ny - 1):
            border = i in (0, nx - 1)
            if border or rng.random() > 0.12:
                pairs.append((i * ny + j, i * ny + j + 1, col_w[i]))
    for j in range(ny):
        for i in range(nx - 1):
            border = j in (0, ny - 1)
            if border or rng.random() > 0.12:
                pairs.append((i * ny + j, (i + 1) * ny + j, row_w[j]))
    # Diagonal avenues: runs of cell diagonals, corner to corner; a cell holds
    # at most one diagonal, so no two streets cross inside a block.
    used_cells: set[tuple[int, int]] = set()
    for _ in range(int(rng.integers(0, 3))):
        step = 1 if rng.random() < 0.5 else -1
        i = int(rng.integers(0, max(nx - 4, 1)))
        j = int(rng.integers(0, ny - 1)) if step > 0 else int(rng.integers(1, ny))
        w = rng.uniform(16, 22)
        while i < nx - 1 and 0 <= j + step < ny:
            cell = (i, min(j, j + step))
            if cell in used_cells:
                break
            used_cells.add(cell)
            pairs.append((i * ny + j, (i + 1) * ny + j + step, w))
            i, j = i + 1, j + step
    ends, lines, width = [], [], []
    for a, b, w in pairs:
        pa, pb = nodes[a], nodes[b]
        # Lattice edges follow the warp (gently curved); some bend further.
        t = np.linspace(0, 1, 24)[:, None]
        ga, gb = grid.reshape(-1, 2)[a], grid.reshape(-1, 2)[b]
        pts = warp(ga + t * (gb - ga))
        if rng.random() < 0.3:
            normal = np.array([-(pb - pa)[1], (pb - pa)[0]])
            bulge = rng.uniform(-0.12, 0.12) * normal
            pts = pts + 4 * t * (1 - t) * bulge
        pts[0], pts[-1] = pa, pb
        pts = np.clip(pts, 8.0, size - 8.0)
        ends.append((a, b))
        lines.append(_sampled(pts))
        width.append(w)
    return _largest_component(StreetGraph(nodes, ends, lines, np.array(width)))


def _largest_component(g: StreetGraph) -> StreetGraph:
    """Only the edges of the largest connected part (nodes keep their ids)."""
    seen, best = set(), set()
    for start in range(len(g.nodes)):
        if start in seen or not g.neighbours(start):
            continue
        part, stack = {start}, [start]
        while stack:
            for n, _ in g.neighbours(stack.pop()):
                if n not in part:
                    part.add(n)
                    stack.append(n)
        seen |= part
        if len(part) > len(best):
            best = part
    keep = [e for e, (a, _) in enumerate(g.ends) if a in best]
    return StreetGraph(
        g.nodes,
        [g.ends[e] for e in keep],
        [g.lines[e] for e in keep],
        g.width[keep],
    )
