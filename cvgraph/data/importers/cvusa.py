"""``cvusa``: CVUSA as CVM-Net reads it.

::

    ROOT/splits/train-19zl.csv, ROOT/splits/val-19zl.csv   (no header)
        bingmap/19/<id>.jpg,streetview/panos/<id>.jpg,annotations/<id>.png

No GPS and no drive: pairs for training and recall only. The format needs a
position for every image; each pair is given one of its own, 10 km from every
other, so that training treats every other pair as a negative (CVM-Net's own
assumption) — no metre figure computed on CVUSA means anything.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CvgraphError
from .writer import Imported, tile_rows

SPLITS = {"train-19zl.csv": "train", "val-19zl.csv": "test"}
PLACEHOLDER_SPACING_M = 10_000.0


def read_cvusa(root, cfg) -> Imported:
    """Parse the two split files of ``root``."""
    root = Path(root)
    rows = []
    for name, split in SPLITS.items():
        path = root / "splits" / name
        if not path.is_file():
            raise CvgraphError(f"{path}: file not found (not the CVUSA layout?)")
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            parts = [p.strip() for p in line.split(",")]
            if len(parts) != 3:
                raise CvgraphError(
                    f"{path} line {i}: {len(parts)} fields, expected "
                    "bingmap,streetview,annotation"
                )
            aerial, ground = root / parts[0], root / parts[1]
            for p in (aerial, ground):
                if not p.is_file():
                    raise CvgraphError(f"{path} line {i}: {p} not found")
            rows.append((aerial, ground, split))
    if not rows:
        raise CvgraphError(f"{root / 'splits'}: no pairs")
    n = len(rows)
    ids = np.arange(n)
    x = ids * PLACEHOLDER_SPACING_M
    poses = {
        "id": ids,
        "t": ids.astype(float),
        "x": x,
        "y": np.zeros(n),
        "z": np.full(n, 2.0),
        "yaw": np.zeros(n),
        "split": np.array([r[2] for r in rows]),
        "aerial_id": ids,
    }
    tiles = tile_rows({"x": x, "y": np.zeros(n)}, "bingmap19")
    sources = {
        "id": ids,
        "aerial": np.array([str(r[0].relative_to(root)) for r in rows]),
        "ground": np.array([str(r[1].relative_to(root)) for r in rows]),
    }
    return Imported(
        name="cvusa",
        layout="cvusa",
        root=root,
        poses=poses,
        aerial=tiles,
        ground_src=[r[1] for r in rows],
        aerial_src=[r[0] for r in rows],
        ground_variant="pano",
        ground_spec={"fov_deg": 360},
        aerial_variant="bingmap19",
        aerial_spec={"pitch_deg": -90.0, "note": "Bing tile, zoom 19, north up"},
        drive=False,
        notes={
            "no_drive": "paired images for training and recall only",
            "positions": f"placeholders {PLACEHOLDER_SPACING_M:.0f} m apart: "
            "CVUSA has no GPS",
        },
        tables={"sources.csv": sources},
    )
