"""Estimators by name, built from the config; user estimators can be added from
Python (``register``) or from config (``compare.custom: {name: module:callable}``)."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

import cvgraph_pf as pf

from ..errors import CvgraphError
from ..graph import FactorGraphLocalizer

Factory = Callable[..., object]  # (cfg, aerial_map, rng) -> Estimator
# Every entry is called as (cfg, aerial_map, rng, step_s).
_REGISTRY: dict[str, Factory] = {}


def register(name: str, factory: Factory, timed: bool = False) -> None:
    """Make ``name`` a method; ``factory(cfg, aerial_map, rng)`` -> an estimator
    (with ``timed``, ``factory(cfg, aerial_map, rng, step_s)``: it also needs
    the drive's step interval in seconds)."""
    if timed:
        _REGISTRY[name] = factory
    else:
        _REGISTRY[name] = lambda cfg, amap, rng, step_s: factory(cfg, amap, rng)


class DeadReckoning:
    """The odometry alone: the start mean plus the increments, covariance grown
    by each increment's."""

    def start(self, prior: pf.Gaussian) -> pf.Belief:
        self.mean, self.cov = np.array(prior.mean), np.array(prior.cov)
        return pf.Belief(self.mean, self.cov)

    def step(self, motion: pf.Motion | None, evidence: object) -> pf.Belief:
        if motion is not None:
            self.mean = self.mean + motion.delta
            self.cov = self.cov + motion.cov
        return pf.Belief(self.mean, self.cov)


def _filter(likelihood: Callable) -> Factory:
    def make(cfg, amap, rng):
        return pf.ParticleFilter.from_config(cfg.filter, amap, likelihood(cfg), rng)

    return make


def _graph(mode: str) -> Factory:
    def make(cfg, amap, rng, step_s: float):
        return FactorGraphLocalizer.from_config(cfg.graph, mode, step_s, cfg.ppf)

    return make


register("dr", lambda cfg, amap, rng: DeadReckoning())
register("capf", _filter(lambda cfg: pf.CAPF.from_config(cfg.capf)))
register("ppf", _filter(lambda cfg: pf.PPF.from_config(cfg.ppf)))
register("fg-isam2", _graph("isam2"), timed=True)
register("fg-fixed-lag", _graph("fixed_lag"), timed=True)
register("fg-smoother", _graph("smoother"), timed=True)
SMOOTHED = {"fg-smoother"}


def build(name: str, cfg, amap, rng, step_s: float):
    """The estimator ``name`` for this config and aerial map, on a drive whose
    steps are ``step_s`` seconds apart."""
    if name not in _REGISTRY and name in cfg.compare.custom:
        target = cfg.compare.custom[name]
        module, _, attr = target.partition(":")
        try:
            register(name, getattr(importlib.import_module(module), attr))
        except (ImportError, AttributeError, ValueError) as exc:
            raise CvgraphError(
                f"compare.custom.{name}: cannot load '{target}' ({exc})"
            ) from None
    if name not in _REGISTRY:
        known = ", ".join([*_REGISTRY, *cfg.compare.custom])
        raise CvgraphError(f"compare.methods: unknown method '{name}' (known: {known})")
    return _REGISTRY[name](cfg, amap, rng, step_s)


def smoothed(name: str) -> bool:
    """Whether the method's answer is its ``track()`` at the end."""
    return name in SMOOTHED
