"""The estimator contract every localiser in cvgraph meets (docs/design.md)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .state import Belief, Gaussian, Motion


@runtime_checkable
class Estimator(Protocol):
    """Start from a prior, then one belief per step.

    ``evidence`` is a query descriptor, an ``Evidence`` object, or None for a
    step without a cross-view query; ``motion`` is None for a step without
    odometry (the first image of a drive, for instance).

    An estimator whose answer comes only at the end (a batch smoother) also
    has ``track()``, every step's belief, and ``answers_at_end`` True, so
    that a harness scores ``track()`` rather than the per-step placeholders.
    """

    def start(self, prior: Gaussian) -> Belief: ...

    def step(self, motion: Motion | None, evidence: object) -> Belief: ...
