"""GTSAM noise models: Gaussian from a covariance, robust kernels by name
(the names and widths of ``cvgraph_pf.kernels``, whose losses match these)."""

from __future__ import annotations

import gtsam
import numpy as np

from cvgraph_pf.kernels import check_kernel, kernel_width

from ..errors import CvgraphError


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
    kernel = check_kernel(kernel, "graph.kernel")
    if kernel is None:
        return base
    m = gtsam.noiseModel.mEstimator
    est = {"huber": m.Huber, "cauchy": m.Cauchy, "gm": m.GemanMcClure, "dcs": m.DCS}
    return gtsam.noiseModel.Robust.Create(
        est[kernel].Create(kernel_width(kernel, width)), base
    )
