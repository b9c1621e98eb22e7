"""``cvgraph compare`` end to end against a region's map of 10⁶ aerial tiles.

A dataset in the project's format is written from ``bench_scale``'s city
geometry (tiles every 1.6 m along streets 100 m apart) — poses.csv with the
drive along the streets (each pose paired with its nearest tile, the last
third the test split), aerial.csv with every tile, and no images — together
with a descriptor set in the project's format: the tiles' descriptors from the
calibrated field (float16, stored beside the set as a memory-mappable .npy),
the drive's as the field at the true place plus noise. Then ``cvgraph compare
--descriptors`` runs on it through the real command line with
``evidence.database: all`` (the whole region is the database for both drives)
and ``evidence.index: hnsw-sq8``, twice: the first run builds and keeps the
FAISS index, the second reads it back. Each run's wall time and peak
resident memory come from ``/usr/bin/time -v``; the errors from its
results.json.

    PYTHONPATH=. python benchmarks/bench_region.py [--tiles 1e6] [--steps 2546]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_scale import SPACING, D, Field, drive, queries, street_tiles
from scipy.spatial import cKDTree

from cvgraph.data.tables import aerial_rows, pose_rows, write_table
from cvgraph.descriptors.store import Descriptors

VARIANT, GROUND = "alt50_pitch-50", "fov120"
METHODS = "dr,pf:capf,pf:ppf,isam2:fix"


def write_region(root: Path, n_tiles: int, steps: int, seed: int) -> Path:
    """The dataset folder and its descriptor set; returns the set's path."""
    rng = np.random.default_rng(seed)
    field = Field(np.random.default_rng(seed + 100))
    xy = street_tiles(n_tiles, rng)
    truth = drive(xy.max(), steps, rng)
    paired = cKDTree(xy).query(truth)[1]
    heading = np.gradient(truth, axis=0)
    ids = np.arange(steps)
    split = np.where(ids < steps - steps // 3, "train", "test")
    root.mkdir(parents=True)
    manifest = {
        "format_version": 1,
        "name": "region",
        "frame": {"units": "m", "origin": None},
        "ground_variants": {GROUND: {"width": 256, "height": 128, "fov_deg": 120}},
        "aerial_variants": {
            VARIANT: {"width": 256, "height": 256, "altitude_m": 50, "pitch_deg": -50}
        },
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=1))
    dt = SPACING / 8.0  # 8 m/s
    write_table(
        root / "poses.csv",
        pose_rows(
            ids,
            ids * dt,
            truth,
            2.0,
            np.arctan2(heading[:, 1], heading[:, 0]),
            split,
            paired,
        ),
    )
    tiles = {"x": xy[:, 0], "y": xy[:, 1]}
    write_table(
        root / "aerial.csv",
        aerial_rows(np.arange(len(xy)), tiles, 50.0, 0.0, -50.0, 50.0, VARIANT),
    )
    aerial = np.empty((len(xy), D), np.float16)
    for s in range(0, len(xy), 1 << 16):
        aerial[s : s + (1 << 16)] = field(xy[s : s + (1 << 16)])
    ground = queries(field, truth, rng)
    desc = Descriptors(ground, aerial, {"name": "field", "seed": seed})
    return desc.save(root.parent / "region-descriptors.npz")


def timed_compare(dataset: Path, descriptors: Path, out: Path, env: dict) -> dict:
    cmd = [
        "/usr/bin/time",
        "-v",
        sys.executable,
        "-c",
        "import sys; from cvgraph.cli import main; sys.exit(main(sys.argv[1:]))",
        "compare",
        "--dataset",
        str(dataset),
        "--descriptors",
        str(descriptors),
        "--methods",
        METHODS,
        "--set",
        "evidence.database=all",
        "--set",
        "evidence.index=hnsw-sq8",
        "--out",
        str(out),
        "-q",
    ]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"compare failed:\n{done.stdout}\n{done.stderr}")
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
    result = json.loads((out / "results.json").read_text())
    errors = {
        f"{m['method']} {m['split']}": round(m["mean_error"], 2)
        for m in result["metrics"]
    }
    return {"wall_s": round(wall, 1), "peak_rss_mb": int(rss[1]) // 1024, **errors}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiles", type=float, default=1e6)
    ap.add_argument("--steps", type=int, default=2546)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="cvgraph-region-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        region = write_region(tmp / "region", int(args.tiles), args.steps, args.seed)
        print(f"region written in {time.perf_counter() - t0:.1f} s", flush=True)
        env = {**os.environ, "CVGRAPH_DATA": str(tmp / "root")}
        for label in ("first run (index built)", "second run (index read back)"):
            row = timed_compare(tmp / "region", region, tmp / label[:5], env)
            head = {"run": label, "tiles": int(args.tiles), "seed": args.seed}
            print(json.dumps({**head, **row}))


if __name__ == "__main__":
    main()
