"""The paper's figures from a sweep table: recall against altitude and FOV,
localisation error (with dead reckoning) against altitude and FOV, the pitch
table, PPF against CAPF against the graph, and error against k and particles."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..errors import CvgraphError
from ..io import atomic_file
from . import save_figure

STUDY_AXES = {
    "dataset.altitude": "aerial altitude (m)",
    "dataset.fov": "ground FOV (°)",
    "ppf.k": "PPF k",
    "filter.n_particles": "particles",
}
SPLITS = ("complete", "test")


def read_table(folder: Path) -> list[dict]:
    path = Path(folder) / "results.csv"
    if not path.is_file():
        raise CvgraphError(f"{folder}: no results.csv (run cvgraph sweep first)")
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _study(rows: list[dict], axis: str) -> list[dict]:
    """Rows of the grid that varies ``axis`` alone."""
    return [r for r in rows if axis in r.get("study", "").split("+")]


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([float(r[key]) for r in rows])) if rows else float("nan")


def _by(rows: list[dict], *keys: str) -> dict:
    out = defaultdict(list)
    for r in rows:
        out[tuple(r[k] for k in keys)].append(r)
    return out


def _against(rows: list[dict], axis: str, folder: Path) -> list[Path]:
    study = _study(rows, axis)
    if not study:
        return []
    xs = sorted({float(r[axis]) for r in study})
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    groups = _by([r for r in study if r["split"] == "test"], axis)
    rec1 = [_mean(groups[(str(_fmt(x, study, axis)),)], "recall_top1pct") for x in xs]
    rec10 = [_mean(groups[(str(_fmt(x, study, axis)),)], "recall_top10pct") for x in xs]
    axes[0].plot(xs, rec1, "o-", label="recall@top-1 %")
    axes[0].plot(xs, rec10, "s-", label="recall@top-10 %")
    axes[0].set_ylim(0, 1)
    axes[0].set_ylabel("test-split recall")
    axes[0].legend()
    for ax, split in zip(axes[1:], SPLITS, strict=True):
        for method, mrows in sorted(
            _by([r for r in study if r["split"] == split], "method").items()
        ):
            g = _by(mrows, axis)
            ys = [_mean(g[(str(_fmt(x, mrows, axis)),)], "mean_error") for x in xs]
            ax.plot(xs, ys, "o-", label=method[0])
        ax.set_title(f"{split} drive")
        ax.set_ylabel("mean error (m)")
        ax.legend(fontsize=8)
    for ax in axes:
        ax.set_xlabel(STUDY_AXES[axis])
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, folder, f"against_{axis.split('.')[-1]}")


def _fmt(x: float, rows: list[dict], axis: str) -> str:
    """The table's own spelling of the value ``x`` of ``axis``."""
    for r in rows:
        if float(r[axis]) == x:
            return r[axis]
    return str(x)


def pitch_table(rows: list[dict]) -> list[dict]:
    """Per pitch, method and split: mean error, and recall of the pitch's network."""
    study = _study(rows, "dataset.pitch")
    out = []
    for (pitch, method, split), g in sorted(
        _by(study, "dataset.pitch", "method", "split").items()
    ):
        out.append(
            {
                "pitch": pitch,
                "method": method,
                "split": split,
                "mean_error": _mean(g, "mean_error"),
                "std_error": _mean(g, "std_error"),
                "recall_top1pct": _mean(g, "recall_top1pct"),
                "recall_top10pct": _mean(g, "recall_top10pct"),
            }
        )
    return out


def _methods(rows: list[dict], folder: Path) -> list[Path]:
    ref = [r for r in rows if r.get("study", "") == ""]  # the method-only grid
    if not ref:
        return []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, split in zip(axes, SPLITS, strict=True):
        g = _by([r for r in ref if r["split"] == split], "method")
        names = sorted(g, key=lambda k: _mean(g[k], "mean_error"))
        means = [_mean(g[n], "mean_error") for n in names]
        inside = [
            min(_mean(g[n], "within_3sigma_x"), _mean(g[n], "within_3sigma_y"))
            for n in names
        ]
        bars = ax.bar([n[0] for n in names], means, color="tab:blue")
        for bar, frac in zip(bars, inside, strict=True):
            ax.annotate(
                f"{frac:.0%}",
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        ax.set_title(f"{split} drive (label: worst-axis share inside ±3σ)", fontsize=9)
        ax.set_ylabel("mean error (m)")
        ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    return save_figure(fig, folder, "methods")


def draw_sweep(folder: Path) -> list[Path]:
    """Every sweep figure (PNG and PDF) and pitch.csv in ``folder/figures``."""
    folder = Path(folder)
    rows = read_table(folder)
    figs = folder / "figures"
    figs.mkdir(exist_ok=True)
    out = []
    for axis in STUDY_AXES:
        out += _against(rows, axis, figs)
    out += _methods(rows, figs)
    pitch = pitch_table(rows)
    if pitch:
        with atomic_file(figs / "pitch.csv") as tmp, tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, list(pitch[0]))
            w.writeheader()
            w.writerows(pitch)
        out.append(figs / "pitch.csv")
    return out
