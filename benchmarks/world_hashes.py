"""A hash of each city seed's world — the maps, the buildings' looks, the
drive, the extra poses and the geotags (``synthcity.make.world``), no images —
to tell which seeds a generator change touched: run it at two commits and
compare the lines.

    PYTHONPATH=. python benchmarks/world_hashes.py --seeds 0-12 --styles varied,grid

Stop 32 (generator 3 → 4, the paved rim block; this script at 94d958c~1 and
at 94d958c): of varied seeds 0–12 only 2 and 11 changed, of grid seeds 0–12
none.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib

import numpy as np

from cvgraph.config import load_config
from cvgraph.data.synthcity.make import world


def world_hash(style: str, seed: int) -> str:
    cfg = load_config(None, [f"synthcity.seed={seed}", f"synthcity.style={style}"])
    city, drive, geotags, _ = world(cfg.synthcity)
    h = hashlib.sha256()
    maps = [getattr(city, f.name) for f in dataclasses.fields(city)]
    arrays = [a for a in maps if isinstance(a, np.ndarray)]
    for a in (*arrays, drive.route.xy, drive.extra.xy, geotags):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def seeds(spec: str) -> list[int]:
    """``0-12`` or ``0,1,7``."""
    if "-" in spec:
        lo, hi = spec.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in spec.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-12")
    ap.add_argument("--styles", default="varied,grid")
    args = ap.parse_args()
    for style in args.styles.split(","):
        for s in seeds(args.seeds):
            print(f"{style} {s} {world_hash(style, s)}", flush=True)


if __name__ == "__main__":
    main()
