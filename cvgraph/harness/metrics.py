"""Per-step errors and consistency of a track against the ground truth."""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2


def track_metrics(truth: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> dict:
    """L2 error statistics, the share of steps inside ±3σ per axis, and the
    average NEES with its two-sided 95 % χ² bounds (2 degrees of freedom)."""
    err = mean - truth
    dist = np.linalg.norm(err, axis=1)
    sigma = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    inside = np.abs(err) <= 3.0 * sigma
    # A collapsed particle cloud has a singular covariance: regularise by 1 mm²
    # so that a confident, wrong estimate scores a huge NEES, never a NaN.
    reg = cov + np.eye(2) * 1e-6
    nees = np.einsum("ti,ti->t", err, np.linalg.solve(reg, err[..., None])[..., 0])
    n = len(truth)
    return {
        "n_steps": int(n),
        "mean_error": float(dist.mean()),
        "std_error": float(dist.std()),
        "rmse": float(np.sqrt((dist**2).mean())),
        "median_error": float(np.median(dist)),
        "max_error": float(dist.max()),
        "within_3sigma_x": float(inside[:, 0].mean()),
        "within_3sigma_y": float(inside[:, 1].mean()),
        "nees": float(nees.mean()),
        "nees_bounds": [
            float(chi2.ppf(0.025, 2 * n) / n),
            float(chi2.ppf(0.975, 2 * n) / n),
        ],
    }
