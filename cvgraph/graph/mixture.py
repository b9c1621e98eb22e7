"""A max-mixture position prior (Olson & Agarwal's max-mixtures): of a
``MixturePrior``'s hypotheses, the one most probable at the current estimate
is the factor's Gaussian, or, when the null hypothesis is, the factor pulls
nothing. One Python ``CustomFactor`` per step; its error is
``−log(term) + const``, so the graph's cost is the mixture's."""

from __future__ import annotations

from collections.abc import Callable

import gtsam
import numpy as np

from cvgraph_pf import MixturePrior
from cvgraph_pf.kernels import robust_loss, robust_weight

# (values, key) -> (position (2,), d position / d tangent (2, dof))
PositionOf = Callable[[gtsam.Values, int], tuple[np.ndarray, np.ndarray]]


def max_mixture_factor(
    key: int, mix: MixturePrior, position: PositionOf, dof: int, irls: bool = False
):
    """The max-mixture factor of ``mix`` on node ``key`` (``dof`` tangent
    dimensions; ``position`` reads the node's position and its Jacobian). Its
    hypothesis is the one of least cost under the kernel, or with
    ``mix.choose_by == "gaussian"`` under the plain Gaussian, the kernel then
    shaping only the chosen one's pull.

    Under a kernel its error is sized so that ½‖e‖² is the loss ρ and its
    Jacobian scaled by √w (w = ρ'(e)/e); a Gauss–Newton step on that pair
    pulls by √w·√(2ρ)/e where the loss's gradient is w. With ``irls`` the
    residual handed to a linearisation is √w·e instead (iteratively
    reweighted least squares, as GTSAM's robust noise models do), while the
    error evaluated alone stays the loss."""
    whiten = [np.linalg.cholesky(np.linalg.inv(c)).T for c in mix.covs]  # WᵀW = Σ⁻¹
    # −log of each term's constant part; the null's is its whole term.
    gamma = np.array(
        [
            -np.log(w) + np.log(2 * np.pi) + 0.5 * np.linalg.slogdet(c)[1]
            for w, c in zip(mix.weights, mix.covs, strict=True)
        ]
    )
    gamma_null = -np.log(mix.null_weight / mix.null_area)
    floor = min(min(gamma), gamma_null)
    offsets = [np.sqrt(2 * (g - floor)) for g in gamma]
    null_offset = np.sqrt(2 * (gamma_null - floor))
    means = [np.asarray(m, dtype=np.float64) for m in mix.means]

    def error(this, values, jacobians):
        xy, d_xy = position(values, this.keys()[0])
        residuals = [w @ (xy - m) for w, m in zip(whiten, means, strict=True)]
        e2 = np.array([r @ r for r in residuals])
        costs = robust_loss(e2, mix.kernel, mix.kernel_width) + gamma
        chooser = costs if mix.choose_by == "kernel" else 0.5 * e2 + gamma
        best = int(np.argmin(chooser))
        if chooser[best] >= gamma_null:  # "none is right": no pull
            if jacobians is not None:
                jacobians[0] = np.zeros((3, dof))
            return np.array([0.0, 0.0, null_offset])
        # Under a kernel the residual is scaled so that ½‖e‖² is the loss ρ, and
        # the Jacobian by √w, as GTSAM's robust noise models linearise.
        e2b = max(float(e2[best]), 1e-12)
        loss = float(costs[best] - gamma[best])
        size = np.sqrt(2 * loss / e2b) if mix.kernel else 1.0
        slope = np.sqrt(robust_weight(e2b, mix.kernel, mix.kernel_width))
        if jacobians is not None:
            jacobians[0] = np.vstack([slope * whiten[best] @ d_xy, np.zeros((1, dof))])
            if irls:
                size = slope
        return np.array([*(size * residuals[best]), offsets[best]])

    return gtsam.CustomFactor(
        gtsam.noiseModel.Unit.Create(3), gtsam.KeyVector([key]), error
    )
