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

# (values, key) -> (position (2,), d position / d tangent (2, dof))
PositionOf = Callable[[gtsam.Values, int], tuple[np.ndarray, np.ndarray]]


def max_mixture_factor(key: int, mix: MixturePrior, position: PositionOf, dof: int):
    """The max-mixture factor of ``mix`` on node ``key`` (``dof`` tangent
    dimensions; ``position`` reads the node's position and its Jacobian)."""
    whiten = [np.linalg.cholesky(np.linalg.inv(c)).T for c in mix.covs]  # WᵀW = Σ⁻¹
    # −log of each term's constant part; the null's is its whole term.
    gamma = [
        -np.log(w) + np.log(2 * np.pi) + 0.5 * np.linalg.slogdet(c)[1]
        for w, c in zip(mix.weights, mix.covs, strict=True)
    ]
    gamma_null = -np.log(mix.null_weight / mix.null_area)
    floor = min(min(gamma), gamma_null)
    offsets = [np.sqrt(2 * (g - floor)) for g in gamma]
    null_offset = np.sqrt(2 * (gamma_null - floor))
    means = [np.asarray(m, dtype=np.float64) for m in mix.means]

    def error(this, values, jacobians):
        xy, d_xy = position(values, this.keys()[0])
        residuals = [w @ (xy - m) for w, m in zip(whiten, means, strict=True)]
        costs = [0.5 * r @ r + g for r, g in zip(residuals, gamma, strict=True)]
        best = int(np.argmin(costs))
        if costs[best] >= gamma_null:  # "none is right": no pull
            if jacobians is not None:
                jacobians[0] = np.zeros((3, dof))
            return np.array([0.0, 0.0, null_offset])
        if jacobians is not None:
            jacobians[0] = np.vstack([whiten[best] @ d_xy, np.zeros((1, dof))])
        return np.array([*residuals[best], offsets[best]])

    return gtsam.CustomFactor(
        gtsam.noiseModel.Unit.Create(3), gtsam.KeyVector([key]), error
    )
