"""Methods by name: an estimator and a measurement model, ``estimator:model``
(``pf:capf``, ``isam2:fix``, …), or ``dr``; today's short names are aliases.
User estimators can be added from Python (``register``) or from config
(``compare.custom: {name: module:callable}``)."""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import replace

import numpy as np

import cvgraph_pf as pf
from cvgraph_pf._validate import positive

from ..errors import CvgraphError
from ..graph import FactorGraphLocalizer
from ..graph.imu import ImuNoise
from ..graph.imu_graph import ImuGraph

Factory = Callable[..., object]  # (cfg, aerial_map, rng) -> Estimator
# Every entry is called as (cfg, aerial_map, rng, step_s).
_REGISTRY: dict[str, Factory] = {}

# The measurement models both estimator families use, from the config.
MODELS: dict[str, Callable] = {
    "ppf": lambda cfg: pf.PPF.from_config(cfg.ppf),
    "capf": lambda cfg: pf.CAPF.from_config(cfg.capf),
    "fix": lambda cfg: pf.RobustFix.from_config(cfg.graph, cfg.ppf),
    "mh": lambda cfg: pf.MixtureFix.from_config(cfg.graph, cfg.ppf),
}
# Estimator names and the graph mode each one is.
GRAPH_MODES = {"isam2": "isam2", "fixed-lag": "fixed_lag", "smoother": "smoother"}
ESTIMATORS = ("pf", *GRAPH_MODES, "imu")
ALIASES = {
    "ppf": "pf:ppf",
    "capf": "pf:capf",
    "fg-isam2": "isam2:fix",
    "fg-fixed-lag": "fixed-lag:fix",
    "fg-smoother": "smoother:fix",
}
_LEGACY = {v: k for k, v in ALIASES.items()}


def _check_name(name: str, where: str) -> None:
    if not re.fullmatch(r"[A-Za-z0-9_.:+-]+", name):
        raise CvgraphError(
            f"{where}: method name '{name}' may hold only letters, digits and "
            "_ . : + - (it becomes part of file names)"
        )


def register(name: str, factory: Factory, timed: bool = False) -> None:
    """Make ``name`` a method; ``factory(cfg, aerial_map, rng)`` -> an estimator
    (with ``timed``, ``factory(cfg, aerial_map, rng, step_s)``: it also needs
    the drive's step interval in seconds). The name becomes part of file
    names, so it may hold letters, digits and ``_ . : + -`` only."""
    _check_name(name, "methods.register")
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


def canonical(name: str) -> str:
    """``name`` as ``estimator:model`` (``dr`` as is); an unknown estimator or
    model is an error naming the known ones."""
    name = ALIASES.get(name, name)
    if name == "dr":
        return name
    estimator, sep, model = name.partition(":")
    if not sep or estimator not in ESTIMATORS or model not in MODELS:
        raise CvgraphError(
            f"compare.methods: unknown method '{name}' (known: dr, "
            f"ESTIMATOR:MODEL with ESTIMATOR one of {', '.join(ESTIMATORS)} and "
            f"MODEL one of {', '.join(MODELS)}; aliases {', '.join(ALIASES)}; "
            "and compare.custom)"
        )
    return name


def factorial() -> list[str]:
    """Every estimator with every model, and dead reckoning."""
    return ["dr", *(f"{e}:{m}" for e in ESTIMATORS for m in MODELS)]


def seed_name(name: str) -> str:
    """The name a method's own randomness is seeded from: an alias and its
    ``estimator:model`` share one (the alias, as before the names existed)."""
    if name in _REGISTRY or name in ALIASES:
        return name
    return _LEGACY.get(name, name)


def _standard(name: str, cfg, amap, rng, step_s: float):
    spec = canonical(name)
    if spec == "dr":
        return DeadReckoning()
    estimator, _, model_name = spec.partition(":")
    model = MODELS[model_name](_model_config(cfg, estimator))
    if estimator == "pf":
        return pf.ParticleFilter.from_config(cfg.filter, amap, model, rng)
    if model_name == "capf" and cfg.graph.capf_site == "filter":
        model = capf_filter_site(cfg, amap, model, rng)
    if estimator == "imu":
        noise = ImuNoise.from_config(cfg.imu)
        # A filter site follows the chain: the fix model tells when both are lost.
        site = isinstance(model, pf.FilterSite)
        return ImuGraph(
            model,
            noise,
            amap,
            lost_steps=cfg.imu.reanchor_steps,
            kernel_by=cfg.imu.kernel_by,
            window_steps=cfg.imu.window_steps,
            max_jump_m=cfg.imu.reanchor_max_m,
            relocaliser=MODELS["fix"](cfg) if site else None,
            redecide_steps=cfg.imu.redecide_steps,
            optimizer=cfg.imu.optimizer,
        )
    return FactorGraphLocalizer.from_config(
        cfg.graph, GRAPH_MODES[estimator], step_s, cfg.ppf, model, amap
    )


def _model_config(cfg, estimator: str):
    """The config ``estimator``'s model is built from: the IMU chain's ``mh``
    hypotheses take ``imu.hypothesis_correlation_steps`` and
    ``imu.hypothesis_gate`` where they are set."""
    if estimator != "imu":
        return cfg
    own = {}
    for name in ("hypothesis_correlation_steps", "hypothesis_gate"):
        if (value := getattr(cfg.imu, name)) is not None:
            own[name] = positive(value, f"imu.{name}")
    return replace(cfg, graph=replace(cfg.graph, **own)) if own else cfg


def capf_filter_site(cfg, amap, capf, rng) -> pf.FilterSite:
    """The graph's compare-all prior: a particle filter with ``capf`` beside
    it (``graph.capf_particles`` particles; None: the filter's)."""
    conf, n = cfg.filter, cfg.graph.capf_particles
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise CvgraphError(f"graph.capf_particles: {n!r} is not an integer ≥ 1")
        conf = replace(conf, n_particles=n)
    return pf.FilterSite(pf.ParticleFilter.from_config(conf, amap, capf, rng))


def _load_custom(name: str, cfg) -> bool:
    if name in _REGISTRY:
        return True
    if name not in cfg.compare.custom:
        return False
    target = cfg.compare.custom[name]
    module, _, attr = target.partition(":")
    try:
        register(name, getattr(importlib.import_module(module), attr))
    except (ImportError, AttributeError, ValueError) as exc:
        raise CvgraphError(
            f"compare.custom.{name}: cannot load '{target}' ({exc})"
        ) from None
    return True


def build(name: str, cfg, amap, rng, step_s: float):
    """The estimator ``name`` for this config and aerial map, on a drive whose
    steps are ``step_s`` seconds apart."""
    if _load_custom(name, cfg):
        return _REGISTRY[name](cfg, amap, rng, step_s)
    return _standard(name, cfg, amap, rng, step_s)


def spec(name: str, custom=()) -> str:
    """What a method name is: ``estimator:model``, ``dr``, or ``custom`` (one
    registered from Python or named in ``custom``, ``compare.custom``'s
    names); an unknown name is an error naming the known ones."""
    if name in _REGISTRY:
        return "custom"
    if name in custom:
        _check_name(name, "compare.custom")
        return "custom"
    return canonical(name)


def check(names: list[str], custom=()) -> None:
    """Every name is a registered, custom or ``estimator:model`` method."""
    for name in names:
        spec(name, custom)
