"""``cvgraph compare``: every method on the same descriptors, the same noise and
the same start, per evaluation split and run; results written atomically."""

from __future__ import annotations

import dataclasses
import logging
import platform
import shutil
import subprocess
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import __version__
from ..data.registry import resolve
from ..errors import CvgraphError
from ..io import atomic_dir, write_json
from .files import trajectory_file, write_errors_csv, write_metrics_csv, write_tum
from .methods import check as check_methods
from .methods import spec
from .metrics import TrackMetrics, step_errors, track_metrics
from .scenario import evaluate_runs, realisations, step_interval

logger = logging.getLogger("cvgraph")


def _versions() -> dict:
    import faiss
    import gtsam
    import torch

    return {
        "cvgraph": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gtsam": getattr(gtsam, "__version__", "?"),
        "torch": torch.__version__,
        "faiss": faiss.__version__,
    }


def _git_sha() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
        )
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _descriptors(resolved, ds, cfg, descriptors: Path | None, progress: bool):
    from ..descriptors.pipeline import descriptors_from_file, ensure_descriptors

    if descriptors is not None:
        return descriptors_from_file(resolved, ds, Path(descriptors))
    return ensure_descriptors(resolved, ds, cfg.train, progress=progress)


def run_comparison(
    cfg,
    dataset: str,
    methods: list[str],
    runs: int,
    start: str,
    out: Path,
    descriptors: Path | None = None,
    progress: bool = True,
    finish: Callable[[Path], object] | None = None,
) -> dict:
    """Run the comparison and write ``out`` (complete, or not at all).

    ``finish(folder)`` runs on the finished folder before it is published
    (the command line draws the figures there), so that a failure in it
    leaves nothing behind either."""
    if out.exists():
        raise CvgraphError(f"{out}: already exists; choose another --out or remove it")
    if runs < 1:
        raise CvgraphError(f"--runs: must be ≥ 1, got {runs}")
    if start not in ("known", "unknown", "global"):
        raise CvgraphError(f"--start: known, unknown or global, got {start!r}")
    check_methods(methods, cfg.compare.custom)
    resolved = resolve(dataset, cfg)
    if resolved.source == "kitti_imu":
        raise CvgraphError(
            "compare: kitti_imu has no images to match; see cvgraph.graph.imu"
        )
    # With descriptors from a file no image is ever read, so none need exist
    # (a region's map of a million tiles may come as descriptors alone).
    ds = resolved.load(check_image_files=descriptors is None)
    if ds.manifest.get("drive") is False:
        raise CvgraphError(
            f"compare: {ds.root} holds geotagged pairs without a drive "
            f"({ds.manifest.get('source', {}).get('layout', 'pairs')}); use it with "
            "`cvgraph train` and `cvgraph recall`"
        )
    desc = _descriptors(resolved, ds, cfg, descriptors, progress)

    with atomic_dir(out) as tmp:
        (tmp / "trajectories").mkdir()
        result = _compare(cfg, ds, resolved, desc, methods, runs, start, tmp, progress)
        result["descriptors"] = desc.model
        result["dataset"] = {
            "name": dataset,
            "path": str(ds.root),
            "ground_variant": resolved.ground_variant,
            "aerial_variant": resolved.aerial_variant,
            "database": cfg.evidence.database,
        }
        meta = ds.manifest.get("map")
        if meta and (ds.root / meta["file"]).is_file():
            shutil.copyfile(ds.root / meta["file"], tmp / "map.png")
            result["map"] = meta
        write_json(tmp / "results.json", result)
        if finish is not None:
            finish(tmp)
    result["out"] = str(out)
    return result


def _compare(cfg, ds, resolved, desc, methods, runs, start, tmp, progress) -> dict:
    from ..evidence.report import evidence_report, split_inputs

    records, per_run_all, blocks, quality = [], [], [], {}
    started = datetime.now(UTC).isoformat(timespec="seconds")
    bar = tqdm(
        total=len(resolved.splits) * len(methods) * runs,
        desc="compare",
        disable=not progress or None,
        leave=False,
    )
    for split in resolved.splits:
        inputs = split_inputs(ds, split, resolved.aerial_variant, desc, cfg.evidence)
        seq, evidence, amap = inputs.seq, inputs.evidence, inputs.aerial_map
        report = evidence_report(ds, split, resolved.aerial_variant, desc, inputs, cfg)
        quality[split] = report.summary()
        truth, yaw, t = seq.xy, seq.yaw, seq.t
        runs_ = realisations(seq, evidence, amap, cfg, runs, start)
        step_s = step_interval(seq)
        write_tum(tmp / "trajectories" / trajectory_file(split), t, truth, yaw)
        for method in methods:
            per_run = []
            tracks = evaluate_runs(method, cfg, amap, evidence, runs_, step_s, start)
            for run, track in zip(runs_, tracks, strict=True):
                m = track_metrics(
                    truth,
                    track.mean,
                    track.cov,
                    yaw,
                    track.step_s,
                    (track.started_at, track.started_m) if start == "global" else None,
                ).as_dict()
                per_run.append(m)
                per_run_all.append(
                    {"split": split, "method": method, "run": run.index, **m}
                )
                write_tum(
                    tmp / "trajectories" / trajectory_file(split, method, run.index),
                    t,
                    track.mean,
                )
                e = step_errors(truth, track.mean, yaw)
                sd = np.sqrt(np.clip(np.diagonal(track.cov, axis1=1, axis2=2), 0, None))
                blocks.append(
                    {
                        "split": split,
                        "method": method,
                        "run": run.index,
                        "t": t,
                        "ex": e["ex"],
                        "ey": e["ey"],
                        "sx": sd[:, 0],
                        "sy": sd[:, 1],
                        "lateral": e["lateral"],
                        "longitudinal": e["longitudinal"],
                    }
                )
                bar.update(1)
            records.append(
                {"method": method, "split": split, **TrackMetrics.summarise(per_run)}
            )
    bar.close()
    write_metrics_csv(tmp / "metrics.csv", records)
    write_errors_csv(tmp / "errors.csv", blocks)
    return {
        "started": started,
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        "git_sha": _git_sha(),
        "versions": _versions(),
        "config": dataclasses.asdict(cfg),
        "splits": list(resolved.splits),
        "methods": list(methods),
        "method_specs": {m: spec(m, cfg.compare.custom) for m in methods},
        "start": start,
        "evidence": quality,
        "metrics": records,
        "per_run": per_run_all,
    }
