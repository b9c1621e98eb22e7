"""The raw-IMU graph as an estimator (``imu:`` methods): ``ImuLocalizer``
driven by each step's ``ImuMotion`` and a measurement model's priors, with
re-anchoring when a run of wrong fixes has pulled the stiff chain off."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cvgraph_pf import (
    Belief,
    Gaussian,
    ImuMotion,
    InformationSite,
    MixturePrior,
    Motion,
    PositionPrior,
)
from cvgraph_pf._validate import one_of, positive, positive_int
from cvgraph_pf.kernels import kernel_width

from ..errors import CvgraphError
from .imu import OPTIMIZERS, ImuLocalizer, ImuNoise

# What a fix's kernel measures its disagreement against (ImuGraph's kernel_by).
KERNEL_BY = ("fix", "innovation")


class ImuGraph:
    """The estimator contract over ``ImuLocalizer``: each step's ``ImuMotion``
    brings the raw IMU since the previous image, and the measurement model's
    position priors become GPS-like factors. Heading and speed come from the
    IMU: only the start is set from the first increment (its direction and
    speed, weakly held), as a driver's first seconds of odometry would give
    them. The first image's evidence, before any IMU, is not used.

    A stiff IMU chain that a run of wrong fixes has pulled off cannot come
    back: the kernel then discards every later fix. So when the last
    ``lost_steps`` fixes all lie beyond the χ²₂ 99.7 % gate of the estimate
    (by the fix's covariance, as the kernel weighs it) and most of them (60 %)
    agree once carried to one time by the odometry (within ``agree_m``), the
    graph starts again at the latest fix, with the heading and speed of the
    last ten increments; ``reanchors`` counts it. ``lost_steps`` None turns
    it off. On the repetitive city a run of wrong fixes along another street
    can pass the test too; so a chain that has taken ``lost_steps`` fixes
    inside the gate since it (re)started re-anchors no further than
    ``max_jump_m`` from its estimate (None: any distance): accepted fixes
    drag a chain by tens of metres, not by blocks, while a chain that never
    agreed with a fix (a wrong start) may jump anywhere. ``reanchor_jumps``
    lists the distances of the re-anchors taken, ``refused_jumps`` of those
    refused. A chain whose speed estimate exceeds ``MAX_SPEED`` has run away
    (the paper's ``ppf`` Gaussian, which has no kernel, can pull a key
    hundreds of metres and give it a velocity it then integrates without
    bound): it starts again at its last estimate with the odometry's
    heading and speed, and ``runaways`` counts it.

    ``kernel_by`` says what a fix's robust kernel measures its disagreement
    against: ``"fix"`` the fix's own covariance (as the velocity graph does),
    ``"innovation"`` the fix's covariance plus the prediction's — the kernel's
    width grows by the largest ratio of the two's standard deviations, so a
    fix is discarded only when it disagrees with the estimate beyond both
    their uncertainties, and a chain that has drifted (its covariance grown)
    takes fixes again.

    With the ``mh`` model (``MixtureFix``) each key takes the hypothesis that
    the IMU's prediction of it is assigned, or none for the null, and keeps
    it (``ImuLocalizer.step``); its hypotheses keep their kernels' widths.
    With ``capf`` each step's prior is the compare-all grid site at the
    prediction, or a filter site (``FilterSite``): its particle filter moves
    by the velocity odometry, as the velocity graphs' does, and its site is
    its own update divided by its own prediction, turned into a Gaussian
    measurement about the IMU's prediction (directions the evidence does not
    inform pull nothing). The chain's motion is the IMU's; the filter keeps
    the cross-view evidence where the odometry says the car is, so the
    method trusts the velocity odometry too (a filter moved by the IMU's own
    prediction drifts off with a chain whose velocity is wrong). The filter
    and the chain follow each other, so the two never disagree: the lost
    test weighs the ``relocaliser``'s fixes from the same evidence instead
    (none: never lost), and a re-anchor restarts the filter at the fix too,
    under the same ``max_jump_m``.
    ``window_steps``, ``redecide_steps`` and ``optimizer`` are the
    localizer's (``imu.window_steps``, ``imu.redecide_steps``,
    ``imu.optimizer``).
    """

    GATE2 = 11.83  # χ²₂ 99.73 %: a 3σ disagreement in two dimensions
    MAX_SPEED = 50.0  # m/s: beyond a road vehicle's speed, a chain has run away

    def __init__(
        self,
        model,
        noise: ImuNoise | None = None,
        aerial_map=None,
        lost_steps: int | None = 25,
        agree_m: float = 20.0,
        kernel_by: str = "fix",
        window_steps: int | None = None,
        max_jump_m: float | None = None,
        relocaliser=None,
        redecide_steps: int | None = None,
        optimizer: str = "gauss-newton",
    ) -> None:
        if not callable(getattr(model, "priors", None)):
            raise CvgraphError(
                f"imu: the IMU graph takes models with position priors (fix, "
                f"ppf, mh, capf), not {model!r}"
            )
        # A model that follows the motion itself (a filter site), as the graph asks.
        self._site = callable(getattr(model, "moved", None))
        self.model, self.noise, self.aerial_map = model, noise or ImuNoise(), aerial_map
        self.lost_steps, self.agree_m = lost_steps, agree_m
        if kernel_by not in KERNEL_BY:
            raise CvgraphError(
                f"imu.kernel_by: '{kernel_by}' is not one of {', '.join(KERNEL_BY)}"
            )
        self.kernel_by, self.window_steps = kernel_by, window_steps
        if redecide_steps is not None:
            redecide_steps = positive_int(redecide_steps, "imu.redecide_steps")
        self.redecide_steps = redecide_steps
        self.optimizer = one_of(optimizer, OPTIMIZERS, "imu.optimizer")
        if max_jump_m is not None:
            max_jump_m = positive(max_jump_m, "imu.reanchor_max_m")
        self.max_jump_m = max_jump_m
        self.relocaliser = relocaliser
        self._loc: ImuLocalizer | None = None

    def start(self, prior: Gaussian) -> Belief:
        self._prior, self._loc = prior, None
        self._last = Belief(np.asarray(prior.mean), np.asarray(prior.cov))
        self._odometry = np.zeros(2)  # the increments' sum so far
        self._recent: list[np.ndarray] = []  # the latest motions' increments
        self._off: list[tuple[np.ndarray, np.ndarray]] = []  # (fix, odometry)
        self.reanchors = 0
        self.runaways = 0  # restarts of a chain faster than MAX_SPEED
        self.reanchor_jumps: list[float] = []
        self.refused_jumps: list[float] = []
        self._agreed = 0  # fixes inside the gate since the chain (re)started
        if self._site:
            self.model.started(prior)
        return self._last

    def _begin(self, seg, mean, cov2, deltas, motion_cov) -> None:
        dt = seg.t1 - seg.t0
        v = np.r_[np.mean(deltas, axis=0) / dt, 0.0]
        yaw = float(np.arctan2(v[1], v[0]))
        cov = np.eye(3)
        cov[:2, :2] = cov2
        self._loc = ImuLocalizer(
            self.noise,
            window_steps=self.window_steps,
            redecide_steps=self.redecide_steps,
            optimizer=self.optimizer,
        )
        v_sigma = float(np.sqrt(np.trace(motion_cov) / 2 / len(deltas))) / dt + 0.1
        self._loc.start(seg.t0, np.r_[mean, 0.0], cov, v, yaw, v_sigma)

    def step(self, motion, evidence) -> Belief:
        if motion is None:
            return self._last
        if not isinstance(motion, ImuMotion) or motion.imu is None:
            raise CvgraphError(
                "imu: this method needs the drive's IMU (an ImuMotion per step); "
                "the data set has no imu.csv"
            )
        seg = motion.imu
        self._odometry = self._odometry + motion.delta
        self._recent = [*self._recent[-9:], np.asarray(motion.delta)]
        if self._loc is None:
            self._begin(
                seg, self._prior.mean, self._prior.cov, [motion.delta], motion.cov
            )
        elif self._loc.speed > self.MAX_SPEED:
            # Pulled without a kernel by a fix far off, a chain takes a velocity
            # it then integrates without bound: start it again where it is,
            # with the heading and speed of the latest increments.
            self.runaways += 1
            self._begin(seg, self._last.mean, self._last.cov, self._recent, motion.cov)
        priors = ()
        # Where the IMU puts this key (the step below reuses the integration);
        # the spread is the last belief's widened by the motion's.
        ahead = self._loc.predict(seg.t1, seg.t, seg.acc, seg.gyro)
        predicted = Gaussian(ahead, self._last.cov + motion.cov)
        divisor = predicted  # what a site is taken against
        if self._site:
            # The site's filter moves by the velocity odometry, as the velocity
            # graphs' does, and its site is its own update over its own
            # prediction: the evidence as a Gaussian where the filter's cloud
            # is. The chain's motion stays the IMU's, but its sites draw it to
            # where the odometry put the cloud: the method trusts both. (Moved
            # by the IMU's prediction instead, cloud and chain drift off
            # together.)
            self.model.moved(Motion(motion.delta, motion.cov))
            divisor = self.model.prediction()
        if evidence is not None and getattr(evidence, "valid", True):
            answer = self.model.priors(evidence, self.aerial_map, divisor)
            priors = [
                q for p in answer.priors if (q := _as_prior(p, predicted)) is not None
            ]
            if self.kernel_by == "innovation":
                priors = [widened(p, predicted.cov) for p in priors]
            candidates = self._candidates(priors, evidence, predicted)
            if self._lost(candidates, predicted):
                latest = candidates[0]
                jump = float(np.linalg.norm(latest.mean - predicted.mean))
                if self._may_jump(jump):
                    self.reanchors += 1
                    self.reanchor_jumps.append(jump)
                    self._off, self._agreed = [], 0
                    self._begin(seg, latest.mean, latest.cov, self._recent, motion.cov)
                    if self._site:  # the site's filter starts there too
                        self.model.started(Gaussian(latest.mean, latest.cov))
                        priors = []
                else:
                    self.refused_jumps.append(jump)
        self._last = self._loc.step(
            seg.t1, seg.t, seg.acc, seg.gyro, priors=tuple(priors)
        )
        return self._last

    def _candidates(self, priors, evidence, predicted) -> list[PositionPrior]:
        """What the lost test weighs: this step's prior as its hypotheses, or
        for a filter site, whose filter follows the chain and so never
        disagrees with it, the ``relocaliser``'s fix from the same evidence."""
        if self._site:
            if self.relocaliser is None:
                return []
            answer = self.relocaliser.priors(evidence, self.aerial_map, predicted)
            priors = answer.priors
        return _hypotheses(priors[0]) if priors else []

    def _lost(self, candidates: list[PositionPrior], predicted: Gaussian) -> bool:
        """Whether the last ``lost_steps`` fixes disagree with the estimate and
        agree with each other (``candidates``: this step's fix, or a mixture's
        hypotheses, largest first, all of which must disagree)."""
        if not candidates or self.lost_steps is None:
            return False
        # Judged as the kernel judges a fix: by the fix's own covariance (the
        # estimate's grows without bound once it is off).
        first = candidates[0]
        far = all(
            (c.mean - predicted.mean) @ np.linalg.solve(c.cov, c.mean - predicted.mean)
            > self.GATE2
            for c in candidates
        )
        if not far:
            self._off = []
            self._agreed += 1
            return False
        self._off = [*self._off[-(self.lost_steps - 1) :], (first.mean, self._odometry)]
        if len(self._off) < self.lost_steps:
            return False
        # Each fix carried to now by the odometry since it was taken; most of
        # them (wrong fixes come in too) must agree on one place.
        here = np.array([f + (self._odometry - o) for f, o in self._off])
        near = np.linalg.norm(here - np.median(here, axis=0), axis=1) <= self.agree_m
        return bool(near.mean() >= 0.6)

    def _may_jump(self, jump: float) -> bool:
        """Whether a re-anchor ``jump`` m away is plausible: any distance for a
        chain that has not yet agreed with ``lost_steps`` fixes, else at most
        ``max_jump_m`` (None: any distance)."""
        if self.lost_steps is None or self._agreed < self.lost_steps:
            return True
        return self.max_jump_m is None or jump <= self.max_jump_m


def _as_prior(prior, predicted: Gaussian):
    """A site as the Gaussian measurement the chain's GPS factors take
    (None where it gains nothing); other priors as they are."""
    if isinstance(prior, InformationSite):
        return prior.as_position_prior(predicted)
    return prior


def _hypotheses(prior: PositionPrior | MixturePrior) -> list[PositionPrior]:
    """A prior as its hypotheses, largest first (a fix is its own one)."""
    if isinstance(prior, MixturePrior):
        return [
            PositionPrior(m, c, prior.kernel, prior.kernel_width)
            for m, c in zip(prior.means, prior.covs, strict=True)
        ]
    return [prior]


def widened(prior: PositionPrior | MixturePrior, predicted_cov: np.ndarray):
    """``prior`` with its kernel's width scaled so that the kernel measures a
    disagreement against the fix's covariance plus ``predicted_cov``: by the
    square root of the largest eigenvalue of cov⁻¹ (cov + predicted_cov), the
    worst direction's ratio of the two standard deviations."""
    if prior.kernel is None or isinstance(prior, MixturePrior):
        return prior  # a mixture's hypotheses keep their kernels (ImuGraph)
    ratio = np.linalg.eigvals(np.linalg.solve(prior.cov, prior.cov + predicted_cov))
    scale = float(np.sqrt(np.max(ratio.real)))
    return replace(
        prior, kernel_width=kernel_width(prior.kernel, prior.kernel_width) * scale
    )
