"""The work of a sweep, as plain functions a Dask worker (or this process) runs.

Every artefact is content-addressed and written under a temporary name, then
renamed: the dataset variant and the model and descriptors (by the data and
descriptor stages themselves), and each (cell, run) result here. A killed run
leaves at most temporary files, never a half artefact taken for a whole one.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

# Settings that decide the descriptors; everything else only changes the runs.
DESCRIPTOR_PREFIXES = ("dataset.", "synthcity.", "train.")


def descriptor_sets(sets: list[str]) -> list[str]:
    return [s for s in sets if s.startswith(DESCRIPTOR_PREFIXES)]


def _config(sets: list[str], data_root: str, threads: int):
    os.environ["CVGRAPH_DATA"] = data_root
    from ..config import load_config

    return load_config(None, [*sets, f"train.threads={threads}"])


def prepare(sets: list[str], data_root: str, threads: int) -> dict:
    """Dataset variant, trained model and descriptors for these settings, and
    the model's retrieval recall on the test split."""
    from ..data.registry import resolve
    from ..descriptors.pipeline import ensure_descriptors
    from ..evidence.recall import split_recall

    cfg = _config(sets, data_root, threads)
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    train_xy = np.vstack([ds.split("train").xy] + ([ds.extra.xy] if ds.extra else []))
    rec = split_recall(ds, "test", resolved.aerial_variant, desc, far_from=train_xy)
    return {
        "weights": desc.model.get("weights", ""),
        "recall_top1pct": rec["recall_top1pct"],
        "recall_top10pct": rec["recall_top10pct"],
    }


@functools.lru_cache(maxsize=8)
def _split_inputs(
    dsets: tuple[str, ...],
    data_root: str,
    threads: int,
    split: str,
    k_max: int,
    index: str,
):
    """A split's poses, evidence and aerial map, kept per worker process: every
    job of a network reuses them instead of reloading the dataset and its
    descriptors and searching again (the evidence itself is read-only)."""
    from types import SimpleNamespace

    from ..data.registry import resolve
    from ..descriptors.pipeline import ensure_descriptors
    from ..harness.scenario import drive_map, split_evidence

    cfg = _config(list(dsets), data_root, threads)
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    amap = drive_map(ds, resolved.aerial_variant, desc)
    evidence_cfg = SimpleNamespace(evidence=SimpleNamespace(k_max=k_max, index=index))
    seq, evidence = split_evidence(ds, split, desc, amap, evidence_cfg)
    return seq, evidence, amap


def result_key(
    sets: list[str], method: str, run: int, splits: list[str], weights: str
) -> str:
    blob = json.dumps([sorted(sets), method, run, list(splits), weights])
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def run_cell(
    sets: list[str],
    method: str,
    run: int,
    splits: list[str],
    data_root: str,
    threads: int,
    prep: dict,
    store: str,
    label: dict,
) -> str:
    """One method, one noise realisation, every split: rows of metrics, saved
    to ``<store>/runs/<key>.json`` (skipped when it already exists)."""
    out = (
        Path(store)
        / "runs"
        / f"{result_key(sets, method, run, splits, prep['weights'])}.json"
    )
    if out.is_file():
        return str(out)
    from ..harness.metrics import track_metrics
    from ..harness.scenario import evaluate, realisations

    cfg = _config(sets, data_root, threads)
    rows = []
    for split in splits:
        seq, evidence, amap = _split_inputs(
            tuple(descriptor_sets(sets)),
            data_root,
            threads,
            split,
            cfg.evidence.k_max,
            cfg.evidence.index,
        )
        realisation = realisations(
            seq, evidence, amap, cfg, run + 1, cfg.start.mode, only=run
        )[0]
        track = evaluate(method, cfg, amap, evidence, realisation)
        m = track_metrics(seq.xy, track.mean, track.cov, seq.yaw, track.step_s)
        lo, hi = m.pop("nees_bounds")
        rows.append(
            {
                **label,
                "run": run,
                "split": split,
                **m,
                "nees_low": lo,
                "nees_high": hi,
                "model": prep["weights"],
                "recall_top1pct": prep["recall_top1pct"],
                "recall_top10pct": prep["recall_top10pct"],
            }
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(rows, default=float))
    os.replace(tmp, out)
    return str(out)
