"""The districts of the varied city: what each sets (lots, setbacks, heights,
materials, windows, shop fronts, trees), the material families facade and
roof colours are drawn from, and the district map of a city."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Facade material families in OpenCV HSV (H 0–180, S and V 0–255): ranges.
FAMILIES = {
    "brick": ((3, 12), (120, 190), (105, 165)),
    "sandstone": ((14, 24), (60, 120), (165, 225)),
    "plaster": ((0, 180), (30, 95), (185, 240)),
    "concrete": ((10, 30), (0, 25), (110, 200)),
    "white": ((0, 180), (0, 15), (212, 245)),
    "glass": ((60, 125), (40, 150), (75, 160)),
    "accent": ((0, 180), (140, 230), (120, 220)),
    "dark": ((0, 180), (0, 40), (45, 90)),
}
ROOF_FAMILIES = {
    "gravel": ((0, 180), (0, 20), (95, 160)),
    "tar": ((0, 180), (0, 25), (40, 70)),
    "tiles": ((3, 10), (140, 200), (115, 170)),
    "green": ((35, 50), (80, 140), (80, 130)),
    "metal": ((0, 180), (0, 12), (195, 235)),
}
WINDOWS = np.array(  # RGB: dark, blue-grey, green-tinted, sky-reflecting, black
    [[40, 55, 75], [70, 90, 115], [60, 95, 90], [150, 180, 210], [25, 28, 32]],
    np.float32,
)


@dataclass(frozen=True)
class District:
    """What a district looks like; ranges are drawn per lot or building."""

    name: str
    lot_width: tuple[float, float]  # m along the street
    depth: tuple[float, float]  # m from the street, per block
    setback: tuple[float, float]  # m
    height: float  # median building height, m
    height_spread: float  # σ of log height
    palette: dict[str, float]  # facade family -> weight
    roofs: dict[str, float]  # roof family when the roof is not the facade's
    p_park: float  # share of blocks that are parks
    p_lot_green: float
    p_lot_parking: float
    p_shopfront: float
    street_trees: float  # probability that a street is tree-lined here
    asphalt: float  # grey level of its roads


DISTRICTS = {
    "downtown": District(
        "downtown",
        (24, 48),
        (30, 60),
        (0.5, 1.5),
        42.0,
        0.5,
        {
            "glass": 0.35,
            "concrete": 0.25,
            "dark": 0.15,
            "white": 0.1,
            "sandstone": 0.15,
        },
        {"gravel": 0.5, "tar": 0.3, "metal": 0.2},
        0.04,
        0.02,
        0.04,
        0.6,
        0.25,
        58.0,
    ),
    "commercial": District(
        "commercial",
        (20, 40),
        (20, 35),
        (0.5, 2.5),
        20.0,
        0.4,
        {
            "concrete": 0.2,
            "plaster": 0.25,
            "white": 0.1,
            "glass": 0.15,
            "brick": 0.2,
            "accent": 0.1,
        },
        {"gravel": 0.5, "tar": 0.3, "metal": 0.2},
        0.05,
        0.04,
        0.08,
        0.7,
        0.35,
        64.0,
    ),
    "oldtown": District(
        "oldtown",
        (10, 18),
        (15, 25),
        (0.0, 1.0),
        14.0,
        0.25,
        {"brick": 0.35, "plaster": 0.3, "sandstone": 0.25, "white": 0.1},
        {"tiles": 0.7, "gravel": 0.2, "green": 0.1},
        0.06,
        0.04,
        0.02,
        0.5,
        0.3,
        70.0,
    ),
    "residential": District(
        "residential",
        (12, 22),
        (10, 16),
        (2.0, 5.0),
        9.0,
        0.35,
        {
            "plaster": 0.35,
            "brick": 0.2,
            "sandstone": 0.2,
            "white": 0.15,
            "concrete": 0.1,
        },
        {"tiles": 0.5, "gravel": 0.2, "tar": 0.15, "green": 0.15},
        0.1,
        0.08,
        0.03,
        0.08,
        0.7,
        66.0,
    ),
    "industrial": District(
        "industrial",
        (35, 70),
        (25, 50),
        (3.0, 6.0),
        9.0,
        0.3,
        {"concrete": 0.35, "white": 0.15, "dark": 0.1, "brick": 0.2, "accent": 0.2},
        {"metal": 0.5, "gravel": 0.3, "tar": 0.2},
        0.03,
        0.04,
        0.15,
        0.0,
        0.1,
        74.0,
    ),
}
SECOND = ("oldtown", "residential", "commercial", "industrial", "commercial", "oldtown")


def hsv_colour(rng: np.random.Generator, families: dict, weights: dict) -> np.ndarray:
    names = list(weights)
    p = np.array([weights[k] for k in names])
    fam = families[names[rng.choice(len(names), p=p / p.sum())]]
    hsv = np.array(
        [[[rng.uniform(*fam[0]), rng.uniform(*fam[1]), rng.uniform(*fam[2])]]]
    )
    rgb = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB)
    return rgb[0, 0].astype(np.float32)


def district_map(rng: np.random.Generator, n: int) -> tuple[np.ndarray, list[District]]:
    """A district index per pixel (Voronoi cells of a few centres, their
    borders roughened by a smooth random field), and the districts."""
    k = int(rng.integers(4, 7))
    centres = rng.uniform(0.1 * n, 0.9 * n, (k, 2))
    centres[0] = rng.uniform(0.35 * n, 0.65 * n, 2)  # downtown near the middle
    kinds = [DISTRICTS["downtown"]] + [
        DISTRICTS[SECOND[int(i)]] for i in rng.integers(0, len(SECOND), k - 1)
    ]
    coarse = cv2.resize(
        rng.normal(0, 1, (12, 12, k)).astype(np.float32),
        (n, n),
        interpolation=cv2.INTER_CUBIC,
    )
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32) + 0.5
    d = np.stack(
        [np.hypot(xx - c[0], yy - c[1]) for c in centres], axis=-1
    ) + 60.0 * coarse.reshape(n, n, k)
    return d.argmin(axis=-1).astype(np.int8), kinds
