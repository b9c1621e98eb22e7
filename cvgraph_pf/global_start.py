"""A start that need not be known: start hypotheses scored by the evidence.

Every cluster of the first ``window`` queries is a hypothesis for where the
drive began (its fix carried back to step 0 by the odometry so far). Each
hypothesis is scored by the log-density of every step's multi-hypothesis
mixture (``MixtureFix``: the clusters and a null hypothesis; without the
model's kernel, whose bounded loss would score a hypothesis far from every
cluster almost as well as one on a cluster) at the position
the odometry puts it — so wrong hypotheses fall behind as evidence accumulates
and one wrong fix cannot decide. When the best hypothesis leads every other
one farther than ``separation`` m from it by ``margin`` nats, over at least
``min_steps`` steps with evidence, the wrapped estimator starts at that
hypothesis' step-0 position and is replayed over the steps seen so far (so
that it starts with their evidence, not one fix's ``start_sigma``); until
then the belief is the hypotheses' weighted mean and spread.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ._validate import positive, positive_int
from .aerial_map import AerialMap
from .evidence import as_evidence
from .fix_models import MixtureFix
from .priors import MixturePrior
from .state import Belief, Gaussian, Motion


class GlobalStart:
    """``start(prior)`` ignores the prior's mean; ``step`` as the estimator
    contract; ``converged_step`` is the step the wrapped estimator started at
    (None while it has not), ``converged_metres`` the odometry's path to it.
    """

    def __init__(
        self,
        make: Callable[[], object],
        aerial_map: AerialMap,
        model: MixtureFix | None = None,
        window: int = 100,
        margin: float = 20.0,
        min_steps: int = 10,
        separation: float = 50.0,
        start_sigma: float = 9.0,
        merge_m: float = 10.0,
    ) -> None:
        self.make, self.aerial_map = make, aerial_map
        self.model = model or MixtureFix()
        self.window = positive_int(window, "global start window")
        self.margin = positive(margin, "global start margin")
        self.min_steps = positive_int(min_steps, "global start min_steps")
        self.separation = positive(separation, "global start separation")
        self.start_sigma = positive(start_sigma, "global start start_sigma")
        self.merge_m = positive(merge_m, "global start merge_m")
        self.inner = None

    # --- contract -------------------------------------------------------------
    def start(self, prior: Gaussian) -> Belief:
        self.t = 0
        self.offset = [np.zeros(2)]  # odometry from step 0 to step t
        self.drift = [np.zeros((2, 2))]  # its covariance
        self.metres = [0.0]
        self.mixtures: list[tuple[int, MixturePrior]] = []
        self.starts = np.zeros((0, 2))  # hypotheses: positions at step 0
        self.born = np.zeros(0, dtype=int)
        self.score = np.zeros(0)
        self.inner, self.converged_step, self.converged_metres = None, None, None
        self.beliefs: list[Belief] = []
        self._seen: list[tuple[Motion | None, object]] = []  # for the replay
        return self._unknown()

    def step(self, motion: Motion | None, evidence: object) -> Belief:
        if self.inner is not None:  # started: the wrapped estimator alone
            belief = self.inner.step(motion, evidence)
        else:
            self._seen.append((motion, evidence))
            if motion is not None:
                self.t += 1
                self.offset.append(self.offset[-1] + motion.delta)
                self.drift.append(self.drift[-1] + motion.cov)
                step_m = float(np.linalg.norm(motion.delta))
                self.metres.append(self.metres[-1] + step_m)
            belief = self._search(evidence)
        self.beliefs.append(belief)
        return belief

    @property
    def answers_at_end(self) -> bool:
        """Whether the wrapped estimator (once started) answers by ``track()``."""
        return bool(getattr(self.inner, "answers_at_end", False))

    def track(self) -> list[Belief]:
        """The wrapped estimator's track, which after the replay covers every
        step (before the start: the search's beliefs, without it)."""
        if self.inner is None or not callable(getattr(self.inner, "track", None)):
            return list(self.beliefs)
        return list(self.inner.track())

    # --- the search -----------------------------------------------------------
    def _term(self, mix: MixturePrior, at: int, starts, born) -> np.ndarray:
        """Log-density of step ``at``'s mixture at each hypothesis: a hypothesis
        born at step b carries the odometry's drift between b and ``at``."""
        out = np.empty(len(starts))
        for b in np.unique(born):
            rows = born == b
            lo, hi = sorted((int(b), at))
            drift = self.drift[hi] - self.drift[lo]
            widened = replace(mix, covs=mix.covs + drift, kernel=None)
            out[rows] = widened.log_density(starts[rows] + self.offset[at])
        return out

    def _search(self, evidence: object) -> Belief:
        ev = as_evidence(self.aerial_map, evidence)
        if ev is not None and ev.valid:
            mix, _, _ = self.model.mixture(ev, self.aerial_map)
            if mix is not None:
                self.mixtures.append((self.t, mix))
                self.score += self._term(mix, self.t, self.starts, self.born)
                if self.t < self.window:
                    self._add_hypotheses(mix.means - self.offset[self.t])
        if not len(self.starts):
            return self._unknown()
        if self._converged():
            return self._begin()
        w = np.exp(self.score - self.score.max())
        w /= w.sum()
        here = self.starts + self.offset[self.t]
        mean = w @ here
        d = here - mean
        spread = (d * w[:, None]).T @ d + np.eye(2) * self.start_sigma**2
        return Belief(mean, spread, None, False, "global start: searching")

    def _unknown(self) -> Belief:
        xy = self.aerial_map.xy
        mean = xy.mean(axis=0)
        return Belief(mean, np.cov(xy.T) + np.eye(2), None, False, "global start")

    def _add_hypotheses(self, starts: np.ndarray) -> None:
        kept: list[np.ndarray] = []
        for s in starts:
            old = [*self.starts, *kept]
            if old and np.min(np.linalg.norm(np.array(old) - s, axis=1)) < self.merge_m:
                continue
            kept.append(s)
        if not kept:
            return
        new = np.array(kept)
        born = np.full(len(new), self.t)
        score = np.zeros(len(new))
        for at, mix in self.mixtures:  # scored on every step so far, as the rest
            score += self._term(mix, at, new, born)
        self.starts = np.vstack([self.starts, new])
        self.born = np.concatenate([self.born, born])
        self.score = np.concatenate([self.score, score])

    def _converged(self) -> bool:
        if len(self.mixtures) < self.min_steps:
            return False
        best = int(np.argmax(self.score))
        far = np.linalg.norm(self.starts - self.starts[best], axis=1) > self.separation
        runner_up = self.score[far].max() if far.any() else -np.inf
        return bool(self.score[best] - runner_up >= self.margin)

    def _begin(self) -> Belief:
        best = int(np.argmax(self.score))
        self.inner = self.make()
        self.converged_step, self.converged_metres = self.t, self.metres[self.t]
        self.inner.start(Gaussian.isotropic(self.starts[best], self.start_sigma))
        (_, first), *rest = self._seen
        belief = self.inner.step(None, first)
        for motion, evidence in rest:
            belief = self.inner.step(motion, evidence)
        self._seen = []
        return belief
