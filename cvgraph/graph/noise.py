"""GTSAM noise models: Gaussian from a covariance, robust kernels by name."""

from __future__ import annotations

import gtsam
import numpy as np

from ..errors import CvgraphError

# Default kernel widths in whitened units (σ): the usual 95 %-efficiency choices.
KERNELS = {"huber": 1.345, "cauchy": 2.385, "gm": 1.0, "dcs": 1.0}


def gaussian(cov: np.ndarray) -> gtsam.noiseModel.Base:
    """A Gaussian of covariance ``cov``; non-finite or singular is an error."""
    cov = np.asarray(cov, dtype=np.float64)
    if not np.isfinite(cov).all():
        raise CvgraphError(f"graph: non-finite covariance {cov.tolist()}")
    if np.linalg.eigvalsh(cov)[0] <= 0:
        raise CvgraphError(f"graph: covariance not positive definite {cov.tolist()}")
    return gtsam.noiseModel.Gaussian.Covariance(cov)


def robust(base: gtsam.noiseModel.Base, kernel: str | None, width: float | None = None):
    """``base`` under a robust ``kernel`` (huber, cauchy, gm, dcs), or as is."""
    if kernel is None or kernel == "none":
        return base
    if kernel not in KERNELS:
        raise CvgraphError(
            f"graph.kernel: '{kernel}' is not one of none, {', '.join(KERNELS)}"
        )
    k = KERNELS[kernel] if width is None else float(width)
    m = gtsam.noiseModel.mEstimator
    est = {"huber": m.Huber, "cauchy": m.Cauchy, "gm": m.GemanMcClure, "dcs": m.DCS}
    return gtsam.noiseModel.Robust.Create(est[kernel].Create(k), base)
