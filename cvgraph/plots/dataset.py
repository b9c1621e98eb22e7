"""``cvgraph dataset show``: one figure of a dataset — the map with the drive's
splits and the extra poses, and numbered ground / aerial pairs beside it,
marked on the map where they were taken."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as effects
import matplotlib.pyplot as plt
import numpy as np

from ..data.dataset import Dataset, read_image
from . import write_figure

COLOURS = {"train": "#d62728", "test": "#1f5fd6", "extra": "#f0c020"}


def _map_image(ds: Dataset):
    """The map PNG and its extent ``(x0, x1, y0, y1)`` in metres, or None."""
    meta = ds.manifest.get("map")
    if not meta or not (ds.root / meta["file"]).is_file():
        return None, None
    img = read_image(ds.root / meta["file"])
    res, x0, ytop = meta["metres_per_px"], meta["x0"], meta["y_top"]
    h, w = img.shape[:2]
    return img, (x0, x0 + w * res, ytop - h * res, ytop)


def _picks(ds: Dataset, per_split: int) -> list[int]:
    """Poses spread evenly over each split of the drive."""
    out = []
    for split in ("train", "test"):
        rows = np.flatnonzero(ds.drive.split == split)
        if rows.size:
            at = np.linspace(0, rows.size - 1, per_split + 2)[1:-1].round().astype(int)
            out.extend(rows[at].tolist())
    return out


def show(
    ds: Dataset,
    out: Path,
    ground: str | None = None,
    aerial: str | None = None,
    per_split: int = 3,
) -> Path:
    """Write the overview PNG of ``ds`` to ``out``: the map with the splits, and
    ``per_split`` numbered pairs from each split (variants ``ground`` and
    ``aerial``, default the first of each)."""
    grounds, aerials = list(ds.ground_variants), list(ds.aerial_variants)
    g_var = ground if ground in grounds else (grounds[0] if grounds else None)
    a_var = aerial if aerial in aerials else (aerials[0] if aerials else None)
    picks = _picks(ds, per_split) if g_var and a_var else []
    rows = max(len(picks), 1)
    fig = plt.figure(figsize=(14, 9))
    grid = fig.add_gridspec(
        rows, 3, width_ratios=[8.0, 2.6, 1.3], wspace=0.05, hspace=0.3
    )
    ax = fig.add_subplot(grid[:, 0])
    img, extent = _map_image(ds)
    if img is not None:
        ax.imshow(img, extent=extent, interpolation="nearest")
    seqs = [("train", ds.split("train")), ("test", ds.split("test"))]
    if ds.extra is not None:
        seqs.insert(0, ("extra", ds.extra))
    for name, seq in seqs:
        ax.scatter(
            seq.xy[:, 0],
            seq.xy[:, 1],
            s=3 if name != "extra" else 1.5,
            color=COLOURS[name],
            label=f"{name} ({len(seq)} poses)",
            linewidths=0,
        )
    outline = [effects.withStroke(linewidth=3, foreground="white")]
    for k, i in enumerate(picks, start=1):
        x, y = ds.drive.xy[i]
        ax.plot(x, y, "o", ms=9, mfc="none", mec="black", mew=1.5)
        ax.annotate(
            str(k),
            (x, y),
            (6, 6),
            textcoords="offset points",
            fontsize=12,
            fontweight="bold",
            path_effects=outline,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    # Above the map, not on it: a pair can sit in any corner.
    ax.legend(
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),
        ncol=len(seqs),
        markerscale=4,
        fontsize=9,
        frameon=False,
    )
    ax.set_title(f"{ds.name}: the drive's splits over the map", fontsize=11, pad=24)
    for k, i in enumerate(picks):
        pair = ds.aerial(a_var)
        row = pair.positions(ds.drive.aerial_id[[i]])[0]
        images = (
            (
                read_image(ds.drive.image_path(g_var, i)),
                f"{k + 1} · {ds.drive.split[i]} · ground {g_var}",
            ),
            (read_image(pair.image_path(row)), f"aerial {a_var}"),
        )
        for col, (im, title) in enumerate(images, start=1):
            sub = fig.add_subplot(grid[k, col])
            sub.imshow(im, interpolation="nearest")
            sub.set_xticks([])
            sub.set_yticks([])
            sub.set_title(title, fontsize=9, loc="left")
    fig.subplots_adjust(left=0.05, right=0.99, top=0.93, bottom=0.06)
    write_figure(fig, out, dpi=110)
    plt.close(fig)
    return Path(out)
