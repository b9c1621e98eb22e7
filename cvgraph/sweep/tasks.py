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

from ..io import build_once, write_json

# Settings that decide the descriptors; everything else only changes the runs.
DESCRIPTOR_PREFIXES = ("dataset.", "synthcity.", "train.")
# Bumped when a result's meaning changes for the same settings and weights
# (2: the test drive against the test split's aerial images, fix accuracy).
# 3: per-step NEES consistency (nees_within_95, median_nees); 4: no NEES
# bounds, methods as estimator:model
RESULT_FORMAT = 4


def descriptor_sets(sets: list[str]) -> list[str]:
    return [s for s in sets if s.startswith(DESCRIPTOR_PREFIXES)]


def _config(sets: list[str], data_root: str, threads: int):
    os.environ["CVGRAPH_DATA"] = data_root
    from .spec import task_config

    return task_config(sets, threads)


def prepare(sets: list[str], data_root: str, threads: int) -> dict:
    """Dataset variant, trained model and descriptors for these settings; the
    weights' hash names the network in the results."""
    from ..data.registry import resolve
    from ..descriptors.pipeline import ensure_descriptors

    cfg = _config(sets, data_root, threads)
    resolved = resolve("synthcity", cfg)
    desc = ensure_descriptors(resolved, resolved.load(), cfg.train, progress=False)
    return {"weights": desc.model.get("weights", "")}


@functools.lru_cache(maxsize=8)
def _split_inputs(
    dsets: tuple[str, ...],
    data_root: str,
    threads: int,
    split: str,
    evidence: tuple[tuple[str, object], ...],
):
    """A split's poses, aerial map, evidence and the evidence's quality, kept
    per worker process: every job of a network reuses them instead of
    reloading the dataset and its descriptors and searching again (the evidence
    itself is read-only). ``evidence`` holds the cell's settings that decide
    them (``evidence.*``, ``ppf.k``, ``ppf.bandwidth``)."""
    from ..data.registry import resolve
    from ..descriptors.pipeline import ensure_descriptors
    from ..evidence.report import evidence_report, split_inputs

    cfg = _config([*dsets, *(f"{k}={v}" for k, v in evidence)], data_root, threads)
    resolved = resolve("synthcity", cfg)
    ds = resolved.load()
    desc = ensure_descriptors(resolved, ds, cfg.train, progress=False)
    inputs = split_inputs(ds, split, resolved.aerial_variant, desc, cfg.evidence)
    report = evidence_report(ds, split, resolved.aerial_variant, desc, inputs, cfg)
    return inputs, report.summary()


def result_key(
    sets: list[str], method: str, run: int, splits: list[str], weights: str
) -> str:
    blob = json.dumps([RESULT_FORMAT, sorted(sets), method, run, list(splits), weights])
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
    # A retried task, or a second sweep on the same store, waits for the one
    # computing this result and then finds it.
    build_once(
        out,
        out.is_file,
        lambda: _compute_cell(
            sets, method, run, splits, data_root, threads, prep, out, label
        ),
    )
    return str(out)


def _compute_cell(sets, method, run, splits, data_root, threads, prep, out, label):
    from ..harness.metrics import track_metrics
    from ..harness.scenario import evaluate, realisations, step_interval

    cfg = _config(sets, data_root, threads)
    rows = []
    for split in splits:
        inputs, quality = _split_inputs(
            tuple(descriptor_sets(sets)),
            data_root,
            threads,
            split,
            (
                ("evidence.database", cfg.evidence.database),
                ("evidence.k_max", cfg.evidence.k_max),
                ("evidence.index", cfg.evidence.index),
                ("ppf.k", cfg.ppf.k),
                ("ppf.bandwidth", cfg.ppf.bandwidth),
            ),
        )
        seq, evidence, amap = inputs.seq, inputs.evidence, inputs.aerial_map
        realisation = realisations(
            seq, evidence, amap, cfg, run + 1, cfg.start.mode, only=run
        )[0]
        track = evaluate(method, cfg, amap, evidence, realisation, step_interval(seq))
        m = track_metrics(seq.xy, track.mean, track.cov, seq.yaw, track.step_s)
        rows.append(
            {
                **label,
                "run": run,
                "split": split,
                **m.as_dict(),
                "model": prep["weights"],
                # The row's split against the cell's database (recall, fixes).
                **quality,
            }
        )
    write_json(out, rows, indent=None)
