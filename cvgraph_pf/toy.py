"""A small synthetic world for examples, tests and benchmarks.

Not the synthetic city of ``cvgraph.data``: there are no images here, only a
curved drive, aerial geotags paired with its poses, and descriptors that encode
place through random Fourier features, so that descriptor distance grows with
distance on the ground (length scale ``lengthscale`` metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .aerial_map import AerialMap
from .fixes import PAPER_PAIRING_SIGMA
from .state import Gaussian, Motion


@dataclass(frozen=True, eq=False)
class ToyWorld:
    """``truth (T, 2)`` poses, an aerial map with one image paired to each pose,
    and one query descriptor per pose (``queries (T, D)``)."""

    truth: np.ndarray
    aerial_map: AerialMap
    queries: np.ndarray

    def odometry(self, sigma: float, rng: np.random.Generator) -> list[Motion]:
        """True increments corrupted with N(0, σ²I): T−1 motions."""
        delta = np.diff(self.truth, axis=0)
        noisy = delta + rng.normal(0.0, sigma, delta.shape)
        return [Motion.isotropic(d, sigma) for d in noisy]

    def prior(self, sigma: float, rng: np.random.Generator) -> Gaussian:
        """A start prior of σ metres whose mean is itself one draw off the truth."""
        return Gaussian.isotropic(self.truth[0] + rng.normal(0.0, sigma, 2), sigma)


def curved_drive(
    n_steps: int, step: float, rng: np.random.Generator, turn_rate: float = 0.05
) -> np.ndarray:
    """Poses ``step`` metres apart along a path whose heading wanders smoothly."""
    turns = np.convolve(rng.normal(0.0, turn_rate, n_steps), np.ones(15) / 15, "same")
    heading = np.cumsum(turns) + rng.uniform(0, 2 * np.pi)
    moves = step * np.c_[np.cos(heading), np.sin(heading)]
    return np.vstack([[0.0, 0.0], np.cumsum(moves[:-1], axis=0)])


def place_codes(
    xy: np.ndarray, dim: int, lengthscale: float, rng: np.random.Generator
) -> np.ndarray:
    """Unit-norm random Fourier features of positions ``xy`` (float32)."""
    w = rng.normal(0.0, 1.0 / lengthscale, (2, dim))
    b = rng.uniform(0.0, 2 * np.pi, dim)
    codes = np.cos(xy @ w + b)
    return (codes / np.linalg.norm(codes, axis=1, keepdims=True)).astype(np.float32)


def toy_world(
    n_steps: int = 300,
    dim: int = 128,
    step: float = 2.0,
    pairing_sigma: float = PAPER_PAIRING_SIGMA,
    lengthscale: float = 15.0,
    query_noise: float = 0.0,
    informative: bool = True,
    seed: int = 0,
) -> ToyWorld:
    """A curved drive with a paired aerial image per pose.

    Each aerial image shows its pose's place but is geotagged ``pairing_sigma``
    metres off (the paper's desync), so perfect retrieval still leaves that
    error. A query is the place code of its pose plus ``query_noise`` (relative
    to the code's norm), or, with ``informative=False``, a random unit vector.
    """
    rng = np.random.default_rng(seed)
    truth = curved_drive(n_steps, step, rng)
    codes = place_codes(truth, dim, lengthscale, rng)
    geotags = truth + rng.normal(0.0, pairing_sigma, truth.shape)
    if informative:
        noise = rng.normal(0.0, query_noise / np.sqrt(dim), codes.shape)
        queries = codes + noise
    else:
        queries = rng.normal(0.0, 1.0, codes.shape)
    queries = (queries / np.linalg.norm(queries, axis=1, keepdims=True)).astype(
        np.float32
    )
    return ToyWorld(truth, AerialMap(geotags, codes), queries)
