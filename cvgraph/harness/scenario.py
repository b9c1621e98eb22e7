"""The pieces of one evaluation, shared by ``cvgraph compare`` and the sweeps:
a split's runs and one estimator's track (its aerial map and evidence come from
``cvgraph.evidence.report.split_inputs``)."""

from __future__ import annotations

import dataclasses
import itertools
import zlib

import numpy as np

import cvgraph_pf as pf
from cvgraph_pf import settings_for
from cvgraph_pf.global_start import GlobalStart

from ..errors import CvgraphError
from . import methods as registry
from .runs import Run, Track, draw_runs, run_batched, run_estimator


def realisations(
    seq,
    evidence,
    amap: pf.AerialMap,
    cfg,
    runs: int,
    start: str,
    only: int | None = None,
) -> list[Run]:
    """``runs`` noise realisations (or just run ``only``); with an unknown start
    every run (and every method) starts from the first query's fix."""
    out = draw_runs(seq.xy, runs, cfg.odometry.sigma, cfg.start.sigma, cfg.seed, only)
    if start == "unknown":
        prior, _ = pf.prior_from_query(
            amap,
            evidence[0],
            cfg.start.unknown_k,
            cfg.start.unknown_sigma,
            cfg.ppf.bandwidth,
        )
        out = [Run(r.index, r.motions, prior) for r in out]
    if seq.imu is not None:
        segments = imu_segments(seq)
        out = [
            Run(
                r.index,
                [
                    pf.ImuMotion.of(m, s)
                    for m, s in zip(r.motions, segments, strict=True)
                ],
                r.prior,
            )
            for r in out
        ]
    return out


def imu_segments(seq) -> list[pf.ImuSegment]:
    """The drive's IMU between consecutive image times: the sample in force
    at the first time and every sample before the second."""
    imu, t = seq.imu, np.asarray(seq.t, dtype=np.float64)
    out = []
    for t0, t1 in itertools.pairwise(t):
        lo = max(int(np.searchsorted(imu.t, t0, side="right")) - 1, 0)
        hi = int(np.searchsorted(imu.t, t1, side="left"))
        if hi <= lo:
            raise CvgraphError(
                f"{seq.name}: no IMU samples between t = {t0} and {t1} (imu.csv)"
            )
        out.append(
            pf.ImuSegment(
                float(t0), float(t1), imu.t[lo:hi], imu.acc[lo:hi], imu.gyro[lo:hi]
            )
        )
    return out


def step_interval(seq) -> float:
    """The drive's step interval (s): the median of its timestamps' differences,
    to the microsecond (the precision the dataset format stores)."""
    dt = np.diff(np.asarray(seq.t, dtype=np.float64))
    if dt.size == 0 or not np.isfinite(dt).all() or (dt <= 0).any():
        raise CvgraphError(
            f"{seq.name}: timestamps must increase from pose to pose (column t)"
        )
    return round(float(np.median(dt)), 6)


def global_start(make, cfg, amap: pf.AerialMap) -> GlobalStart:
    """``make()``'s estimator behind the global start of ``cfg.start``."""
    own = settings_for(GlobalStart.__init__, cfg.start, ("make", "aerial_map", "model"))
    model = pf.MixtureFix.from_config(cfg.graph, cfg.ppf)
    return GlobalStart(make, amap, model, start_sigma=cfg.start.unknown_sigma, **own)


def _rng(method: str, cfg, run: Run) -> np.random.Generator:
    """A method's own randomness in one run: seeded from (seed, run, method)."""
    seed = zlib.crc32(registry.seed_name(method).encode())
    return np.random.default_rng([cfg.seed, run.index, seed])


def _checked(track: Track, method: str) -> Track:
    if not np.isfinite(track.mean).all():
        raise CvgraphError(f"{method}: produced a non-finite estimate")
    return track


def evaluate_runs(
    method: str,
    cfg,
    amap: pf.AerialMap,
    evidence,
    runs: list[Run],
    step_s: float,
    start: str = "known",
) -> list[Track]:
    """``evaluate`` for every run; a particle filter's runs (``compare.batch_runs``,
    known or unknown start, resampling every step) are stepped together, each
    run's numbers exactly its own (``cvgraph_pf.BatchedFilters``)."""
    batched = (
        cfg.compare.batch_runs
        and start != "global"
        and len(runs) > 1
        and registry.spec(method, cfg.compare.custom).startswith("pf:")
        and cfg.filter.resample_below_ess is None
    )
    if not batched:
        return [evaluate(method, cfg, amap, evidence, r, step_s, start) for r in runs]
    filters = [
        registry.build(method, cfg, amap, _rng(method, cfg, r), step_s) for r in runs
    ]
    tracks = run_batched(pf.BatchedFilters(filters), runs, evidence)
    return [_checked(track, method) for track in tracks]


def evaluate(
    method: str,
    cfg,
    amap: pf.AerialMap,
    evidence,
    run: Run,
    step_s: float,
    start: str = "known",
) -> Track:
    """One method on one run of a drive whose steps are ``step_s`` apart; its
    own randomness seeded from (seed, run, method). With ``start="global"``
    the method starts where the global start converges."""
    rng = _rng(method, cfg, run)

    def make():
        return registry.build(method, cfg, amap, rng, step_s)

    est = global_start(make, cfg, amap) if start == "global" else make()
    track = run_estimator(est, run, evidence)
    if start == "global":
        track = dataclasses.replace(
            track, started_at=est.converged_step, started_m=est.converged_metres
        )
    return _checked(track, method)
