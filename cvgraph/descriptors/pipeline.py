"""The descriptor stage as cached steps: a trained model per dataset variant and
training config, and descriptors per (model, dataset), both under the data root.

Each step returns what exists when its inputs have not changed, and makes it
(saying so) when they have.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np

from ..data.dataset import Dataset
from ..data.registry import Resolved, data_root
from ..errors import CvgraphError
from ..io import atomic_file, build_once
from . import shipped
from .pairs import concat_pairs
from .store import (
    LARGE_AERIAL,
    Descriptors,
    aerial_file,
    check_against,
    load_descriptors,
    read_external,
)

logger = logging.getLogger("cvgraph")
OTHER_CITY_SEEDS = 1_000_000  # other cities' seeds start here, far from any city's
CITY_GAP_M = 1000.0  # m between cities trained on together, each beside the last


def dataset_key(resolved: Resolved) -> str:
    """Identity of the data a model sees: the poses, the selected aerial variant's
    rows, the selected variants' specs and the data's source (adding another
    variant changes nothing)."""
    digest = hashlib.sha256()
    for name in ("poses.csv", "extra_poses.csv"):
        path = resolved.path / name
        if path.is_file():
            digest.update(path.read_bytes())
    aerial = resolved.path / "aerial.csv"
    if aerial.is_file():
        suffix = f",{resolved.aerial_variant}"
        for line in aerial.read_text().splitlines():
            if line.endswith(suffix):
                digest.update(line.encode())
    digest.update(f"{resolved.ground_variant}|{resolved.aerial_variant}".encode())
    # What the images are: the selected variants' specs (size, FOV, altitude)
    # and where the data came from (a generator's config), not only the poses.
    manifest_path = resolved.path / "manifest.json"
    if manifest_path.is_file():
        m = json.loads(manifest_path.read_text())
        ident = {
            "ground": m.get("ground_variants", {}).get(resolved.ground_variant),
            "aerial": m.get("aerial_variants", {}).get(resolved.aerial_variant),
            "source": m.get("source"),
        }
        digest.update(json.dumps(ident, sort_keys=True).encode())
    return digest.hexdigest()[:12]


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


def model_dir(resolved: Resolved, train_cfg) -> Path:
    """Where the model for this data and recipe lives: the one trained here if
    it is finished, else the shipped network's own directory when one ships
    for them (and ``train.shipped``), else the one a training will fill."""
    from .train import run_hash

    name = f"{dataset_key(resolved)}-{run_hash(train_cfg, '')}"
    local = data_root() / "models" / name
    if (local / "model.json").is_file() or not train_cfg.shipped:
        return local
    if shipped.available(name):
        return local.with_name(name + shipped.SUFFIX)
    return local


def ensure_model(
    resolved: Resolved, ds: Dataset, train_cfg, progress: bool = True
) -> Path:
    """A trained model for this dataset variant and config (training it if none)."""
    out = model_dir(resolved, train_cfg)

    def build() -> None:
        if out.name.endswith(shipped.SUFFIX):
            logger.warning(
                "using the network cvgraph ships for %s (float16 weights of a "
                "`cvgraph train` run; train.shipped=false trains one here)",
                ds.name,
            )
            shipped.install(out.name.removesuffix(shipped.SUFFIX), out)
        else:
            _train_model(resolved, ds, train_cfg, out, progress)

    build_once(out, (out / "model.json").is_file, build)
    return out


def _train_model(resolved: Resolved, ds: Dataset, train_cfg, out: Path, progress):
    from .pairs import training_pairs
    from .train import train

    logger.warning(
        "no trained model for %s (%s, %s): training one now (%d epochs) into %s",
        ds.name,
        resolved.ground_variant,
        resolved.aerial_variant,
        train_cfg.epochs,
        out,
    )
    pairs = training_pairs(ds, resolved.ground_variant, resolved.aerial_variant)
    n_val = min(train_cfg.val_poses, len(pairs) // 5)
    keep = np.arange(len(pairs) - n_val)
    val = pairs.take(np.arange(len(pairs) - n_val, len(pairs))) if n_val > 1 else None
    pairs = pairs.take(keep)
    others = other_city_pairs(resolved, ds, train_cfg)
    if others:
        pairs = concat_pairs([pairs, *others])
    pano = ds.ground_variants[resolved.ground_variant].get("fov_deg", 0) >= 360
    pitch = ds.aerial_variants[resolved.aerial_variant].get("pitch_deg", -90)
    train(
        pairs,
        val,
        train_cfg,
        out,
        panorama=pano,
        top_down=pitch <= -89.5,
        progress=progress,
    )


def other_city_pairs(resolved: Resolved, ds: Dataset, train_cfg) -> list:
    """``train.other_cities`` more synthcity cities like this one (same
    settings, seeds of their own), every pose of each: training places far
    from any street of this city, its test streets included."""
    from dataclasses import replace

    from ..config import SynthCityConfig
    from ..data.dataset import load_dataset
    from ..data.synthcity.make import GENERATOR, ensure_synthcity
    from .pairs import load_pairs, shifted

    if train_cfg.other_cities == 0:
        return []
    source = ds.manifest.get("source") or {}
    if source.get("generator") != GENERATOR:
        raise CvgraphError(
            f"train.other_cities: {ds.root} is not a synthcity dataset of this "
            "version; other cities can only be added to synthcity's own"
        )
    base = SynthCityConfig(**source["config"])
    ground = ds.ground_variants[resolved.ground_variant]
    aerial = ds.aerial_variants[resolved.aerial_variant]
    out = []
    east = ds.aerial(resolved.aerial_variant).xy[:, 0].max()
    for i in range(train_cfg.other_cities):
        cfg = replace(
            base,
            seed=OTHER_CITY_SEEDS + 1000 * base.seed + i,
            extra_poses=train_cfg.other_city_extra_poses,
        )
        root = ensure_synthcity(
            cfg,
            [ground["fov_deg"]],
            [(aerial["altitude_m"], aerial["pitch_deg"])],
            data_root(),
        )
        other = load_dataset(root)
        seqs = [other.drive] + ([other.extra] if other.extra is not None else [])
        # Each city placed east of the last, so that neither the same-place
        # rule nor the neighbour positives join places of two cities that
        # share coordinates (and near enough for float32 distances).
        ox = other.aerial(resolved.aerial_variant).xy[:, 0]
        shift = np.array([east + CITY_GAP_M - ox.min(), 0.0])
        east = ox.max() + shift[0]
        out.extend(
            shifted(
                load_pairs(other, s, resolved.ground_variant, resolved.aerial_variant),
                shift,
            )
            for s in seqs
        )
    return out


def ensure_descriptors(
    resolved: Resolved, ds: Dataset, train_cfg, progress: bool = True
) -> Descriptors:
    """Descriptors of the drive and of every aerial image of the variant, from
    the project's network (cached per model and dataset)."""
    mdir = ensure_model(resolved, ds, train_cfg, progress)
    mkey = _file_hash(mdir / "model.safetensors")
    cache = data_root() / "descriptors" / dataset_key(resolved) / f"cvmnet-{mkey}.npz"
    build_once(
        cache, cache.is_file, lambda: _embed_all(resolved, ds, mdir, mkey, cache)
    )
    return load_descriptors(cache)


def _embed_all(resolved, ds, mdir: Path, mkey: str, cache: Path) -> None:
    from .pairs import read_aerial, read_ground
    from .train import embed_in_chunks, load_model

    model = load_model(mdir)
    gv, av = resolved.ground_variant, resolved.aerial_variant
    ground = embed_in_chunks(
        model, len(ds.drive), lambda rows: read_ground(ds.drive, gv, rows), "ground"
    )
    n_aerial = len(ds.aerial(av))

    def embed_aerial(allocate=None):
        return embed_in_chunks(
            model, n_aerial, lambda rows: read_aerial(ds, av, rows), "aerial", allocate
        )

    if n_aerial < LARGE_AERIAL:
        aerial = embed_aerial()
    else:  # straight into the memory-mapped file the set keeps beside it
        side = aerial_file(cache)
        with atomic_file(side) as tmp:
            mapped = embed_aerial(
                lambda shape: np.lib.format.open_memmap(
                    tmp, mode="w+", dtype=np.float32, shape=shape
                )
            )
            mapped.flush()
            del mapped
        aerial = np.load(side, mmap_mode="r", allow_pickle=False)
    meta = json.loads((mdir / "model.json").read_text())
    ident = {
        "name": "cvmnet-i",
        "preset": meta["preset"]["name"],
        "weights": mkey,
        "model_dir": str(mdir),
        "trained_on": ds.name,
    }
    Descriptors(ground, aerial, ident).save(cache)


def import_descriptors(
    resolved: Resolved, ds: Dataset, path: Path, aerial_path: Path | None = None
) -> tuple[Descriptors, Path]:
    """Descriptors made by another network, checked against the dataset and
    stored beside the project's own; returns them and where they went."""
    ground, aerial = read_external(path, aerial_path)
    n_extra = 0 if ds.extra is None else len(ds.extra)
    n_aerial = len(ds.aerial(resolved.aerial_variant))
    ground, aerial = check_against(
        ground, aerial, len(ds.drive), n_extra, n_aerial, path
    )
    key = _file_hash(path)
    ident = {"name": "imported", "file": str(path), "sha": key}
    out = data_root() / "descriptors" / dataset_key(resolved) / f"imported-{key}.npz"
    return Descriptors(ground, aerial, ident), Descriptors(ground, aerial, ident).save(
        out
    )


def descriptors_from_file(resolved: Resolved, ds: Dataset, path: Path) -> Descriptors:
    """``--descriptors FILE``: a project npz, or any importable file."""
    if path.suffix == ".npz":
        try:
            d = load_descriptors(path)
            n_aerial = len(ds.aerial(resolved.aerial_variant))
            n_extra = 0 if ds.extra is None else len(ds.extra)
            g, a = check_against(
                d.ground, d.aerial, len(ds.drive), n_extra, n_aerial, path
            )
            return Descriptors(g, a, d.model)
        except KeyError:
            pass
    if not path.is_file():
        raise CvgraphError(f"{path}: file not found")
    return import_descriptors(resolved, ds, path)[0]
