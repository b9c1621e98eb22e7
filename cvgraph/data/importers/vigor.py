"""``vigor``: VIGOR's panoramas and satellite tiles, geotagged in their names.

::

    ROOT/<City>/panorama/<id>,<lat>,<lon>,.jpg
    ROOT/<City>/satellite/satellite_<lat>_<lon>.png
    ROOT/splits/<City>/satellite_list.txt                 (one tile a line)
    ROOT/splits/<City>/same_area_balanced_train.txt       (and _test.txt)
        <panorama> then 4 × (<satellite> <dy> <dx>): the positive, then
        three semi-positives

No drive: pairs for training and recall. Each city keeps its own metric
frame (UTM metres from its first panorama); cities are laid side by side
1000 km apart along x so that no two cities' positions mix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CvgraphError
from ..geo import latlon_to_local
from .writer import Imported, tile_rows

CITY_SPACING_M = 1_000_000.0
SPLITS = {
    "same_area_balanced_train.txt": "train",
    "same_area_balanced_test.txt": "test",
}


def _pano_latlon(name: str, where: str) -> tuple[float, float]:
    parts = name.split(",")
    try:
        return float(parts[1]), float(parts[2])
    except (IndexError, ValueError):
        raise CvgraphError(f"{where}: '{name}' is not <id>,<lat>,<lon>,.jpg") from None


def _sat_latlon(name: str, where: str) -> tuple[float, float]:
    stem = name.removesuffix(".png")
    parts = stem.split("_")
    try:
        if parts[0] != "satellite" or len(parts) != 3:
            raise ValueError
        return float(parts[1]), float(parts[2])
    except ValueError:
        raise CvgraphError(
            f"{where}: '{name}' is not satellite_<lat>_<lon>.png"
        ) from None


def read_vigor(root, cfg) -> Imported:
    """Parse the cities of ``root`` (``cfg.cities``, or every city with splits)."""
    root = Path(root)
    split_root = root / "splits"
    if not split_root.is_dir():
        raise CvgraphError(f"{split_root}: not found (not the VIGOR layout?)")
    cities = cfg.cities or sorted(p.name for p in split_root.iterdir() if p.is_dir())
    if not cities:
        raise CvgraphError(f"{split_root}: no city folders")
    pano_rows, sat_rows, semi, notes = [], [], [], {}
    pose_xy, sat_xy = [], []
    for c, city in enumerate(cities):
        first_pano, first_sat = len(pano_rows), len(sat_rows)
        sat_list = split_root / city / "satellite_list.txt"
        if not sat_list.is_file():
            raise CvgraphError(f"{sat_list}: file not found")
        sats = [s.strip() for s in sat_list.read_text().splitlines() if s.strip()]
        index = {}
        for s in sats:
            index[s] = len(sat_rows)
            sat_rows.append((city, s, *_sat_latlon(s, str(sat_list))))
        for fname, split in SPLITS.items():
            path = split_root / city / fname
            if not path.is_file():
                raise CvgraphError(f"{path}: file not found")
            for i, line in enumerate(path.read_text().splitlines(), start=1):
                parts = line.split()
                if not parts:
                    continue
                where = f"{path} line {i}"
                if len(parts) != 13:
                    raise CvgraphError(
                        f"{where}: {len(parts)} fields, expected a panorama and "
                        "4 × (satellite dy dx)"
                    )
                tiles = parts[1::3]
                for t in tiles:
                    if t not in index:
                        raise CvgraphError(f"{where}: '{t}' is not in {sat_list}")
                pano_rows.append(
                    (city, parts[0], *_pano_latlon(parts[0], where), split)
                )
                semi.append([index[t] for t in tiles])
        if len(pano_rows) == first_pano:
            raise CvgraphError(f"{split_root / city}: no panoramas in its split files")
        # The city's own metric frame: UTM metres from its first panorama,
        # shifted along x past the cities before it.
        panos, city_sats = pano_rows[first_pano:], sat_rows[first_sat:]
        origin = {"lat": panos[0][2], "lon": panos[0][3]}
        offset = np.array([c * CITY_SPACING_M, 0.0])
        for rows, out in ((panos, pose_xy), (city_sats, sat_xy)):
            lat, lon = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
            xy, _ = latlon_to_local(lat, lon, origin, split_root / city)
            out.append(xy + offset)
        notes[city] = {"origin": origin, "x_offset_m": c * CITY_SPACING_M}
    n = len(pano_rows)
    pose_xy, sat_xy = np.concatenate(pose_xy), np.concatenate(sat_xy)
    ground = [root / r[0] / "panorama" / r[1] for r in pano_rows]
    aerial = [root / r[0] / "satellite" / r[1] for r in sat_rows]
    for path in (*ground, *aerial):
        if not path.is_file():
            raise CvgraphError(f"{path}: file not found")
    semi = np.array(semi)
    ids = np.arange(n)
    poses = {
        "id": ids,
        "t": ids.astype(float),  # no drive: the row order, not a time
        "x": pose_xy[:, 0],
        "y": pose_xy[:, 1],
        "z": np.full(n, 2.0),
        "yaw": np.zeros(n),  # panoramas are centred on north in VIGOR
        "split": np.array([r[4] for r in pano_rows]),
        "aerial_id": semi[:, 0],
    }
    tiles = tile_rows({"x": sat_xy[:, 0], "y": sat_xy[:, 1]}, "satellite")
    semi_table = {
        "id": ids,
        **{f"semi_positive_{k}": semi[:, k] for k in (1, 2, 3)},
    }
    sources = {
        "id": ids,
        "city": np.array([r[0] for r in pano_rows]),
        "panorama": np.array([r[1] for r in pano_rows]),
    }
    return Imported(
        name="vigor",
        layout="vigor",
        root=root,
        poses=poses,
        aerial=tiles,
        ground_src=ground,
        aerial_src=aerial,
        ground_variant="pano",
        ground_spec={"fov_deg": 360, "camera_height_m": 2.0},
        aerial_variant="satellite",
        aerial_spec={"pitch_deg": -90.0, "note": "satellite tile, north up"},
        drive=False,
        notes={"cities": notes, "no_drive": "geotagged pairs for training and recall"},
        tables={"semi_positives.csv": semi_table, "sources.csv": sources},
    )
