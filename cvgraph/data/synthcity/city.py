"""A seeded procedural city as 1 m/px maps: height, top-down colour, surface kind,
building index and facade normal, plus the street graph the drives follow."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .streets import Layout, StreetGraph

# Surface kinds.
ROAD, SIDEWALK, BUILDING, TREE, GRASS, PARKING, MARKING, WATER, PLAZA = range(9)
# The base colour (RGB) of every kind of ground both city styles paint.
GROUND_COLOURS = {
    ROAD: (62, 62, 66),
    SIDEWALK: (165, 162, 155),
    GRASS: (86, 128, 60),
    PARKING: (95, 95, 98),
    MARKING: (230, 225, 200),
    TREE: (45, 92, 40),
    WATER: (52, 84, 112),
    PLAZA: (192, 180, 160),
}
WINDOW_RGB = np.array([40, 55, 75], np.float32)  # the grid style's one window glass

FACADES = np.array(
    [
        [178, 170, 160],
        [150, 72, 56],
        [206, 190, 160],
        [225, 225, 215],
        [92, 120, 150],
        [60, 70, 85],
        [170, 140, 110],
        [120, 90, 70],
        [200, 160, 120],
        [140, 150, 140],
        [210, 200, 120],
        [110, 110, 120],
    ],
    dtype=np.float32,
)
ROOFS = np.array(
    [
        [70, 70, 75],
        [130, 125, 120],
        [150, 70, 50],
        [90, 110, 80],
        [190, 190, 185],
        [100, 90, 80],
    ],
    dtype=np.float32,
)


@dataclass(frozen=True, eq=False)
class City:
    """The maps, indexed ``[iy, ix]`` with ``x = ix + 0.5``, ``y = iy + 0.5`` metres."""

    size: int
    height: np.ndarray  # float32 m
    colour: np.ndarray  # uint8 RGB, top-down with cast shadows
    kind: np.ndarray  # uint8 surface kind
    building: np.ndarray  # int32 building index, -1 elsewhere
    normal: np.ndarray  # float32 facade normal angle (rad) on building cells
    facade: np.ndarray  # (B, 3) float32 facade colour
    floor_h: np.ndarray  # (B,) floor height m
    win_pitch: np.ndarray  # (B,) window spacing m
    streets: StreetGraph
    # Per building, beyond the grid style's one look: window glass RGB (B, 3),
    # window (width, height) as shares of its pitch and floor (B, 2), and a
    # ground-floor shop front RGB (B, 3), negative where there is none.
    win_colour: np.ndarray | None = None
    win_size: np.ndarray | None = None
    shopfront: np.ndarray | None = None

    def __post_init__(self) -> None:
        b = len(self.facade)
        if self.win_colour is None:
            object.__setattr__(self, "win_colour", np.tile(WINDOW_RGB, (b, 1)))
        if self.win_size is None:
            object.__setattr__(
                self, "win_size", np.tile(np.float32([0.5, 0.45]), (b, 1))
            )
        if self.shopfront is None:
            object.__setattr__(self, "shopfront", np.full((b, 3), -1.0, np.float32))


def build_city(
    layout: Layout,
    size_m: float,
    rng: np.random.Generator,
    roof_matches: float,
    rim_plots: bool = False,
) -> City:
    """The city's maps around its street ``layout`` (``streets.street_layout``);
    the same ``rng`` state gives the same city. ``rim_plots``: the varied
    style's land beyond the outer streets cut into plots (the grid style has
    none)."""
    if layout.grid is None:
        from .varied import build_varied_city

        return build_varied_city(layout.graph, size_m, rng, roof_matches, rim_plots)
    return build_grid_city(layout, size_m, rng, roof_matches)


def cast_shadows(colour: np.ndarray, height: np.ndarray) -> np.ndarray:
    """``colour`` darkened where the sun (south-east, 50° up) is hidden."""
    n = height.shape[0]
    shade = np.ones(height.shape, dtype=np.float32)
    tan_sun = np.tan(np.radians(50))
    for d in range(1, 90):
        dy, dx = round(d * 0.7), round(-d * 0.7)
        src = np.zeros_like(height)
        src[dy:, : n + dx] = height[: n - dy, -dx:]
        shade[src - d * tan_sun > height + 0.5] = 0.6
    return np.clip(colour * shade[..., None], 0, 255).astype(np.uint8)


def facade_normals(building: np.ndarray) -> np.ndarray:
    """The facade normal angle (rad) on building cells: inside to outside."""
    solid = cv2.GaussianBlur((building >= 0).astype(np.float32), (0, 0), 1.5)
    gy, gx = np.gradient(solid)
    return np.arctan2(-gy, -gx).astype(np.float32)


def build_grid_city(
    layout: Layout, size_m: float, rng: np.random.Generator, roof_matches: float
) -> City:
    """The grid style: wobbly streets on a grid, lots in rows, twelve facade
    materials; the hard regime, where many places look alike."""
    n = round(size_m)
    coords = np.arange(n, dtype=np.float64) + 0.5
    xs, ys, removed = layout.grid
    # Street centre positions per row (x-streets) and per column (y-streets).
    xpos = np.stack([s.at(coords) for s in xs], axis=1)  # (n rows, nx)
    ypos = np.stack([s.at(coords) for s in ys], axis=1)  # (n cols, ny)
    X, Y = np.meshgrid(coords, coords)  # X[iy, ix] = x
    cell_i = np.stack([np.searchsorted(xpos[r], coords) for r in range(n)]) - 1
    cell_j = np.stack([np.searchsorted(ypos[c], coords) for c in range(n)]).T - 1

    kind = np.full((n, n), GRASS, dtype=np.uint8)
    road_dist = np.full((n, n), np.inf)
    along = np.zeros((n, n))
    for i, s in enumerate(xs):
        d = np.abs(X - xpos[:, i][:, None])
        keep = np.ones_like(d, dtype=bool)
        for j in range(len(ys) - 1):
            if ("x", i, j) in removed:
                keep &= ~((ypos[:, j][None, :] < Y) & (ypos[:, j + 1][None, :] > Y))
        d = np.where(keep, d - s.width / 2, np.inf)
        closer = d < road_dist
        road_dist = np.where(closer, d, road_dist)
        along = np.where(closer, Y, along)
    for j, s in enumerate(ys):
        d = np.abs(Y - ypos[:, j][None, :])
        keep = np.ones_like(d, dtype=bool)
        for i in range(len(xs) - 1):
            if ("y", j, i) in removed:
                keep &= ~((xpos[:, i][:, None] < X) & (xpos[:, i + 1][:, None] > X))
        d = np.where(keep, d - s.width / 2, np.inf)
        closer = d < road_dist
        road_dist = np.where(closer, d, road_dist)
        along = np.where(closer, X, along)
    road = road_dist < 0
    sidewalk = (road_dist >= 0) & (road_dist < 2.5)
    centre = np.zeros((n, n), dtype=bool)
    for i in range(len(xs)):
        centre |= (np.abs(X - xpos[:, i][:, None]) < 0.5) & road
    for j in range(len(ys)):
        centre |= (np.abs(Y - ypos[:, j][None, :]) < 0.5) & road
    dashed = centre & ((along % 8.0) < 4.0)

    # Lots: split each block's usable width into lots, two rows deep.
    height = np.zeros((n, n), dtype=np.float32)
    building = np.full((n, n), -1, dtype=np.int32)
    lot_kind = np.full((n, n), GRASS, dtype=np.uint8)
    inner = ~road & ~sidewalk
    nxc, nyc = len(xs) + 1, len(ys) + 1
    block = (cell_i + 1) * nyc + (cell_j + 1)
    left = np.take_along_axis(np.c_[np.zeros(n), xpos, np.full(n, n)], cell_i + 1, 1)
    right = np.take_along_axis(np.c_[np.zeros(n), xpos, np.full(n, n)], cell_i + 2, 1)
    bottom = np.take_along_axis(
        np.c_[np.zeros(n), ypos, np.full(n, n)], cell_j.T + 1, 1
    ).T
    top = np.take_along_axis(np.c_[np.zeros(n), ypos, np.full(n, n)], cell_j.T + 2, 1).T
    u = (X - left) / np.maximum(right - left, 1.0)
    v = (Y - bottom) / np.maximum(top - bottom, 1.0)
    width = right - left
    centre_xy = np.array([n * rng.uniform(0.35, 0.65), n * rng.uniform(0.35, 0.65)])
    facade_list, floor_list, pitch_list, roof_list = [], [], [], []
    colour = np.zeros((n, n, 3), dtype=np.float32)
    n_lots = 0
    for b in range(nxc * nyc):
        in_block = inner & (block == b)
        if not in_block.any():
            continue
        park_block = rng.random() < 0.07
        bw = float(np.median(width[in_block]))
        cuts = [0.0]
        while cuts[-1] < 1.0:
            cuts.append(cuts[-1] + rng.uniform(14, 50) / max(bw, 1.0))
        cuts = np.clip(np.array(cuts), 0, 1)
        cuts[-1] = 1.0
        lot_u = np.clip(np.searchsorted(cuts, u[in_block]) - 1, 0, len(cuts) - 2)
        lot_v = (v[in_block] > 0.5).astype(int)
        lot_ids = lot_u * 2 + lot_v
        rr, cc = np.nonzero(in_block)
        for lot in np.unique(lot_ids):
            sel = lot_ids == lot
            r, c = rr[sel], cc[sel]
            roll = rng.random()
            if park_block or roll < 0.12:
                lot_kind[r, c] = GRASS
                continue
            if roll < 0.2:
                lot_kind[r, c] = PARKING
                continue
            # Building footprint: the lot less a setback from its edges.
            lu = (u[r, c] - cuts[lot // 2]) * width[r, c]
            lu2 = (cuts[lot // 2 + 1] - u[r, c]) * width[r, c]
            depth = (top - bottom)[r, c] / 2
            lv = (
                np.where(v[r, c] > 0.5, (v[r, c] - 0.5), v[r, c]) * (top - bottom)[r, c]
            )
            lv2 = depth - lv
            setback = rng.uniform(0.5, 4.0)
            foot = np.minimum(np.minimum(lu, lu2), np.minimum(lv, lv2)) > setback
            if foot.sum() < 30:
                lot_kind[r, c] = GRASS
                continue
            dist = np.hypot(*(np.array([c.mean(), r.mean()]) - centre_xy))
            median_h = 10 + 45 * np.exp(-(dist**2) / (2 * 260.0**2))
            h = float(np.clip(np.exp(rng.normal(np.log(median_h), 0.5)), 4, 120))
            fac = FACADES[rng.integers(len(FACADES))] * rng.uniform(0.85, 1.1)
            if rng.random() < roof_matches:
                roof = fac * rng.uniform(0.75, 0.95)
            else:
                roof = ROOFS[rng.integers(len(ROOFS))]
            lot_kind[r, c] = GRASS
            fr, fc = r[foot], c[foot]
            height[fr, fc] = h
            building[fr, fc] = n_lots
            colour[fr, fc] = roof
            facade_list.append(fac)
            floor_list.append(rng.uniform(3.0, 4.2))
            pitch_list.append(rng.uniform(2.5, 4.0))
            roof_list.append(roof)
            n_lots += 1

    kind = lot_kind.copy()
    kind[road] = ROAD
    kind[sidewalk] = SIDEWALK
    kind[dashed] = MARKING
    kind[building >= 0] = BUILDING
    # Trees in parks and green lots, and along some sidewalks.
    grass = kind == GRASS
    tree_mask = np.zeros((n, n), dtype=np.uint8)
    gr, gc = np.nonzero(grass)
    if gr.size:
        pick = rng.choice(gr.size, size=gr.size // 60, replace=False)
        for k in pick:
            cv2.circle(
                tree_mask, (int(gc[k]), int(gr[k])), int(rng.integers(2, 5)), 1, -1
            )
    sr, sc = np.nonzero(sidewalk & (rng.random((n, n)) < 0.004))
    for r, c in zip(sr, sc, strict=True):
        cv2.circle(tree_mask, (int(c), int(r)), 2, 1, -1)
    trees = (tree_mask > 0) & (kind != BUILDING) & (kind != ROAD) & (kind != MARKING)
    kind[trees] = TREE
    tree_h = cv2.GaussianBlur(trees.astype(np.float32), (0, 0), 1.2) * 14
    height = np.where(
        trees, np.maximum(tree_h, 4.0) + rng.uniform(0, 3, (n, n)), height
    )
    height = height.astype(np.float32)

    noise = rng.normal(0, 1, (n, n)).astype(np.float32)
    for k in (ROAD, SIDEWALK, GRASS, PARKING, MARKING, TREE):
        colour[kind == k] = np.array(GROUND_COLOURS[k], np.float32)
    colour *= (1 + 0.06 * noise)[..., None]
    park_lines = (kind == PARKING) & ((X % 3.0) < 0.6)
    colour[park_lines] = (200, 200, 200)
    colour = cast_shadows(colour, height)
    normal = facade_normals(building)

    return City(
        n,
        height,
        colour,
        kind,
        building,
        normal,
        np.array(facade_list, np.float32).reshape(-1, 3),
        np.array(floor_list, np.float32),
        np.array(pitch_list, np.float32),
        layout.graph,
    )
