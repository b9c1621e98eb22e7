"""Runs with common random numbers: run r draws one odometry-noise realisation
and one start error, and every estimator in run r sees exactly those."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cvgraph_pf import Belief, Gaussian, Motion


@dataclass(frozen=True, eq=False)
class Run:
    """One realisation: noisy odometry increments ``(T-1, 2)`` and the start prior."""

    index: int
    motions: list[Motion]
    prior: Gaussian


def draw_runs(
    truth: np.ndarray,
    runs: int,
    odometry_sigma: float,
    start_sigma: float,
    seed: int,
    only: int | None = None,
) -> list[Run]:
    """The paper's noise: true increments plus N(0, σ²I) per step; a start prior
    of ``start_sigma`` whose mean is one draw off the truth. Run r depends on
    (seed, r) alone, so ``only=r`` draws just that one."""
    out = []
    delta = np.diff(truth, axis=0)
    for r in range(runs) if only is None else [only]:
        rng = np.random.default_rng([seed, r])
        noisy = delta + rng.normal(0.0, odometry_sigma, delta.shape)
        motions = [Motion.isotropic(d, odometry_sigma) for d in noisy]
        start = truth[0] + rng.normal(0.0, start_sigma, 2)
        out.append(Run(r, motions, Gaussian.isotropic(start, start_sigma)))
    return out


@dataclass(frozen=True, eq=False)
class Track:
    """Stacked beliefs: ``mean (T, 2)``, ``cov (T, 2, 2)``, seconds per step;
    after a global start, the step it converged at (None: never) and the
    metres driven until then."""

    mean: np.ndarray
    cov: np.ndarray
    step_s: np.ndarray
    started_at: int | None = None
    started_m: float | None = None

    @classmethod
    def from_beliefs(cls, beliefs: list[Belief], step_s: np.ndarray) -> Track:
        return cls(
            np.array([b.mean for b in beliefs]),
            np.array([b.cov for b in beliefs]),
            np.asarray(step_s),
        )


def run_estimator(estimator, run: Run, evidence) -> Track:
    """Start at the run's prior, step through its odometry and the evidence
    (``evidence[t]``, first image included), and stack the beliefs; when the
    estimator ``answers_at_end`` (a batch smoother), its ``track()`` replaces
    them at the end."""
    beliefs, times = [], []
    t0 = time.perf_counter()
    estimator.start(run.prior)
    beliefs.append(estimator.step(None, evidence[0]))
    times.append(time.perf_counter() - t0)
    for t, motion in enumerate(run.motions, start=1):
        t0 = time.perf_counter()
        beliefs.append(estimator.step(motion, evidence[t]))
        times.append(time.perf_counter() - t0)
    if getattr(estimator, "answers_at_end", False):
        t0 = time.perf_counter()
        beliefs = estimator.track()
        times[-1] += time.perf_counter() - t0
    return Track.from_beliefs(beliefs, np.array(times))


def run_batched(batch, runs: list[Run], evidence) -> list[Track]:
    """``run_estimator`` for every run at once (a ``cvgraph_pf.BatchedFilters``
    of one filter per run): each run's beliefs are its lone filter's; each
    step's time is the batch's, shared equally by the runs."""
    beliefs = [[] for _ in runs]
    times = []
    t0 = time.perf_counter()
    batch.start([r.prior for r in runs])
    for b, out in zip(
        batch.step([None] * len(runs), evidence[0]), beliefs, strict=True
    ):
        out.append(b)
    times.append(time.perf_counter() - t0)
    for t in range(1, len(runs[0].motions) + 1):
        t0 = time.perf_counter()
        step = batch.step([r.motions[t - 1] for r in runs], evidence[t])
        times.append(time.perf_counter() - t0)
        for b, out in zip(step, beliefs, strict=True):
            out.append(b)
    share = np.array(times) / len(runs)
    return [Track.from_beliefs(b, share) for b in beliefs]
