"""Aerial maps of 10⁴ … 10⁶ tiles: CAPF and PPF steps, approximate top-k
recall, the map's memory, and a 10 000-query drive's evidence.

The map has a city's geometry at any size: tiles every 1.6 m along a grid of
streets 100 m apart (jittered), and descriptors that vary smoothly with
position with the spectrum of synthcity's trained network (``Field``), so
that nearby tiles look alike and distant ones do not, as a trained network's
do. Queries are the descriptor at the vehicle's true place
plus noise. Descriptors are stored as a float16 ``.npy`` and opened as a
read-only memory map; PPF's top-k comes from an ``ivf-sq8`` FAISS index
(8-bit codes in an HNSW graph; ``--index ivf-sq8`` for inverted lists) and
is checked against exact search. The filters' step times are the least
median of ``--rounds`` timed drives a size, the sizes taking turns.

    PYTHONPATH=. python benchmarks/bench_scale.py [--sizes 1e4,1e6] [--plot P]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

import cvgraph_pf as pf
from cvgraph.evidence.index import AerialIndex
from cvgraph.evidence.steps import DriveEvidence, StepEvidence

D, SPACING, BLOCK, LENGTH_SCALE = 256, 1.6, 100.0, 15.0
EFFECTIVE_DIM, FEATURES = 12, 256
M, K, STEPS, DRIVE_QUERIES, RECALL_QUERIES = 200, 20, 400, 10_000, 500
KIND = "hnsw-sq8"  # set by --index


def street_tiles(n: int, rng: np.random.Generator) -> np.ndarray:
    """About ``n`` tile positions along a square grid of streets."""
    side = np.sqrt(n * SPACING * BLOCK / 2)
    lines = np.arange(0.0, side + 1e-9, BLOCK)
    along = np.arange(0.0, side, SPACING)
    xs = np.r_[np.repeat(lines, len(along)), np.tile(along, len(lines))]
    ys = np.r_[np.tile(along, len(lines)), np.repeat(lines, len(along))]
    xy = np.c_[xs, ys][:n]
    return xy + rng.uniform(-0.3, 0.3, xy.shape)


class Field:
    """A smooth descriptor field over the plane with a trained network's
    statistics: ``EFFECTIVE_DIM`` smooth random functions of position (random
    Fourier features, correlation length 15 m) embedded in D = 256 by a
    random orthonormal projection, plus isotropic noise holding 5 % of the
    variance, then unit length. synthcity's CVM-Net aerial descriptors
    (D = 256) have a participation ratio of 9–13 and 90 % of their variance
    in 9–13 components, and unrelated places a cosine of 0.01 ± 0.29: the
    field matches both (a field spread evenly over all 256 dimensions would be
    the near-orthogonal worst case of every nearest-neighbour index)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.omega = rng.normal(0, 1 / LENGTH_SCALE, (FEATURES, 2))
        self.phase = rng.uniform(0, 2 * np.pi, FEATURES)
        self.mix = rng.normal(0, 1, (FEATURES, EFFECTIVE_DIM)) / np.sqrt(FEATURES)
        self.embed = np.linalg.qr(rng.normal(size=(D, EFFECTIVE_DIM)))[0].T
        self.noise = np.sqrt(0.05 / 0.95 * EFFECTIVE_DIM / 2 / D)
        self.rng = rng

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        z = np.cos(xy @ self.omega.T + self.phase) @ self.mix  # (n, E), var ½
        f = (z @ self.embed).astype(np.float32)
        f += self.rng.normal(0, self.noise, f.shape).astype(np.float32)
        return f / np.linalg.norm(f, axis=1, keepdims=True)


def write_map(folder: Path, n: int, field: Field, rng) -> tuple[np.ndarray, Path]:
    xy = street_tiles(n, rng)
    path = folder / f"aerial-{n}.npy"
    out = np.lib.format.open_memmap(path, "w+", np.float16, (len(xy), D))
    for s in range(0, len(xy), 1 << 16):
        out[s : s + (1 << 16)] = field(xy[s : s + (1 << 16)])
    out.flush()
    del out
    return xy, path


def drive(xy_max: float, steps: int, rng) -> np.ndarray:
    """A walk along the streets, 1.6 m a step, turning at random corners."""
    pos = np.array([BLOCK, BLOCK])
    heading = np.array([1.0, 0.0])
    out = []
    for _ in range(steps):
        out.append(pos.copy())
        nxt = pos + heading * SPACING
        corner = np.floor(nxt / BLOCK) != np.floor(pos / BLOCK)
        if corner.any() or not (nxt > 0).all() or not (nxt < xy_max).all():
            pos = np.round(pos / BLOCK) * BLOCK  # snap to the corner
            options = [np.array(h) for h in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            options = [
                h
                for h in options
                if (pos + h * BLOCK > 0).all() and (pos + h * BLOCK < xy_max).all()
            ]
            heading = options[rng.integers(len(options))]
            nxt = pos + heading * SPACING
        pos = nxt
    return np.array(out)


def queries(field: Field, truth: np.ndarray, rng) -> np.ndarray:
    q = field(truth) + rng.normal(0, 0.5 / np.sqrt(D), (len(truth), D)).astype(
        np.float32
    )
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def exact_top_k(desc: np.ndarray, q: np.ndarray, k: int) -> np.ndarray:
    """Brute force in float32 blocks: the reference for recall."""
    best_d = np.full((len(q), k), np.inf)
    best_i = np.zeros((len(q), k), dtype=np.int64)
    for s in range(0, len(desc), 1 << 16):
        block = np.asarray(desc[s : s + (1 << 16)], dtype=np.float32)
        d = (block * block).sum(1)[None] - 2 * q @ block.T
        idx = np.argpartition(d, k - 1, axis=1)[:, :k]
        cand_d = np.concatenate([best_d, np.take_along_axis(d, idx, 1)], 1)
        cand_i = np.concatenate([best_i, idx + s], 1)
        keep = np.argsort(cand_d, axis=1)[:, :k]
        best_d = np.take_along_axis(cand_d, keep, 1)
        best_i = np.take_along_axis(cand_i, keep, 1)
    return best_i


def step_times(filt, truth, q, evidence, rng) -> float:
    """Median seconds of a filter step (predict with noisy odometry, update,
    resample) over the drive, evidence object construction included."""
    filt.start(pf.Gaussian(truth[0], np.eye(2) * 16.0))
    times = []
    for t in range(1, len(truth)):
        delta = truth[t] - truth[t - 1] + rng.normal(0, 1.0, 2)
        motion = pf.Motion(delta, np.eye(2))
        t0 = time.perf_counter()
        filt.step(motion, evidence(t))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


class Size:
    """One map size, built: the map, its index, the drives, both filters and
    the least median step time of each filter so far."""

    def __init__(self, n: int, folder: Path, seed: int) -> None:
        self.seed = seed
        self.rng = rng = np.random.default_rng(seed)
        field = Field(np.random.default_rng(seed + 100))
        self.xy, self.path = write_map(folder, n, field, rng)
        self.proc = proc = psutil.Process()
        rss0 = proc.memory_info().rss
        t0 = time.perf_counter()
        self.desc = np.load(self.path, mmap_mode="r")
        self.amap = pf.AerialMap(self.xy, self.desc)
        self.t_map = time.perf_counter() - t0
        t0 = time.perf_counter()
        self.index = AerialIndex(self.desc, KIND, threads=2)
        self.t_index = time.perf_counter() - t0
        self.rss = proc.memory_info().rss - rss0
        truth = drive(self.xy.max(), max(STEPS, DRIVE_QUERIES), rng)
        self.q_all = queries(field, truth, rng)
        self.truth_s, self.q_s = truth[:STEPS], self.q_all[:STEPS]
        # The warm-up drives another stretch of streets, so that the timed
        # steps pay for whatever the lookup builds the first time it sees a place.
        truth_w, q_w = truth[STEPS : 2 * STEPS], self.q_all[STEPS : 2 * STEPS]
        self.capf = pf.ParticleFilter(self.amap, pf.CAPF(), n_particles=M, rng=seed)
        step_times(self.capf, truth_w, q_w, lambda t: q_w[t], rng)  # not counted
        self.ppf = pf.ParticleFilter(self.amap, pf.PPF(), n_particles=M, rng=seed)
        step_times(self.ppf, self.truth_s, self.q_s, self.ppf_evidence, rng)
        self.capf_s = self.ppf_s = np.inf

    def ppf_evidence(self, t):
        idx, dist = self.index.search(self.q_s[t : t + 1], K)
        return StepEvidence(self.amap, self.q_s[t], idx[0], dist[0])

    def time_steps(self) -> None:
        """One timed drive of each filter; the least median is kept."""
        q_s = self.q_s
        capf = step_times(self.capf, self.truth_s, q_s, lambda t: q_s[t], self.rng)
        ppf = step_times(self.ppf, self.truth_s, q_s, self.ppf_evidence, self.rng)
        self.capf_s, self.ppf_s = min(self.capf_s, capf), min(self.ppf_s, ppf)

    def row(self) -> dict:
        """The size's figures (the step times as timed so far); the map's
        file is removed afterwards."""
        index, q_s, q_all = self.index, self.q_s, self.q_all
        search = []
        for t in range(min(200, STEPS)):
            t0 = time.perf_counter()
            index.search(q_s[t : t + 1], K)
            search.append(time.perf_counter() - t0)
        rq = q_all[:RECALL_QUERIES]
        exact = exact_top_k(self.desc, rq, K)
        by_breadth = {}
        knob = "nprobe" if KIND.startswith("ivf") else "ef_search"
        for breadth in (16, 32, 64, 128) if knob == "nprobe" else (32, 64, 128, 256):
            _set_breadth(index, breadth)
            t0 = time.perf_counter()
            for i in range(100):
                index.search(rq[i : i + 1], K)
            one = (time.perf_counter() - t0) / 100
            approx, _ = index.search(rq, K)
            pairs = zip(exact, approx, strict=True)
            hits = [len(set(a) & set(b)) / K for a, b in pairs]
            by_breadth[breadth] = {
                "recall_at_20": float(np.mean(hits)),
                "search_ms": one * 1e3,
            }
        _set_breadth(index, BREADTH[knob])
        recall = by_breadth[BREADTH[knob]]["recall_at_20"]

        t0 = time.perf_counter()
        DriveEvidence(self.amap, q_all[:DRIVE_QUERIES], k_max=50, index=KIND)
        t_drive = time.perf_counter() - t0
        t0 = time.perf_counter()
        index.search(q_all[:DRIVE_QUERIES], 50)
        t_search = time.perf_counter() - t0
        row = {
            "n": len(self.xy),
            "seed": self.seed,
            "capf_step_ms": self.capf_s * 1e3,
            "ppf_step_ms": self.ppf_s * 1e3,
            "search_ms": float(np.median(search)) * 1e3,
            "recall_at_20": recall,
            "index": KIND,
            knob: by_breadth,
            "map_rss_mb": self.rss / 2**20,
            "map_open_s": self.t_map,
            "index_build_s": self.t_index,
            "drive_evidence_s": t_drive,
            "drive_search_s": t_search,
            "peak_rss_mb": self.proc.memory_info().rss / 2**20,
        }
        print(json.dumps(row), flush=True)
        self.path.unlink()
        return row


BREADTH = {"nprobe": 16, "ef_search": 128}  # AerialIndex's defaults


def _set_breadth(index: AerialIndex, breadth: int) -> None:
    if index.kind.startswith("ivf"):
        index.index.nprobe = breadth
    else:
        index.index.hnsw.efSearch = breadth


def plot(rows: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["n"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    for key, label in (
        ("capf_step_ms", "CAPF step"),
        ("ppf_step_ms", "PPF step"),
        ("search_ms", f"{KIND} top-20 search"),
    ):
        ax[0].plot(n, [r[key] for r in rows], "o-", label=label)
    ax[0].set(
        xscale="log",
        xlabel="aerial tiles N",
        ylabel="ms per step (median)",
        title=f"M = {M} particles, D = {D}",
    )
    ax[0].legend()
    ax[1].plot(n, [r["map_rss_mb"] for r in rows], "o-", label="map + index, MB")
    ax[1].plot(
        n,
        [r["drive_evidence_s"] * 10 for r in rows],
        "s-",
        label="10 000-query evidence, s × 10",
    )
    ax[1].set(
        xscale="log", yscale="log", xlabel="aerial tiles N", title="memory and drive"
    )
    ax[1].legend()
    fig.savefig(out, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3, help="timed drives a size")
    ap.add_argument("--index", default="hnsw-sq8", help="ivf-sq8 or hnsw-sq8")
    ap.add_argument("--json")
    ap.add_argument("--plot")
    args = ap.parse_args()
    global KIND
    KIND = args.index
    folder = Path(tempfile.mkdtemp(prefix="cvgraph-scale-"))
    sizes = [Size(int(float(s)), folder, args.seed) for s in args.sizes.split(",")]
    # The sizes' step times in alternation, the least of each kept, so that
    # the machine's slower and faster minutes fall on every size alike.
    for _ in range(args.rounds):
        for size in sizes:
            size.time_steps()
    rows = [size.row() for size in sizes]
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.plot:
        plot(rows, Path(args.plot))


if __name__ == "__main__":
    main()
