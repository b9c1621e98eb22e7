"""Generation time and size on disk of synthcity: the reference variant
(50 m, −50°, FOV 120°) from nothing, then every other variant the paper studies
(altitudes 30–110 m at −50°, −90° at 50 m, FOV 90/150/360°). Run:

    .venv/bin/python benchmarks/bench_synthcity.py [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from cvgraph.config import SynthCityConfig
from cvgraph.data.synthcity.make import ensure_synthcity


def du(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", help="generate into this data root and keep it")
    args = ap.parse_args()
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="synthcity-"))
    cfg = SynthCityConfig()
    t0 = time.perf_counter()
    path = ensure_synthcity(cfg, [120], [(50.0, -50.0)], root)
    reference_s = time.perf_counter() - t0
    reference_bytes = du(path)
    t1 = time.perf_counter()
    aerials = [(a, -50.0) for a in (30.0, 50.0, 70.0, 90.0, 110.0)] + [(50.0, -90.0)]
    ensure_synthcity(cfg, [90, 120, 150, 360], aerials, root)
    rest_s = time.perf_counter() - t1
    files = sum(1 for f in path.rglob("*.png"))
    result = {
        "reference_variant_s": round(reference_s, 1),
        "reference_variant_mb": round(reference_bytes / 1e6, 1),
        "all_variants_s": round(reference_s + rest_s, 1),
        "all_variants_mb": round(du(path) / 1e6, 1),
        "png_files": files,
        "cpus": os.cpu_count(),
    }
    print(json.dumps(result, indent=2))
    if not args.keep:
        shutil.rmtree(root)


if __name__ == "__main__":
    main()
