"""The factor-graph localiser: odometry between-factors and cross-view position
fixes as robust priors, solved online (iSAM2), over a fixed lag, or as a batch
smoother over the whole drive. It meets the estimator contract of ``cvgraph_pf``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from cvgraph_pf import (
    DEFAULT_BANDWIDTH,
    PAPER_PAIRING_SIGMA,
    Belief,
    Gaussian,
    Motion,
    settings_for,
)
from cvgraph_pf.evidence import Evidence
from cvgraph_pf.fixes import Fix

from ..errors import CvgraphError
from .nodes import node_type
from .noise import gaussian, robust

logger = logging.getLogger("cvgraph")
MODES = ("isam2", "fixed_lag", "smoother")


@dataclass
class FixModel:
    """How a mean-shift fix becomes a position prior.

    The prior's covariance is the standard error of the cluster mean — the
    members' spread, never below the pairing noise, over the support — times
    ``spread_weight`` (retrievals of neighbouring images are not independent),
    plus ``floor_sigma``² per axis for what averaging cannot remove; all of it
    times ``correlation_steps``: consecutive queries retrieve overlapping
    images, so their fixes err together, and a run of L correlated fixes
    carries about the information of one. On synthcity the fix errors'
    autocorrelation is 0.65 at one step and 0.28 at fifteen (integrated time
    ≈ 35 steps); 15 is the default.
    """

    k: int = 20
    bandwidth: float = DEFAULT_BANDWIDTH
    pairing_sigma: float = PAPER_PAIRING_SIGMA
    floor_sigma: float = 3.0
    min_support: int = 3
    clusters: int = 1
    spread_weight: float = 4.0
    correlation_steps: float = 15.0

    @classmethod
    def from_config(cls, graph: object, ppf: object | None = None) -> FixModel:
        """From the graph's settings, with the fix's ``k`` and ``bandwidth`` from
        the PPF's (the graph and the PPF share one fix); unset fields keep
        their defaults."""
        own = settings_for(cls, graph)
        if ppf is not None:
            own.update({n: getattr(ppf, n) for n in ("k", "bandwidth")})
        return cls(**own)

    def covariance(self, fix: Fix) -> np.ndarray:
        n = max(fix.support, 1)
        spread = np.maximum(fix.cov, 0.0) if fix.support > 1 else np.zeros((2, 2))
        spread = spread + np.eye(2) * max(
            0.0, self.pairing_sigma**2 - np.trace(spread) / 2
        )
        cov = self.spread_weight * spread / n + np.eye(2) * self.floor_sigma**2
        return self.correlation_steps * cov


class FactorGraphLocalizer:
    """``start(prior)``, ``step(motion, evidence) -> Belief``, ``track()``.

    ``mode``: ``isam2`` (each belief uses evidence up to its step only),
    ``fixed_lag`` (incremental fixed-lag smoother, ``lag_s`` seconds of
    ``dt``-spaced steps), ``smoother`` (the whole drive at the end, by
    Levenberg–Marquardt, or by GNC with a truncated-least-squares loss when
    ``gnc``). ``kernel`` wraps every fix prior (huber, cauchy, gm, dcs, none).
    """

    def __init__(
        self,
        mode: str = "isam2",
        fixes: FixModel | None = None,
        kernel: str | None = "gm",
        kernel_width: float | None = None,
        lag_s: float = 20.0,
        dt: float = 0.2,
        gnc: bool = False,
        odometry: str = "point2",
    ) -> None:
        self.odometry = odometry
        self._nodes = node_type(odometry)
        if mode not in MODES:
            raise CvgraphError(f"graph.mode: '{mode}' is not one of {', '.join(MODES)}")
        self.mode, self.fixes = mode, fixes or FixModel()
        # "none" (as the config spells it) and None both mean no kernel.
        self.kernel = None if kernel == "none" else kernel
        self.kernel_width = kernel_width
        self.lag_s, self.dt, self.gnc = lag_s, dt, gnc
        robust(gaussian(np.eye(2)), kernel, kernel_width)  # validate the kernel now
        self._started = False

    @classmethod
    def from_config(
        cls, graph: object, mode: str, dt: float, ppf: object | None = None
    ) -> FactorGraphLocalizer:
        """The localizer in ``mode`` for a drive of ``dt``-second steps, from the
        graph's settings and the PPF's fix."""
        own = settings_for(cls, graph, ("mode", "fixes", "dt"))
        return cls(mode=mode, fixes=FixModel.from_config(graph, ppf), dt=dt, **own)

    # --- contract -------------------------------------------------------------
    def start(self, prior: Gaussian) -> Belief:
        """Anchor the first node at ``prior``."""
        if not isinstance(prior, Gaussian):
            raise CvgraphError(
                f"start: prior must be a Gaussian, got {type(prior).__name__}"
            )
        self.t = 0
        self._guess = [np.array(prior.mean)]
        self._pred_cov = [np.array(prior.cov)]
        self._graph = gtsam.NonlinearFactorGraph()  # prior and odometry, all steps
        self._fix_list: list[tuple[int, np.ndarray, np.ndarray]] = []
        self._new = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        self._yaw = [0.0]
        self._belief_mean = np.array(prior.mean)  # the latest solved position
        factor, value = self._nodes.start(X(0), prior.mean, prior.cov)
        self._add(factor)
        self._new_values.insert(X(0), value)
        self._stamps.insert((X(0), 0.0))
        self.n_fixes = 0
        self.n_outliers = 0  # fixes the GNC smoother rejected
        if self.mode == "isam2":
            params = gtsam.ISAM2Params()
            params.setRelinearizeThreshold(0.01)
            self._solver = gtsam.ISAM2(params)
        elif self.mode == "fixed_lag":
            self._solver = gtsam.IncrementalFixedLagSmoother(self.lag_s)
        self._started = True
        return self._solve(None)

    def step(self, motion: Motion | None, evidence: Evidence | None) -> Belief:
        """Add this step's odometry (a new node) and fixes, and solve."""
        if not self._started:
            raise CvgraphError("FactorGraphLocalizer: call start() first")
        if motion is not None:
            if not isinstance(motion, Motion):
                raise CvgraphError(
                    f"step: expected a Motion, got {type(motion).__name__}"
                )
            self.t += 1
            key, prev = X(self.t), X(self.t - 1)
            guess = self._belief_mean + motion.delta
            factors, value, yaw = self._nodes.odometry(
                prev, key, motion, guess, self.t, self._guess[0]
            )
            for factor in factors:
                self._add(factor)
            self._yaw.append(yaw)
            self._new_values.insert(key, value)
            self._guess.append(guess)
            self._pred_cov.append(self._pred_cov[-1] + motion.cov)
            self._stamps.insert((key, self.t * self.dt))
        used = self._add_fixes(evidence)
        return self._solve(used)

    # --- pieces ----------------------------------------------------------------
    def _add(self, factor, keep: bool = True) -> None:
        if keep:
            self._graph.add(factor)
        self._new.add(factor)

    def _add_fixes(self, evidence: Evidence | None) -> Fix | None:
        if evidence is None or not getattr(evidence, "valid", True):
            return None
        fm = self.fixes
        found = [
            f
            for f in evidence.fixes(fm.k, fm.bandwidth)[: fm.clusters]
            if f.support >= fm.min_support
        ]
        for fix in found:
            if not np.isfinite(fix.mean).all():
                raise CvgraphError(f"graph: non-finite fix at step {self.t}")
            cov = fm.covariance(fix)
            self._fix_list.append((self.t, fix.mean, cov))
            noise = robust(gaussian(cov), self.kernel, self.kernel_width)
            self._add(
                self._nodes.position_prior(X(self.t), fix.mean, noise), keep=False
            )
        self.n_fixes += len(found)
        return found[0] if found else None

    def _solve(self, fix: Fix | None) -> Belief:
        key = X(self.t)
        try:
            if self.mode in ("isam2", "fixed_lag"):
                if self.mode == "isam2":
                    self._solver.update(self._new, self._new_values)
                else:
                    self._solver.update(self._new, self._new_values, self._stamps)
                read = self._nodes.reader(self._solver)
                mean, cov = self._nodes.mean_cov(
                    read(key), self._solver.marginalCovariance(key)
                )
            else:  # the batch smoother solves at the end; meanwhile, dead reckoning
                mean, cov = self._guess[-1], self._pred_cov[-1]
        except RuntimeError as exc:
            raise CvgraphError(
                f"graph: GTSAM could not solve step {self.t} ({exc})"
            ) from None
        self._new = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        self._belief_mean = np.array(mean)
        reason = "batch smoother: see track()" if self.mode == "smoother" else None
        return Belief(mean, cov, fix, False, reason)

    def track(self) -> list[Belief]:
        """Every node's smoothed belief, using all the evidence of the drive."""
        if not self._started:
            raise CvgraphError("FactorGraphLocalizer: call start() first")
        initial = gtsam.Values()
        for t, g in enumerate(self._guess):
            initial.insert(X(t), self._nodes.value(g, self._yaw[t]))
        graph = gtsam.NonlinearFactorGraph(self._graph)
        n_known = graph.size()
        for t, mean, cov in self._fix_list:
            noise = (
                gaussian(cov)
                if self.gnc
                else robust(gaussian(cov), self.kernel, self.kernel_width)
            )
            graph.add(self._nodes.position_prior(X(t), mean, noise))
        if self.mode == "isam2":
            values = self._solver.calculateEstimate()
        else:
            values, graph = self._optimise(graph, initial, n_known)
        try:
            marginals = gtsam.Marginals(graph, values)
            read = self._nodes.reader(values)
            return [
                Belief(
                    *self._nodes.mean_cov(
                        read(X(t)), marginals.marginalCovariance(X(t))
                    )
                )
                for t in range(len(self._guess))
            ]
        except RuntimeError as exc:
            raise CvgraphError(f"graph: marginals failed ({exc})") from None

    def _optimise(self, graph, initial: gtsam.Values, n_known: int):
        """Solve the batch problem: ``(values, graph to take marginals from)``."""
        try:
            if not self.gnc:
                params = gtsam.LevenbergMarquardtParams()
                params.setMaxIterations(100)
                opt = gtsam.LevenbergMarquardtOptimizer(graph, initial, params)
                return opt.optimize(), graph
            # Truncated least squares; the start prior and odometry are inliers.
            params = gtsam.GncLMParams()
            params.setLossType(gtsam.GncLossType.TLS)
            params.setKnownInliers(list(range(n_known)))
            gnc = gtsam.GncLMOptimizer(graph, initial, params)
            gnc.setInlierCostThresholdsAtProbability(0.99)
            values = gnc.optimize()
            weights = np.asarray(gnc.getWeights())
        except RuntimeError as exc:
            raise CvgraphError(f"graph: optimisation failed ({exc})") from None
        inliers = gtsam.NonlinearFactorGraph()
        for i in range(graph.size()):
            if i < n_known or weights[i] > 0.5:
                inliers.add(graph.at(i))
        self.n_outliers = int((weights[n_known:] <= 0.5).sum())
        return values, inliers
