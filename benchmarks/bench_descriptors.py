"""Embedding throughput of the CPU preset (images/s, 2 threads) and top-k search
for every test query: FAISS beside a plain numpy brute force, in the same run.

    .venv/bin/python benchmarks/bench_descriptors.py [--json]

Uses an untrained network (speed does not depend on the weights) and random
unit descriptors for the search, at this project's sizes: 867 test queries
against the 5546 aerial images of synthcity, D = 256 (the CPU preset) and
D = 4096 (the paper's).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from _output import print_figures

from cvgraph.descriptors.model import PRESETS, CVMNet
from cvgraph.descriptors.train import embed
from cvgraph.evidence.index import AerialIndex


def _best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(2)
    rng = np.random.default_rng(0)
    model = CVMNet(PRESETS["cpu"]).eval()
    ground = rng.integers(0, 256, (1024, 32, 64, 3), dtype=np.uint8)
    aerial = rng.integers(0, 256, (1024, 64, 64, 3), dtype=np.uint8)
    rows = {
        "embed_ground_img_per_s": 1024 / _best(lambda: embed(model, ground, "ground")),
        "embed_aerial_img_per_s": 1024 / _best(lambda: embed(model, aerial, "aerial")),
    }
    k = 20
    for d in (256, 4096):
        db = rng.normal(size=(5546, d)).astype(np.float32)
        db /= np.linalg.norm(db, axis=1, keepdims=True)
        q = rng.normal(size=(867, d)).astype(np.float32)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        index = AerialIndex(db)

        def brute(q=q, db=db):
            d2 = (db**2).sum(1)[None] - 2 * q @ db.T
            part = np.argpartition(d2, k, axis=1)[:, :k]
            order = np.take_along_axis(d2, part, 1).argsort(1)
            return np.take_along_axis(part, order, 1)

        same = (index.search(q, k)[0] == brute()).mean()
        rows[f"D{d}_faiss_topk_ms"] = 1e3 * _best(
            lambda q=q, index=index: index.search(q, k)
        )
        rows[f"D{d}_numpy_topk_ms"] = 1e3 * _best(brute)
        rows[f"D{d}_same_neighbours"] = float(same)
    print_figures(rows, args.json, width=28)


if __name__ == "__main__":
    main()
