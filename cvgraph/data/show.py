"""``cvgraph dataset show``: one PNG with the drives over the map and a mosaic
of ground/aerial pairs for each variant."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .dataset import Dataset, read_image

COLOURS = {"train": (220, 40, 40), "test": (40, 80, 230), "extra": (240, 200, 40)}


def _map_panel(ds: Dataset, size: int = 720) -> np.ndarray:
    seqs = [ds.drive] + ([ds.extra] if ds.extra is not None else [])
    meta = ds.manifest.get("map")
    if meta and (ds.root / meta["file"]).is_file():
        img = read_image(ds.root / meta["file"])
        res, x0, ytop = meta["metres_per_px"], meta["x0"], meta["y_top"]

        def to_px(xy):
            return np.c_[(xy[:, 0] - x0) / res, (ytop - xy[:, 1]) / res]
    else:
        allxy = np.vstack([s.xy for s in seqs])
        lo, hi = allxy.min(0) - 20, allxy.max(0) + 20
        span = float((hi - lo).max())
        img = np.full((size, size, 3), 245, np.uint8)

        def to_px(xy):
            return np.c_[
                (xy[:, 0] - lo[0]) / span * size, (hi[1] - xy[:, 1]) / span * size
            ]

    img = np.ascontiguousarray(img)
    for seq in seqs:
        px = to_px(seq.xy).astype(np.int32)
        for split, colour in COLOURS.items():
            for p in px[seq.split == split][::2]:
                cv2.circle(img, (int(p[0]), int(p[1])), 2, colour, -1)
    scale = size / max(img.shape[:2])
    return cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)


def _pad_to(im: np.ndarray, h: int) -> np.ndarray:
    return np.pad(im, ((0, h - im.shape[0]), (0, 2), (0, 0)))


def _variant_pairs(ds: Dataset, ground: str | None, aerial: str | None) -> list:
    """Every ground variant with the reference aerial one, then every other
    aerial variant with the reference ground one."""
    grounds, aerials = list(ds.ground_variants), list(ds.aerial_variants)
    if not grounds or not aerials:
        return []
    g_ref = ground if ground in grounds else grounds[0]
    a_ref = aerial if aerial in aerials else aerials[0]
    return [(g, a_ref) for g in grounds] + [(g_ref, a) for a in aerials if a != a_ref]


def _pairs_panel(ds: Dataset, pairs: list, n: int = 6, scale: int = 3) -> list:
    rows = []
    picks = np.linspace(0, len(ds.drive) - 1, n).astype(int)
    for g, a in pairs:
        aerial = ds.aerial(a)
        pos = aerial.positions(ds.drive.aerial_id[picks])
        tiles = []
        for i, j in zip(picks, pos, strict=True):
            gi = read_image(ds.drive.image_path(g, i))
            ai = read_image(aerial.image_path(j))
            h = max(gi.shape[0], ai.shape[0])
            tiles.append(np.hstack([_pad_to(gi, h), _pad_to(ai, h)]))
        row = np.hstack(tiles)
        row = cv2.resize(row, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        label = np.full((18, row.shape[1], 3), 255, np.uint8)
        cv2.putText(
            label,
            f"ground {g} | aerial {a}",
            (4, 13),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 0),
            1,
        )
        rows.append(np.vstack([label, row]))
    return rows


def show(
    ds: Dataset, out: Path, ground: str | None = None, aerial: str | None = None
) -> Path:
    """Write the overview PNG of ``ds`` to ``out``; ``ground`` and ``aerial`` name
    the reference variants the others are paired with."""
    panels = [_map_panel(ds), *_pairs_panel(ds, _variant_pairs(ds, ground, aerial))]
    width = max(p.shape[1] for p in panels)
    padded = [
        np.pad(p, ((0, 6), (0, width - p.shape[1]), (0, 0)), constant_values=255)
        for p in panels
    ]
    image = np.vstack(padded)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp.png")
    cv2.imwrite(str(tmp), image[..., ::-1])
    tmp.replace(out)
    return out
