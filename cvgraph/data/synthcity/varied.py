"""The varied city style: districts of their own character on a warped,
irregular street network.

Streets come from ``streets.varied_streets`` and are drawn by their polylines
(avenues with a planted median). Blocks are what the streets enclose; each is
cut into lots along its frontage (Voronoi cells of seeds placed around the
block), and a lot holds a building (set back from its edges, some around a
courtyard), a small park, a parking lot or a paved square. Districts —
downtown, commercial, old town, residential, industrial — set lot sizes,
setbacks, building heights, facade materials (drawn as continuous colours
from plausible families: brick, sandstone, plaster, concrete, white, glass),
roofs, window styles, shop fronts and street trees. A river may cross the
city, streets bridging it; a few landmark towers rise downtown.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .city import (
    BUILDING,
    GRASS,
    GROUND_COLOURS,
    MARKING,
    PARKING,
    PLAZA,
    ROAD,
    SIDEWALK,
    TREE,
    WATER,
    City,
    cast_shadows,
    facade_normals,
)
from .districts import (
    DISTRICTS,
    FAMILIES,
    ROOF_FAMILIES,
    WINDOWS,
    district_map,
    hsv_colour,
)
from .streets import StreetGraph


def _draw(canvas: np.ndarray, line: np.ndarray, value, thickness: int) -> None:
    pts = np.round(line - 0.5).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(canvas, [pts], False, value, thickness=max(int(thickness), 1))


def _roads(g: StreetGraph, n: int, districts, kinds, rng):
    """Road, centre-line, median masks and the road colour."""
    road = np.zeros((n, n), np.uint8)
    marks = np.zeros((n, n), np.uint8)
    median = np.zeros((n, n), np.uint8)
    tone = np.zeros((n, n), np.float32)
    for line, width in zip(g.lines, g.width, strict=True):
        mid = np.clip(line[len(line) // 2].astype(int), 0, n - 1)
        grey = kinds[districts[mid[1], mid[0]]].asphalt + rng.uniform(-6, 6)
        before = road.copy()
        _draw(road, line, 1, round(width))
        tone[(road > 0) & (before == 0)] = grey
        if width >= 17:
            _draw(median, line, 1, 3)
        elif width >= 10:
            for s in range(0, len(line) - 4, 8):  # dashes 4 m on, 4 m off
                _draw(marks, line[s : s + 5], 1, 1)
    road_mask = road > 0
    tone[road_mask & (tone == 0)] = 64.0
    return road_mask, marks > 0, median > 0, tone


def _river(rng: np.random.Generator, n: int) -> np.ndarray:
    """A river across the city (with probability 0.7), else nothing."""
    water = np.zeros((n, n), bool)
    if rng.random() > 0.7:
        return water
    along = np.arange(n) + 0.5
    centre = rng.uniform(0.2, 0.8) * n + rng.uniform(40, 110) * np.sin(
        2 * np.pi * along / rng.uniform(600, 1400) + rng.uniform(0, 6.3)
    )
    half = rng.uniform(16, 28)
    across = np.arange(n)[None, :] + 0.5
    band = np.abs(across - centre[:, None]) < half  # [along, across]
    return band.T if rng.random() < 0.5 else band


def _lots(blocks, n_blocks, inset, districts, kinds, rng):
    """A lot index per pixel (−1 outside lots), each lot's district and how
    deep its buildings reach from the street, and the blocks that are parks."""
    lot = np.full(blocks.shape, -1, np.int32)
    lot_district, lot_depth, park_blocks = [], [], []
    index = np.argsort(blocks, axis=None, kind="stable")
    counts = np.bincount(blocks.ravel(), minlength=n_blocks)
    bounds = np.r_[0, np.cumsum(counts)]
    for b in range(1, n_blocks):
        flat = index[bounds[b] : bounds[b + 1]]
        if flat.size < 120:
            continue  # a traffic island
        r, c = np.unravel_index(flat, blocks.shape)
        dist = kinds[districts[int(np.median(r)), int(np.median(c))]]
        if rng.random() < 0.3:  # mixed use: a block of another character
            dist = DISTRICTS[list(DISTRICTS)[int(rng.integers(len(DISTRICTS)))]]
        if rng.random() < dist.p_park:
            park_blocks.append(b)
            continue
        depth = rng.uniform(*dist.depth)
        d_in = inset[r, c]
        ring = np.abs(d_in - depth / 2) < 0.8
        if ring.sum() < 4:
            ring = d_in >= 0.5 * d_in.max()
        cy, cx = r.mean(), c.mean()
        order = np.argsort(np.arctan2(r[ring] - cy, c[ring] - cx))
        pr, pc = r[ring][order], c[ring][order]
        step = np.hypot(np.diff(pr, append=pr[:1]), np.diff(pc, append=pc[:1]))
        arc = np.r_[0.0, np.cumsum(step)[:-1]]
        # The ring is about 1.6 px thick: scale its zigzag to the perimeter.
        arc *= (ring.sum() / 1.6) / max(float(step.sum()), 1.0)
        width = rng.uniform(*dist.lot_width)
        slots = np.floor((arc + rng.uniform(0, width)) / width)
        seeds = []
        for s in np.unique(slots):
            pick = np.flatnonzero(slots == s)
            seeds.append((pr[pick].mean(), pc[pick].mean()))
        seeds = np.array(seeds)
        _, nearest = cKDTree(seeds).query(np.c_[r, c])
        lot[r, c] = len(lot_district) + nearest
        lot_district.extend([dist] * len(seeds))
        lot_depth.extend([depth] * len(seeds))
    return lot, lot_district, np.array(lot_depth), park_blocks


def _rim_blocks(blocks: np.ndarray) -> np.ndarray:
    """The labels of the blocks touching the map's edge (beyond the outer
    streets), 0 (not a block) left out."""
    edge = np.unique(np.r_[blocks[0], blocks[-1], blocks[:, 0], blocks[:, -1]])
    return edge[edge > 0]


def _rim_cuts(streets: StreetGraph, inner: np.ndarray) -> np.ndarray:
    """Paths 3 m wide that cut the land beyond the outer streets (the blocks
    touching the map's edge) into plots, each the part of it nearest one
    street junction (mostly the outer ones), so that each plot gets a
    district, park roll and lot depth of its own instead of one for the
    whole rim."""
    _, blocks = cv2.connectedComponents(inner.astype(np.uint8), connectivity=4)
    rim = np.isin(blocks, _rim_blocks(blocks))
    r, c = np.nonzero(rim)
    nearest = np.full(inner.shape, -1, np.int32)
    nearest[r, c] = cKDTree(streets.nodes).query(np.c_[c, r])[1]
    # A pixel whose right or lower neighbour is nearer another junction: the
    # set separates the plots under 4-connectivity; widened to a path.
    cut = np.zeros(inner.shape, bool)
    cut[:, :-1] |= (nearest[:, :-1] != nearest[:, 1:]) & rim[:, :-1] & rim[:, 1:]
    cut[:-1] |= (nearest[:-1] != nearest[1:]) & rim[:-1] & rim[1:]
    return cv2.dilate(cut.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def build_varied_city(
    streets: StreetGraph,
    size_m: float,
    rng: np.random.Generator,
    roof_matches: float,
    rim_plots: bool = False,
) -> City:
    """A varied city around ``streets``; the same ``rng`` state gives the same
    city. ``rim_plots`` cuts the land beyond the outer streets into plots
    (``_rim_cuts``)."""
    n = round(size_m)
    districts, kinds = district_map(rng, n)
    road, marks, median, tone = _roads(streets, n, districts, kinds, rng)
    water = _river(rng, n) & ~road
    to_road = cv2.distanceTransform((~road).astype(np.uint8), cv2.DIST_L2, 5)
    sidewalk = ~road & ~water & (to_road <= 2.5)
    inner = ~road & ~sidewalk & ~water & ~median
    if rim_plots:
        inner &= ~_rim_cuts(streets, inner)
    n_blocks, blocks = cv2.connectedComponents(inner.astype(np.uint8), connectivity=4)
    inset = cv2.distanceTransform(inner.astype(np.uint8), cv2.DIST_L2, 5)
    lot, lot_district, lot_depth, park_blocks = _lots(
        blocks, n_blocks, inset, districts, kinds, rng
    )

    # Distance to the edge of one's own lot: footprints are lots less setbacks.
    edge = lot < 0
    for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
        edge |= np.roll(lot, shift, axis=axis) != lot
    to_edge = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 5)

    kind = np.full((n, n), GRASS, np.uint8)
    colour = np.zeros((n, n, 3), np.float32)
    height = np.zeros((n, n), np.float32)
    building = np.full((n, n), -1, np.int32)
    looks = _buildings(
        lot,
        lot_district,
        lot_depth,
        inset,
        to_edge,
        kind,
        colour,
        height,
        building,
        roof_matches,
        rng,
    )

    # Surfaces, then trees in parks, on green lots and along tree-lined streets.
    kind[sidewalk] = SIDEWALK
    kind[road] = ROAD
    kind[marks & road] = MARKING
    kind[water] = WATER
    kind[median & ~road] = GRASS
    park = np.isin(blocks, park_blocks) & inner
    if park_blocks and rng.random() < 0.5:  # one park block is a paved square
        # Never the land beyond the outer streets (a block on the map's edge):
        # paved, it made a kilometre of edge road look alike (generator 4).
        rim = _rim_blocks(blocks)
        inland = [b for b in park_blocks if b not in rim]
        square = np.isin(blocks, inland[:1]) & inner
        kind[square] = PLAZA
        park &= ~square
    noise = rng.normal(0, 1, (n, n)).astype(np.float32)
    for k in (SIDEWALK, GRASS, PARKING, MARKING, WATER, PLAZA):
        colour[kind == k] = np.array(GROUND_COLOURS[k], np.float32)
    colour[kind == ROAD] = tone[kind == ROAD][:, None]
    tree_mask = _trees(streets, kind, park | median, districts, kinds, rng, n)
    trees = (tree_mask > 0) & np.isin(kind, [GRASS, SIDEWALK, PARKING, PLAZA])
    kind[trees] = TREE
    leaf = cv2.GaussianBlur(
        rng.normal(0, 1, (n // 8 + 1, n // 8 + 1)).astype(np.float32), (0, 0), 1.0
    )
    leaf = cv2.resize(leaf, (n, n), interpolation=cv2.INTER_NEAREST)
    tree_rgb = np.stack([42 + 10 * leaf, 92 + 14 * leaf, 40 + 6 * leaf], axis=-1)
    colour[trees] = tree_rgb[trees]
    tree_h = cv2.GaussianBlur(trees.astype(np.float32), (0, 0), 1.2) * 16
    height = np.where(
        trees, np.maximum(tree_h, 4.0) + rng.uniform(0, 4, (n, n)), height
    ).astype(np.float32)
    colour *= (1 + 0.06 * noise)[..., None]
    park_lines = (kind == PARKING) & ((np.arange(n)[None, :] % 3) == 0)
    colour[park_lines] = (200, 200, 200)
    colour = cast_shadows(colour, height)
    return City(
        n,
        height,
        colour,
        kind,
        building,
        facade_normals(building),
        looks["facade"],
        looks["floor_h"],
        looks["win_pitch"],
        streets,
        win_colour=looks["win_colour"],
        win_size=looks["win_size"],
        shopfront=looks["shopfront"],
    )


def _buildings(
    lot,
    lot_district,
    lot_depth,
    inset,
    to_edge,
    kind,
    colour,
    height,
    building,
    roof_matches,
    rng,
) -> dict[str, np.ndarray]:
    """Fill each lot: grass, parking, or a building set back from the lot's
    edges (some around a courtyard, a few landmark towers downtown), drawn
    into ``kind``, ``colour`` (roofs), ``height`` and ``building`` in place;
    returns the buildings' looks (facade, floors, windows, shop fronts)."""
    n_lots = len(lot_district)
    flat = np.flatnonzero(lot >= 0)
    order = np.argsort(lot.ravel()[flat], kind="stable")
    flat = flat[order]
    bounds = np.r_[0, np.cumsum(np.bincount(lot.ravel()[flat], minlength=n_lots))]
    facade, floor_h, win_pitch, win_colour, win_size, shop = [], [], [], [], [], []
    downtown = [i for i, d in enumerate(lot_district) if d.name == "downtown"]
    landmarks = set(rng.choice(downtown, size=min(3, len(downtown)), replace=False))
    for i in range(n_lots):
        cells = flat[bounds[i] : bounds[i + 1]]
        if cells.size == 0:
            continue
        r, c = np.unravel_index(cells, lot.shape)
        d = lot_district[i]
        roll = rng.random()
        if roll < d.p_lot_green:
            continue  # grass (trees come later)
        if roll < d.p_lot_green + d.p_lot_parking:
            kind[r, c] = PARKING
            continue
        setback = rng.uniform(*d.setback)
        depth_in = to_edge[r, c]
        # Set back from the lot's edges, no deeper than the block's frontage.
        foot = (depth_in > setback) & (inset[r, c] <= setback + lot_depth[i])
        if depth_in.max() > setback + 22 and rng.random() < 0.5:
            foot &= depth_in < setback + rng.uniform(9, 14)  # around a courtyard
        if foot.sum() < 30:
            continue
        fr, fc = r[foot], c[foot]
        h = float(
            np.clip(np.exp(rng.normal(np.log(d.height), d.height_spread)), 3.5, 110)
        )
        fam = d.palette
        if i in landmarks and foot.sum() > 300:
            h, fam = rng.uniform(120, 180), {"glass": 0.6, "dark": 0.2, "white": 0.2}
        fac = hsv_colour(rng, FAMILIES, fam)
        if rng.random() < roof_matches:
            roof = fac * rng.uniform(0.75, 0.95)
        else:
            roof = hsv_colour(rng, ROOF_FAMILIES, d.roofs)
        b = len(facade)
        height[fr, fc] = h
        building[fr, fc] = b
        kind[fr, fc] = BUILDING
        colour[fr, fc] = roof
        # Rooftop plant on big roofs: a lighter box in the middle, a little higher.
        core = depth_in[foot] > setback + 9
        if core.sum() > 40 and rng.random() < 0.6:
            height[fr[core], fc[core]] = h + rng.uniform(1.5, 4.0)
            colour[fr[core], fc[core]] = np.clip(roof * rng.uniform(1.1, 1.35), 0, 255)
        facade.append(fac)
        floor_h.append(rng.uniform(3.0, 4.4) if d.name != "industrial" else 6.0)
        win_pitch.append(rng.uniform(2.2, 4.5))
        glass = fam.get("glass", 0) >= 0.6 or (
            d.name == "downtown" and rng.random() < 0.3
        )
        win_colour.append(WINDOWS[rng.integers(len(WINDOWS))])
        if glass:
            win_size.append((0.9, 0.85))  # curtain wall: mullions only
        elif d.name == "industrial":
            win_size.append((0.3, 0.2) if rng.random() < 0.5 else (0.0, 0.0))
        else:
            win_size.append((rng.uniform(0.35, 0.65), rng.uniform(0.35, 0.55)))
        shop.append(
            hsv_colour(rng, FAMILIES, {"plaster": 0.5, "dark": 0.3, "glass": 0.2})
            if rng.random() < d.p_shopfront
            else np.full(3, -1.0, np.float32)
        )

    return {
        "facade": np.array(facade, np.float32).reshape(-1, 3),
        "floor_h": np.array(floor_h, np.float32),
        "win_pitch": np.array(win_pitch, np.float32),
        "win_colour": np.array(win_colour, np.float32).reshape(-1, 3),
        "win_size": np.array(win_size, np.float32).reshape(-1, 2),
        "shopfront": np.array(shop, np.float32).reshape(-1, 3),
    }


def _trees(g, kind, green, districts, kinds, rng, n) -> np.ndarray:
    """Tree crowns: dense in parks and medians, sparse on green lots, and in
    rows along the sidewalks of tree-lined streets."""
    mask = np.zeros((n, n), np.uint8)
    gr, gc = np.nonzero(green & (kind == GRASS))
    if gr.size:
        for k in rng.choice(gr.size, size=gr.size // 45, replace=False):
            cv2.circle(mask, (int(gc[k]), int(gr[k])), int(rng.integers(2, 5)), 1, -1)
    lr, lc = np.nonzero(~green & (kind == GRASS))
    if lr.size:
        for k in rng.choice(lr.size, size=lr.size // 150, replace=False):
            cv2.circle(mask, (int(lc[k]), int(lr[k])), int(rng.integers(2, 4)), 1, -1)
    for line, width in zip(g.lines, g.width, strict=True):
        mid = np.clip(line[len(line) // 2].astype(int), 0, n - 1)
        if rng.random() > kinds[districts[mid[1], mid[0]]].street_trees or width < 12:
            continue  # not tree-lined, or too narrow for trees
        tangent = np.gradient(line, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
        normal = np.c_[-tangent[:, 1], tangent[:, 0]]
        spacing = int(rng.integers(14, 21))
        radius = int(rng.integers(1, 3))
        for side in (-1, 1):
            spots = line + side * (width / 2 + 2.0) * normal
            for p in spots[spacing // 2 :: spacing]:
                cv2.circle(mask, (int(p[0]), int(p[1])), radius, 1, -1)
    return mask
