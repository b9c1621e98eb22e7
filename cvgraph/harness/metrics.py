"""Per-step errors and consistency of a track against the ground truth."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field, fields

import numpy as np
from scipy.stats import chi2

# A field that is the same for every run of a method on a drive (it depends on
# the drive alone) is carried over, not averaged, when runs are summarised.
_PER_DRIVE = {"per_drive": True}


@dataclass(frozen=True)
class TrackMetrics:
    """A track scored against the ground truth; the field names are the
    metric names of every table, CSV and JSON. Optional fields are None when
    the input lacks what they need (a heading, step times)."""

    n_steps: int = field(metadata=_PER_DRIVE)
    mean_error: float
    std_error: float
    rmse: float
    median_error: float
    max_error: float
    mean_abs_x: float
    mean_abs_y: float
    mean_abs_lateral: float | None
    mean_abs_longitudinal: float | None
    within_3sigma_x: float
    within_3sigma_y: float
    nees: float
    # Per step, which autocorrelated errors along a drive do not invalidate:
    # the share of steps whose NEES is within the χ²₂ 95 % point (a
    # consistent estimator has about 0.95), and the median NEES (about 1.39).
    # (No χ² bounds on the mean NEES: they assume independent steps, and the
    # errors along a drive are strongly autocorrelated.)
    nees_within_95: float
    median_nees: float
    within_5m: float
    within_10m: float
    within_25m: float
    step_ms: float | None
    # The 99th percentile of the time per step: the rare slow steps (a
    # relinearisation, a restart) a median hides.
    step_ms_p99: float | None = None
    # After a global start (None otherwise): the step and metres it converged
    # at (None when it never did), whether it never did, whether within 100
    # steps, and the mean error from that step on.
    start_steps: float | None = None
    start_metres: float | None = None
    start_never: float | None = None
    start_within_100: float | None = None
    error_after_start: float | None = None

    def as_dict(self) -> dict:
        """The metrics that are set, by name."""
        return {k: v for k, v in asdict(self).items() if v is not None}

    @staticmethod
    def summarise(per_run: list[dict]) -> dict:
        """Runs of one method on one drive: each metric averaged over the runs
        that have it (those of the drive alone carried over), and ``runs``."""
        out: dict = {"runs": len(per_run)}
        for f in fields(TrackMetrics):
            vals = [r[f.name] for r in per_run if f.name in r]
            if vals:
                out[f.name] = (
                    vals[0] if f.metadata.get("per_drive") else float(np.mean(vals))
                )
        return out


METRIC_KEYS = tuple(f.name for f in fields(TrackMetrics))
NEES_95 = float(chi2.ppf(0.95, 2))  # 5.991: the 95 % point of χ² with 2 dof
RECALL_RADII = tuple(
    float(k[len("within_") : -1])
    for k in METRIC_KEYS
    if re.fullmatch(r"within_\d+m", k)
)


def step_errors(truth: np.ndarray, mean: np.ndarray, yaw: np.ndarray | None) -> dict:
    """Per-step error components: ``ex, ey`` (world), ``lateral`` (left of the
    heading, positive) and ``longitudinal`` (ahead, positive) when ``yaw`` is known."""
    err = mean - truth
    out = {"ex": err[:, 0], "ey": err[:, 1], "error": np.linalg.norm(err, axis=1)}
    if yaw is not None:
        c, s = np.cos(yaw), np.sin(yaw)
        out["longitudinal"] = c * err[:, 0] + s * err[:, 1]
        out["lateral"] = -s * err[:, 0] + c * err[:, 1]
    return out


def nees_values(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared per step (2 degrees of freedom).

    A collapsed particle cloud has a singular covariance: it is regularised by
    1 mm² so that a confident, wrong estimate scores huge, never NaN.
    """
    reg = cov + np.eye(2) * 1e-6
    return np.einsum("ti,ti->t", err, np.linalg.solve(reg, err[..., None])[..., 0])


def _start_fields(dist: np.ndarray, start) -> dict:
    if start is None:
        return {}
    step, metres = start
    if step is None:
        return {"start_never": 1.0, "start_within_100": 0.0}
    return {
        "start_steps": float(step),
        "start_metres": float(metres),
        "start_never": 0.0,
        "start_within_100": float(step <= 100),
        "error_after_start": float(dist[step:].mean()),
    }


def track_metrics(
    truth: np.ndarray,
    mean: np.ndarray,
    cov: np.ndarray,
    yaw: np.ndarray | None = None,
    step_s: np.ndarray | None = None,
    start: tuple[int | None, float | None] | None = None,
) -> TrackMetrics:
    """L2 error statistics, X/Y and lateral/longitudinal errors, the share of
    steps inside ±3σ per axis, the NEES (mean, median, share of steps within
    the χ²₂ 95 % point), the share within each of RECALL_RADII, the median
    and 99th-percentile time per step; with ``start`` (a global start's step
    and metres), how it converged."""
    e = step_errors(truth, mean, yaw)
    dist = e["error"]
    sigma = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    inside = np.abs(mean - truth) <= 3.0 * sigma
    nees = nees_values(mean - truth, cov)
    n = len(truth)
    within = {f"within_{int(r)}m": float((dist <= r).mean()) for r in RECALL_RADII}
    return TrackMetrics(
        n_steps=int(n),
        mean_error=float(dist.mean()),
        std_error=float(dist.std()),
        rmse=float(np.sqrt((dist**2).mean())),
        median_error=float(np.median(dist)),
        max_error=float(dist.max()),
        mean_abs_x=float(np.abs(e["ex"]).mean()),
        mean_abs_y=float(np.abs(e["ey"]).mean()),
        mean_abs_lateral=None if yaw is None else float(np.abs(e["lateral"]).mean()),
        mean_abs_longitudinal=(
            None if yaw is None else float(np.abs(e["longitudinal"]).mean())
        ),
        within_3sigma_x=float(inside[:, 0].mean()),
        within_3sigma_y=float(inside[:, 1].mean()),
        nees=float(nees.mean()),
        nees_within_95=float((nees <= NEES_95).mean()),
        median_nees=float(np.median(nees)),
        step_ms=None if step_s is None else float(np.median(step_s) * 1e3),
        step_ms_p99=None if step_s is None else float(np.percentile(step_s, 99) * 1e3),
        **within,
        **_start_fields(dist, start),
    )
