"""The factor-graph localiser: odometry between-factors and cross-view position
fixes as robust priors, solved online (iSAM2), over a fixed lag, or as a batch
smoother over the whole drive. It meets the estimator contract of ``cvgraph_pf``.
"""

from __future__ import annotations

import logging

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from cvgraph_pf import (
    AerialMap,
    Belief,
    Gaussian,
    InformationSite,
    MeasurementModel,
    MixturePrior,
    Motion,
    PositionPrior,
    RobustFix,
    settings_for,
)
from cvgraph_pf.evidence import Evidence
from cvgraph_pf.fixes import Fix

from ..errors import CvgraphError
from .nodes import node_type
from .noise import gaussian, robust

logger = logging.getLogger("cvgraph")
MODES = ("isam2", "fixed_lag", "smoother")


class FactorGraphLocalizer:
    """``start(prior)``, ``step(motion, evidence) -> Belief``, ``track()``.

    ``mode``: ``isam2`` (each belief uses evidence up to its step only),
    ``fixed_lag`` (incremental fixed-lag smoother, ``lag_s`` seconds of
    ``dt``-spaced steps), ``smoother`` (the whole drive at the end, by
    Levenberg–Marquardt, or by GNC with a truncated-least-squares loss when
    ``gnc``). ``model`` is the measurement model whose ``priors`` each step
    adds (default: ``RobustFix``, the mean-shift fix under Geman–McClure); a
    model that needs the aerial map (compare-all) is given ``aerial_map``.
    Every model is handed the step's prediction (the last solved belief plus
    the odometry); a model that keeps state along the drive (``FilterSite``)
    is also told each start (``started(prior)``) and each step's odometry
    (``moved(motion)``); the smoother, which solves only at the end, keeps an iSAM2
    beside it for a model that needs one (``needs_prediction``).
    """

    def __init__(
        self,
        mode: str = "isam2",
        model: MeasurementModel | None = None,
        lag_s: float = 20.0,
        dt: float = 0.2,
        gnc: bool = False,
        odometry: str = "point2",
        aerial_map: AerialMap | None = None,
        window_steps: int | str | None = "auto",
    ) -> None:
        self.odometry = odometry
        self._nodes = node_type(odometry)
        if mode not in MODES:
            raise CvgraphError(f"graph.mode: '{mode}' is not one of {', '.join(MODES)}")
        self.mode = mode
        self.model = RobustFix() if model is None else model
        if not callable(getattr(self.model, "priors", None)):
            raise CvgraphError(
                f"graph: measurement model {self.model!r} has no priors()"
            )
        self.aerial_map = aerial_map
        self.lag_s, self.dt, self.gnc = lag_s, dt, gnc
        self.window_steps = window_steps
        self._hold, self._window = _restart_cadence(window_steps)
        self._online = mode != "smoother" or getattr(
            self.model, "needs_prediction", False
        )
        self._started = False

    @classmethod
    def from_config(
        cls,
        graph: object,
        mode: str,
        dt: float,
        ppf: object | None = None,
        model: MeasurementModel | None = None,
        aerial_map: AerialMap | None = None,
    ) -> FactorGraphLocalizer:
        """The localizer in ``mode`` for a drive of ``dt``-second steps, from the
        graph's settings; ``model`` by default the robust fix of the graph's
        settings with the PPF's fix."""
        own = settings_for(cls, graph, ("mode", "model", "dt", "aerial_map"))
        if model is None:
            model = RobustFix.from_config(graph, ppf)
        return cls(mode, model, dt=dt, aerial_map=aerial_map, **own)

    @property
    def answers_at_end(self) -> bool:
        """True for the batch smoother, whose per-step beliefs are dead
        reckoning (or the online estimates) and whose answer is ``track()``."""
        return self.mode == "smoother"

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
        self._fix_list: list[
            tuple[int, PositionPrior | MixturePrior | InformationSite]
        ] = []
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
        self._anchored_at = 0  # the step the iSAM2 in use started from
        self._frozen = gtsam.Values()  # estimates of the steps before it
        if self._online and self.mode != "fixed_lag":
            self._solver = _new_isam2()
        elif self.mode == "fixed_lag":
            self._solver = gtsam.IncrementalFixedLagSmoother(self.lag_s)
        self._started = True
        if callable(getattr(self.model, "started", None)):
            self.model.started(prior)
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
            if callable(getattr(self.model, "moved", None)):
                self.model.moved(motion)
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
            self._predicted = Gaussian(guess, self._belief_cov + motion.cov)
        else:  # more evidence for the same node: its prediction is the belief
            self._predicted = Gaussian(self._belief_mean, self._belief_cov)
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
        answer = self.model.priors(evidence, self.aerial_map, self._predicted)
        added = 0
        for prior in answer.priors:
            if isinstance(prior, InformationSite) and (
                self.gnc or not self._nodes.takes_information
            ):  # GNC weighs noise models, and a pose's position is not linear
                prior = prior.as_position_prior(self._predicted)
                if prior is None:
                    continue
            self._fix_list.append((self.t, prior))
            self._add(self._prior_factor(self.t, prior), keep=False)
            added += 1
        self.n_fixes += added
        return answer.fix if added else None

    def _prior_factor(self, t: int, prior, kernel: bool = True):
        """The factor of one prior on node ``t`` (GNC brings its own loss, so
        ``kernel`` False leaves a Gaussian prior without its kernel)."""
        if isinstance(prior, MixturePrior):
            return self._nodes.mixture_prior(X(t), prior)
        if isinstance(prior, InformationSite):
            return self._nodes.information_prior(X(t), prior, self._guess[t])
        if not np.isfinite(prior.mean).all():
            raise CvgraphError(f"graph: non-finite prior at step {t}")
        noise = gaussian(prior.cov)
        if kernel:
            noise = robust(noise, prior.kernel, prior.kernel_width)
        return self._nodes.position_prior(X(t), prior.mean, noise)

    def _solve(self, fix: Fix | None) -> Belief:
        key = X(self.t)
        try:
            if self._online:
                if self.mode == "fixed_lag":
                    self._solver.update(self._new, self._new_values, self._stamps)
                else:
                    self._solver.update(self._new, self._new_values)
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
        if (
            self._hold is not None
            and self._online
            and self.mode != "fixed_lag"
            and self.t - self._anchored_at
            >= (self._hold if self._anchored_at == 0 else self._window)
        ):
            self._reanchor(key)
        self._belief_mean, self._belief_cov = np.array(mean), np.array(cov)
        reason = "batch smoother: see track()" if self.mode == "smoother" else None
        return Belief(mean, cov, fix, False, reason)

    def _reanchor(self, key) -> None:
        """Start a fresh iSAM2 from the newest node's estimate and marginal:
        GTSAM's iSAM2 update costs grow with the nodes it holds, so on a long
        drive ``window_steps`` bounds them (the older estimates are kept for
        ``track``; what the new iSAM2 knows of them is that marginal)."""
        estimate = self._solver.calculateEstimate()
        if self._frozen.exists(X(self._anchored_at)):  # the previous anchor:
            self._frozen.erase(X(self._anchored_at))  # this iSAM2 knew more of it
        self._frozen.insert(estimate)
        value = self._nodes.reader(self._solver)(key)
        marginal = self._solver.marginalCovariance(key)
        self._solver = _new_isam2()
        anchor = gtsam.NonlinearFactorGraph()
        anchor.add(self._nodes.anchor(key, value, marginal))
        values = gtsam.Values()
        values.insert(key, value)
        self._solver.update(anchor, values)
        self._anchored_at = self.t

    def track(self) -> list[Belief]:
        """Every node's smoothed belief, using all the evidence of the drive."""
        if not self._started:
            raise CvgraphError("FactorGraphLocalizer: call start() first")
        initial = gtsam.Values()
        for t, g in enumerate(self._guess):
            initial.insert(X(t), self._nodes.value(g, self._yaw[t]))
        graph = gtsam.NonlinearFactorGraph(self._graph)
        n_known = graph.size()
        for t, prior in self._fix_list:
            graph.add(self._prior_factor(t, prior, kernel=not self.gnc))
        if self.mode == "isam2":
            values = gtsam.Values(self._frozen)
            if values.exists(X(self._anchored_at)):
                values.erase(X(self._anchored_at))  # the newer iSAM2 holds it
            values.insert(self._solver.calculateEstimate())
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


# graph.window_steps: auto holds a drive's first AUTO_HOLD_STEPS nodes in one
# iSAM2 (every drive of the paper's length whole), then restarts every
# AUTO_WINDOW_STEPS, so a long drive's step stays at its first steps' cost.
AUTO_HOLD_STEPS, AUTO_WINDOW_STEPS = 5000, 1000


def _restart_cadence(window_steps) -> tuple[int | None, int | None]:
    """``graph.window_steps`` as (steps before the first restart, steps
    between later ones); (None, None): iSAM2 holds the whole drive."""
    if window_steps is None:
        return None, None
    if window_steps == "auto":
        return AUTO_HOLD_STEPS, AUTO_WINDOW_STEPS
    if isinstance(window_steps, bool) or not isinstance(window_steps, int):
        raise CvgraphError(
            f"graph.window_steps: {window_steps!r} is not auto, null or an integer"
        )
    if window_steps < 1:
        raise CvgraphError(f"graph.window_steps: {window_steps!r} is not ≥ 1")
    return window_steps, window_steps


def _new_isam2() -> gtsam.ISAM2:
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(0.01)
    return gtsam.ISAM2(params)
