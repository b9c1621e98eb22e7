"""Per-step errors and consistency of a track against the ground truth."""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

RECALL_RADII = (5.0, 10.0, 25.0)
# The scalar metrics of a track, in the order tables show them.
METRIC_KEYS = (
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


def track_metrics(
    truth: np.ndarray,
    mean: np.ndarray,
    cov: np.ndarray,
    yaw: np.ndarray | None = None,
    step_s: np.ndarray | None = None,
) -> dict:
    """L2 error statistics, X/Y and lateral/longitudinal errors, the share of
    steps inside ±3σ per axis, the average NEES with its two-sided 95 % χ²
    bounds, recall within 5/10/25 m, and the median time per step."""
    e = step_errors(truth, mean, yaw)
    dist = e["error"]
    sigma = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    inside = np.abs(mean - truth) <= 3.0 * sigma
    nees = nees_values(mean - truth, cov)
    n = len(truth)
    out = {
        "n_steps": int(n),
        "mean_error": float(dist.mean()),
        "std_error": float(dist.std()),
        "rmse": float(np.sqrt((dist**2).mean())),
        "median_error": float(np.median(dist)),
        "max_error": float(dist.max()),
        "mean_abs_x": float(np.abs(e["ex"]).mean()),
        "mean_abs_y": float(np.abs(e["ey"]).mean()),
        "within_3sigma_x": float(inside[:, 0].mean()),
        "within_3sigma_y": float(inside[:, 1].mean()),
        "nees": float(nees.mean()),
        "nees_bounds": [
            float(chi2.ppf(0.025, 2 * n) / n),
            float(chi2.ppf(0.975, 2 * n) / n),
        ],
    }
    if yaw is not None:
        out["mean_abs_lateral"] = float(np.abs(e["lateral"]).mean())
        out["mean_abs_longitudinal"] = float(np.abs(e["longitudinal"]).mean())
    for r in RECALL_RADII:
        out[f"within_{int(r)}m"] = float((dist <= r).mean())
    if step_s is not None:
        out["step_ms"] = float(np.median(step_s) * 1e3)
    return out
