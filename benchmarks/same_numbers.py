"""Same seeds, same numbers: every method of ``cvgraph compare`` on a tiny city
(both starts, 2 runs), printed as sorted JSON without the timings, so that two
commits can be compared byte for byte:

    python benchmarks/same_numbers.py > a.json     # at one commit
    python benchmarks/same_numbers.py > b.json     # at another
    cmp a.json b.json

``--methods`` and ``--starts`` choose other methods and starts (for instance
``--methods $(python -c 'from cvgraph.harness.methods import factorial;
print(",".join(factorial()))') --starts known,global``) where both commits
have them.

The city, the network and the descriptors are made from nothing in a
temporary folder each time (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from testdata import TINY_CITY

from cvgraph.config import load_config
from cvgraph.data.synthcity.make import ensure_synthcity
from cvgraph.harness.compare import run_comparison

METHODS = ["dr", "ppf", "capf", "fg-isam2", "fg-fixed-lag", "fg-smoother"]
SETS = [
    "train.preset=tiny",
    "train.epochs=3",
    "train.kmeans_init=false",
    "train.val_poses=20",
    "filter.n_particles=100",
]
TIMINGS = {"step_ms", "step_ms_p99", "wall_s"}


def _figures(root: Path, methods: list[str], starts: list[str]) -> dict:
    """Every metric but the timings, per start, method and split, on a tiny
    city made (with its cache) under ``root``."""
    os.environ["CVGRAPH_DATA"] = str(root / "cache")
    path = ensure_synthcity(TINY_CITY, [120], [(50.0, -50.0)], root / "data")
    out = {}
    for start in starts:
        result = run_comparison(
            load_config(None, SETS),
            str(path),
            methods,
            2,
            start,
            root / f"out-{start}",
            progress=False,
        )
        for m in result["metrics"]:
            key = f"{start}/{m['method']}/{m['split']}"
            out[key] = {k: v for k, v in m.items() if k not in TIMINGS}
        out[f"{start}/evidence"] = result["evidence"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--starts", default="known,unknown")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="cvgraph-same-") as tmp:
        out = _figures(Path(tmp), args.methods.split(","), args.starts.split(","))
    print(json.dumps(out, sort_keys=True, indent=1, default=float))


if __name__ == "__main__":
    main()
