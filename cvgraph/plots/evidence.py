"""Evidence figures for ``cvgraph recall``: recall against top-k % of the
database, and each split's fix error along its drive."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from . import write_figure


def draw_evidence(reports: dict, path: Path, bad_m: float = 25.0) -> Path:
    """One PNG: the recall curves, then per split its fix error against the
    step (log scale, the ``bad_m`` line drawn); ``reports`` maps split names to
    ``EvidenceReport``."""
    n = 1 + len(reports)
    fig, axes = plt.subplots(
        n, 1, figsize=(9, 2.6 * n), gridspec_kw={"height_ratios": [1.2] + [1] * (n - 1)}
    )
    ax = axes[0]
    for split, r in reports.items():
        curve = r.recall["curve"]
        label = f"{split} ({r.recall['n_aerial']} aerial images)"
        ax.plot(curve["percent"], curve["recall"], label=label)
    ax.set_xscale("log")
    ax.set_xlabel("top-k % of the aerial database")
    ax.set_ylabel("recall")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    for ax, (split, r) in zip(axes[1:], reports.items(), strict=True):
        err = np.clip(r.errors.fix, 0.5, None)
        steps = np.arange(len(err))
        bad = err > bad_m
        ax.semilogy(steps, err, lw=0.6, color="0.35")
        ax.scatter(steps[bad], err[bad], s=2, color="tab:red", zorder=3)
        ax.axhline(bad_m, color="tab:red", lw=0.8, ls="--")
        a = r.accuracy
        ax.set_title(
            f"{split} drive: fix within {bad_m:.0f} m on {a.fix_within_25m:.0%} of "
            f"steps, median {a.median_fix_error:.1f} m, longest run off "
            f"{a.longest_bad_run} steps (database: {r.database})",
            fontsize=9,
        )
        ax.set_ylabel("fix error (m)")
        ax.set_xlabel("step")
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    write_figure(fig, path, dpi=120)
    plt.close(fig)
    return Path(path)
