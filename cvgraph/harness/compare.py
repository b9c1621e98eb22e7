"""``cvgraph compare``: every method on the same descriptors, the same noise and
the same start, per evaluation split and run; results written atomically."""

from __future__ import annotations

import dataclasses
import logging
import os
import platform
import shutil
import subprocess
import zlib
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from tqdm import tqdm

import cvgraph_pf as pf

from .. import __version__
from ..data.registry import resolve
from ..errors import CvgraphError
from ..evidence.steps import DriveEvidence
from . import methods as registry
from .files import write_errors_csv, write_json, write_metrics_csv, write_tum
from .metrics import step_errors, track_metrics
from .runs import Run, draw_runs, run_estimator

logger = logging.getLogger("cvgraph")
SUMMARY = (
    "n_steps",
    "mean_error",
    "std_error",
    "rmse",
    "median_error",
    "max_error",
    "mean_abs_x",
    "mean_abs_y",
    "mean_abs_lateral",
    "mean_abs_longitudinal",
    "within_3sigma_x",
    "within_3sigma_y",
    "nees",
    "within_5m",
    "within_10m",
    "within_25m",
    "step_ms",
)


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


def _summarise(per_run: list[dict]) -> dict:
    out = {"runs": len(per_run)}
    for key in SUMMARY:
        vals = [r[key] for r in per_run if key in r]
        if vals:
            out[key] = float(np.mean(vals)) if key != "n_steps" else int(vals[0])
    out["nees_bounds"] = per_run[0]["nees_bounds"]
    return out


def run_comparison(
    cfg,
    dataset: str,
    methods: list[str],
    runs: int,
    start: str,
    out: Path,
    descriptors: Path | None = None,
    progress: bool = True,
) -> dict:
    """Run the comparison and write ``out`` (complete, or not at all)."""
    if out.exists():
        raise CvgraphError(f"{out}: already exists; choose another --out or remove it")
    if runs < 1:
        raise CvgraphError(f"--runs: must be ≥ 1, got {runs}")
    if start not in ("known", "unknown"):
        raise CvgraphError(f"--start: known or unknown, got {start!r}")
    resolved = resolve(dataset, cfg)
    if resolved.source == "kitti_imu":
        raise CvgraphError(
            "compare: kitti_imu has no images to match; see cvgraph.graph.imu"
        )
    ds = resolved.load()
    desc = _descriptors(resolved, ds, cfg, descriptors, progress)
    aerial = ds.aerial(resolved.aerial_variant)
    rows = aerial.positions(ds.drive.aerial_id)
    amap = pf.AerialMap(aerial.xy[rows], desc.aerial[rows])  # the drive's aerial map

    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "trajectories").mkdir(parents=True)
    try:
        result = _compare(
            cfg, ds, resolved, desc, amap, methods, runs, start, tmp, progress
        )
        result["descriptors"] = desc.model
        result["dataset"] = {
            "name": dataset,
            "path": str(ds.root),
            "ground_variant": resolved.ground_variant,
            "aerial_variant": resolved.aerial_variant,
        }
        meta = ds.manifest.get("map")
        if meta and (ds.root / meta["file"]).is_file():
            shutil.copyfile(ds.root / meta["file"], tmp / "map.png")
            result["map"] = meta
        write_json(tmp / "results.json", result)
        from ..plots.compare import draw_all

        draw_all(tmp)
        out.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    result["out"] = str(out)
    return result


def _compare(
    cfg, ds, resolved, desc, amap, methods, runs, start, tmp, progress
) -> dict:
    records, per_run_all, blocks = [], [], []
    started = datetime.now(UTC).isoformat(timespec="seconds")
    bar = tqdm(
        total=len(resolved.splits) * len(methods) * runs,
        desc="compare",
        disable=not progress or None,
        leave=False,
    )
    for split in resolved.splits:
        seq = ds.split(split)
        mask = np.isin(ds.drive.ids, seq.ids)
        truth, yaw, t = seq.xy, seq.yaw, seq.t
        evidence = DriveEvidence(
            amap, desc.ground[mask], cfg.evidence.k_max, cfg.evidence.index
        )
        realisations = draw_runs(
            truth, runs, cfg.odometry.sigma, cfg.start.sigma, cfg.seed
        )
        if start == "unknown":
            prior, _ = pf.prior_from_query(
                amap,
                evidence[0],
                cfg.start.unknown_k,
                cfg.start.unknown_sigma,
                cfg.ppf.bandwidth,
            )
            realisations = [Run(r.index, r.motions, prior) for r in realisations]
        write_tum(tmp / "trajectories" / f"{split}_ground_truth.tum", t, truth, yaw)
        for method in methods:
            per_run = []
            for run in realisations:
                rng = np.random.default_rng(
                    [cfg.seed, run.index, zlib.crc32(method.encode())]
                )
                est = registry.build(method, cfg, amap, rng)
                track = run_estimator(
                    est, run, evidence, smoothed=registry.smoothed(method)
                )
                if not np.isfinite(track.mean).all():
                    raise CvgraphError(
                        f"compare: {method} produced a non-finite estimate"
                    )
                m = track_metrics(truth, track.mean, track.cov, yaw, track.step_s)
                per_run.append(m)
                per_run_all.append(
                    {"split": split, "method": method, "run": run.index, **m}
                )
                write_tum(
                    tmp / "trajectories" / f"{split}_{method}_run{run.index}.tum",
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
            records.append({"method": method, "split": split, **_summarise(per_run)})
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
        "start": start,
        "metrics": records,
        "per_run": per_run_all,
    }
