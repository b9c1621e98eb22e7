"""How alike a city's rim looks along its length, per city seed, with the
land beyond the outer streets as one block and cut into plots
(``synthcity.rim_plots``): along each side of the map, the longest stretch
with no building within ``--depth`` m of the map's edge, and the share of the
edge with none (mean of the four sides). Maps only, no images.

    PYTHONPATH=.:benchmarks python benchmarks/rim_look.py --seeds 0-12
"""

from __future__ import annotations

import argparse

import numpy as np
from world_hashes import seeds

from cvgraph.config import load_config
from cvgraph.data.synthcity.city import BUILDING
from cvgraph.data.synthcity.make import world
from cvgraph.evidence.accuracy import bad_runs


def bare_edge(seed: int, rim_plots: bool, depth: int, style: str) -> tuple[int, float]:
    """(longest building-free stretch in m, building-free share of the edge)."""
    cfg = load_config(
        None,
        [
            f"synthcity.seed={seed}",
            f"synthcity.style={style}",
            f"synthcity.rim_plots={rim_plots}",
        ],
    )
    city, *_ = world(cfg.synthcity)
    b = city.kind == BUILDING
    sides = [
        ~b[:, :depth].any(1),
        ~b[:, -depth:].any(1),
        ~b[:depth].any(0),
        ~b[-depth:].any(0),
    ]
    return max(int(bad_runs(s).max(initial=0)) for s in sides), float(
        np.mean([s.mean() for s in sides])
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-12")
    ap.add_argument("--depth", type=int, default=60)
    ap.add_argument("--style", default="varied")
    args = ap.parse_args()
    print("| seed | one block: longest bare m, share | plots: longest bare m, share |")
    print("|---:|---:|---:|")
    for s in seeds(args.seeds):
        one = bare_edge(s, False, args.depth, args.style)
        cut = bare_edge(s, True, args.depth, args.style)
        print(f"| {s} | {one[0]}, {one[1]:.2f} | {cut[0]}, {cut[1]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
