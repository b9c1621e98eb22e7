"""A straightforward per-particle Python implementation of the paper's filter.

The reference the vectorised ``cvgraph_pf`` is measured against: one particle
at a time for prediction, nearest-aerial-image search (a scan of every geotag),
weighting and stochastic universal sampling. It is correct, just slow.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import MeanShift


def _sus_loop(weights: list[float], rng: np.random.Generator) -> list[int]:
    m = len(weights)
    step = 1.0 / m
    pointer = rng.random() * step
    picked, cumulative, i = [], weights[0], 0
    for _ in range(m):
        while pointer > cumulative and i < m - 1:
            i += 1
            cumulative += weights[i]
        picked.append(i)
        pointer += step
    return picked


class LoopFilter:
    """CAPF or PPF, one particle at a time."""

    def __init__(self, xy, descriptors, method, n_particles, rng, k=20, sigma_o=3.0):
        self.xy, self.desc, self.method = xy, descriptors, method
        self.m, self.rng, self.k, self.sigma_o = n_particles, rng, k, sigma_o
        self.particles: list[np.ndarray] = []

    def start(self, mean, sigma):
        self.particles = [mean + self.rng.normal(0, sigma, 2) for _ in range(self.m)]

    def step(self, delta, sigma, q):
        self.particles = [
            p + delta + self.rng.normal(0, sigma, 2) for p in self.particles
        ]
        if self.method == "capf":
            weights = []
            for p in self.particles:
                j = int(np.argmin(((self.xy - p) ** 2).sum(axis=1)))
                weights.append(1.0 / float(np.linalg.norm(q - self.desc[j])))
        else:
            dist = np.linalg.norm(self.desc - q, axis=1)
            top = np.argsort(dist)[: self.k]
            labels = MeanShift(bandwidth=20.0).fit(self.xy[top]).labels_
            biggest = np.bincount(labels).argmax()
            z = self.xy[top][labels == biggest].mean(axis=0)
            weights = []
            for p in self.particles:
                r = z - p
                weights.append(float(np.exp(-0.5 * (r @ r) / self.sigma_o)))
        total = sum(weights)
        weights = [w / total for w in weights]
        self.particles = [
            self.particles[i].copy() for i in _sus_loop(weights, self.rng)
        ]
        return sum(self.particles) / self.m
