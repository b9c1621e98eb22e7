"""The comparison figures: trajectories over the map, X/Y error against time
with ±3σ bands (the paper's Figs. 4–5), and the error CDF — PNG and PDF, drawn
from a results folder alone."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..errors import CvgraphError
from ..harness.files import read_errors_csv, read_tum, trajectory_file
from ..harness.methods import ALIASES
from . import save_figure

COLOURS = {
    "dr": "0.55",
    "pf:ppf": "tab:orange",
    "pf:capf": "tab:blue",
    "isam2:fix": "tab:green",
    "fixed-lag:fix": "tab:olive",
    "smoother:fix": "tab:red",
}


def _colour(method: str, i: int) -> str:
    return COLOURS.get(ALIASES.get(method, method), f"C{i % 10}")


def trajectories(folder: Path, info: dict, split: str) -> list[Path]:
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    meta = info.get("map")
    if meta and (folder / "map.png").is_file():
        img = plt.imread(folder / "map.png")
        h, w = img.shape[:2]
        res = meta["metres_per_px"]
        ax.imshow(
            img,
            extent=(
                meta["x0"],
                meta["x0"] + w * res,
                meta["y_top"] - h * res,
                meta["y_top"],
            ),
            alpha=0.55,
        )
    _, gt = read_tum(folder / "trajectories" / trajectory_file(split))
    ax.plot(gt[:, 0], gt[:, 1], "k-", lw=2.2, label="ground truth")
    for i, m in enumerate(info["methods"]):
        _, xy = read_tum(folder / "trajectories" / trajectory_file(split, m, 0))
        style = "--" if m == "dr" else "-"
        ax.plot(xy[:, 0], xy[:, 1], style, lw=1.1, color=_colour(m, i), label=m)
    pad = 60
    ax.set_xlim(gt[:, 0].min() - pad, gt[:, 0].max() + pad)
    ax.set_ylim(gt[:, 1].min() - pad, gt[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{split} drive, run 0")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, folder / "figures", f"trajectories_{split}")


def error_bands(folder: Path, errors: dict, info: dict, split: str) -> list[Path]:
    methods = [m for m in info["methods"] if m != "dr"]
    if not methods:
        return []
    fig, axes = plt.subplots(
        len(methods), 2, figsize=(10, 2.1 * len(methods)), sharex=True, squeeze=False
    )
    for row, m in enumerate(methods):
        b = errors[(split, m, 0)]
        t = b["t"] - b["t"][0]
        for col, (e, s, axis) in enumerate(
            ((b["ex"], b["sx"], "X"), (b["ey"], b["sy"], "Y"))
        ):
            ax = axes[row, col]
            ax.fill_between(
                t, -3 * s, 3 * s, color=_colour(m, row), alpha=0.25, lw=0, label="±3σ"
            )
            ax.plot(t, e, color=_colour(m, row), lw=0.8, label=f"error {axis}")
            ax.axhline(0, color="k", lw=0.5)
            inside = float(np.mean(np.abs(e) <= 3 * s))
            ax.set_title(f"{m}: error in {axis} ({inside:.1%} inside ±3σ)", fontsize=9)
            ax.set_ylabel("m")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.tight_layout()
    return save_figure(fig, folder / "figures", f"error_bands_{split}")


def error_cdf(folder: Path, errors: dict, info: dict, split: str) -> list[Path]:
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for i, m in enumerate(info["methods"]):
        runs = [v for (s, mm, _), v in errors.items() if s == split and mm == m]
        d = np.sort(np.concatenate([np.hypot(b["ex"], b["ey"]) for b in runs]))
        ax.plot(d, np.arange(1, len(d) + 1) / len(d), color=_colour(m, i), label=m)
    ax.set_xscale("log")
    ax.set_xlabel("localisation error (m)")
    ax.set_ylabel("share of steps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{split} drive, all runs")
    fig.tight_layout()
    return save_figure(fig, folder / "figures", f"error_cdf_{split}")


def draw_all(folder: Path) -> list[Path]:
    """Every figure of a results folder, from its files alone."""
    folder = Path(folder)
    if not (folder / "results.json").is_file():
        raise CvgraphError(f"{folder}: not a results folder (no results.json)")
    info = json.loads((folder / "results.json").read_text())
    errors = read_errors_csv(folder / "errors.csv")
    (folder / "figures").mkdir(exist_ok=True)
    out = []
    for split in info["splits"]:
        out += trajectories(folder, info, split)
        out += error_bands(folder, errors, info, split)
        out += error_cdf(folder, errors, info, split)
    return out
