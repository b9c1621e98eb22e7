"""Robust kernels as losses ρ(e) of a whitened error e (Mahalanobis distance):
the same functions, constants included, as GTSAM's ``noiseModel.mEstimator``
losses, so that a particle filter weighting by ``exp(-ρ)`` and a factor graph
whose prior has that kernel score a position alike (the tests compare them)."""

from __future__ import annotations

import numpy as np

from .errors import CvgraphError

# Default widths in whitened units (σ): the usual 95 %-efficiency choices.
KERNEL_WIDTHS = {"huber": 1.345, "cauchy": 2.385, "gm": 1.0, "dcs": 1.0}
KERNELS = ("none", *KERNEL_WIDTHS)


def check_kernel(kernel: str | None, where: str = "kernel") -> str | None:
    """``kernel`` normalised (None for no kernel); an unknown name is an error."""
    if kernel is None or kernel == "none":
        return None
    if kernel not in KERNEL_WIDTHS:
        raise CvgraphError(f"{where}: '{kernel}' is not one of {', '.join(KERNELS)}")
    return kernel


def kernel_width(kernel: str | None, width: float | None = None) -> float | None:
    """The kernel's width: ``width`` when given, else the kernel's default."""
    kernel = check_kernel(kernel)
    if kernel is None:
        return None
    return KERNEL_WIDTHS[kernel] if width is None else float(width)


def robust_loss(
    maha2: np.ndarray, kernel: str | None, width: float | None = None
) -> np.ndarray:
    """ρ(e) for squared whitened errors ``maha2``; no kernel is ``maha2 / 2``."""
    e2 = np.asarray(maha2, dtype=np.float64)
    kernel = check_kernel(kernel)
    if kernel is None:
        return 0.5 * e2
    c = kernel_width(kernel, width)
    if c <= 0:
        raise CvgraphError(f"kernel width: must be > 0, got {c}")
    if kernel == "huber":
        e = np.sqrt(e2)
        return np.where(e <= c, 0.5 * e2, c * (e - 0.5 * c))
    if kernel == "cauchy":
        return 0.5 * c * c * np.log1p(e2 / (c * c))
    if kernel == "gm":
        return 0.5 * c * c * e2 / (c * c + e2)
    # dcs: quadratic up to e² = c, then bounded
    return np.where(e2 <= c, 0.5 * e2, (3 * c * e2 - c * c) / (2 * (c + e2)))


def robust_weight(
    maha2: np.ndarray, kernel: str | None, width: float | None = None
) -> np.ndarray:
    """The kernel's weight ρ'(e)/e at squared whitened errors ``maha2``: what
    iteratively reweighted least squares (and GTSAM's robust models) scale a
    residual's information by; 1 without a kernel."""
    e2 = np.asarray(maha2, dtype=np.float64)
    kernel = check_kernel(kernel)
    if kernel is None:
        return np.ones_like(e2)
    c = kernel_width(kernel, width)
    if kernel == "huber":
        e = np.sqrt(e2)
        return np.where(e <= c, 1.0, c / np.maximum(e, 1e-300))
    if kernel == "cauchy":
        return 1.0 / (1.0 + e2 / (c * c))
    if kernel == "gm":
        return c**4 / (c * c + e2) ** 2
    return np.where(e2 <= c, 1.0, 4 * c * c / (c + e2) ** 2)
