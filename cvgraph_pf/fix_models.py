"""The robust fix models: mean-shift fixes as robust Gaussians (``RobustFix``)
or as multi-hypothesis mixtures with a null hypothesis (``MixtureFix``), each
answering a particle filter (log-likelihoods) and a factor graph (priors)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._config import settings_for
from ._validate import one_of, positive, positive_int
from .aerial_map import AerialMap
from .errors import CvgraphError
from .evidence import Evidence
from .fixes import Fix, FixModel
from .kernels import check_kernel, robust_loss
from .likelihoods import Update, mahalanobis2
from .priors import CHOICES, MixturePrior, PositionPrior, Priors
from .state import Gaussian


class RobustFix:
    """The robust fix model: each used mean-shift fix (``FixModel``: support,
    clusters, covariance) a Gaussian in position under a robust ``kernel``.

    For a particle filter ``log w_i = −Σ_fixes ρ(e_i)``, with ``e_i`` the
    particle's Mahalanobis distance to the fix and ρ the kernel's loss
    (``cvgraph_pf.kernels``, GTSAM's losses); for a graph, the same fixes as
    robust priors, so both families weigh a position alike.
    """

    def __init__(
        self,
        fixes: FixModel | None = None,
        kernel: str | None = "gm",
        kernel_width: float | None = None,
    ) -> None:
        self.fixes = fixes or FixModel()
        self.kernel = check_kernel(kernel, "RobustFix kernel")
        self.kernel_width = kernel_width
        if kernel_width is not None:
            positive(kernel_width, "RobustFix kernel_width")

    @classmethod
    def from_config(cls, conf: object, ppf: object | None = None) -> RobustFix:
        """From the graph's settings (kernel, fix model), the fix's ``k`` and
        ``bandwidth`` from the PPF's."""
        own = settings_for(cls.__init__, conf, ("fixes",))
        return cls(FixModel.from_config(conf, ppf), **own)

    def __repr__(self) -> str:
        return (
            f"RobustFix({self.fixes}, kernel={self.kernel}, width={self.kernel_width})"
        )

    @property
    def bandwidth(self) -> float:
        return self.fixes.bandwidth

    per_particle = True  # runs may be weighted in one call

    def log_likelihood(
        self, particles: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> Update:
        used, fix, reason = self.fixes.select(evidence)
        if not used:
            return Update(None, fix, reason)
        ll = np.zeros(len(particles))
        for f in used:
            info = np.linalg.inv(self.fixes.covariance(f))
            d2 = mahalanobis2(particles - f.mean, info)
            ll -= robust_loss(d2, self.kernel, self.kernel_width)
        return Update(ll, fix)

    def priors(
        self, evidence: Evidence, aerial_map: AerialMap | None, predicted: Gaussian
    ) -> Priors:
        used, fix, reason = self.fixes.select(evidence)
        return Priors(
            tuple(
                PositionPrior(
                    f.mean, self.fixes.covariance(f), self.kernel, self.kernel_width
                )
                for f in used
            ),
            fix,
            reason,
        )


def map_area(aerial_map: AerialMap | None) -> float:
    """The area (m²) of the aerial map's bounding box, at least 1 km²."""
    if aerial_map is None:
        raise CvgraphError(
            "MixtureFix: give null_area, or the aerial map to take it from"
        )
    span = aerial_map.span
    return float(max(span[0] * span[1], 1e6))


class MixtureFix:
    """Multi-hypothesis fixes: a step's ``hypotheses`` largest clusters (each
    with the ``FixModel`` covariance, weighted by its support) and a null
    hypothesis of probability ``null_weight`` that none is right, uniform over
    ``null_area`` m² (default: the aerial map's bounding box).

    A particle filter weights by the mixture's density; a factor graph gets it
    as one ``MixturePrior`` (a max-mixture factor), so that a step whose
    largest cluster is wrong follows another that agrees with the odometry,
    and a step where none agrees pulls nothing. ``choose_by`` assigns a
    position its hypothesis by the kernelled or the plain Gaussian terms
    (``MixturePrior``). ``hypothesis_correlation_steps``, when given, takes
    the place of the fix model's ``correlation_steps`` in the hypotheses'
    covariances (None: the fix model's). ``hypothesis_gate``, when given,
    keeps a graph's hypotheses after the largest only within that squared
    Mahalanobis distance of the prediction, by a fix's one-step covariance
    (before the correlated-fix inflation) plus the prediction's; a particle
    filter, which has no prediction to give, keeps them all.
    """

    # A max-mixture's cost has a minimum per hypothesis: a batch smoother
    # started from dead reckoning falls into the wrong ones, so it starts
    # from the online estimates (which need the prediction) instead.
    needs_prediction = True

    def __init__(
        self,
        fixes: FixModel | None = None,
        hypotheses: int = 3,
        null_weight: float = 0.2,
        null_area: float | None = None,
        kernel: str | None = None,
        kernel_width: float | None = None,
        choose_by: str = "gaussian",
        hypothesis_correlation_steps: float | None = None,
        hypothesis_gate: float | None = None,
    ) -> None:
        self.kernel = check_kernel(kernel, "MixtureFix kernel")
        self.kernel_width = kernel_width
        self.choose_by = one_of(choose_by, CHOICES, "MixtureFix choose_by")
        hypotheses = positive_int(hypotheses, "MixtureFix hypotheses")
        self.fixes = replace(fixes or FixModel(), clusters=hypotheses)
        if hypothesis_correlation_steps is not None:
            steps = positive(
                hypothesis_correlation_steps, "MixtureFix hypothesis_correlation_steps"
            )
            self.fixes = replace(self.fixes, correlation_steps=steps)
        self.null_weight = positive(null_weight, "MixtureFix null_weight")
        if self.null_weight >= 1:
            raise CvgraphError(
                f"MixtureFix null_weight: a probability below 1, got {null_weight}"
            )
        self.null_area = None if null_area is None else positive(null_area, "null_area")
        self.hypothesis_gate = None
        if hypothesis_gate is not None:
            self.hypothesis_gate = positive(
                hypothesis_gate, "MixtureFix hypothesis_gate"
            )

    @classmethod
    def from_config(cls, conf: object, ppf: object | None = None) -> MixtureFix:
        """From the graph's settings (fix model, hypotheses, null), the fix's
        ``k`` and ``bandwidth`` from the PPF's."""
        own = settings_for(cls.__init__, conf, ("fixes",))
        return cls(FixModel.from_config(conf, ppf), **own)

    def __repr__(self) -> str:
        return (
            f"MixtureFix({self.fixes}, null_weight={self.null_weight}, "
            f"null_area={self.null_area}, kernel={self.kernel}, "
            f"choose_by={self.choose_by})"
        )

    @property
    def bandwidth(self) -> float:
        return self.fixes.bandwidth

    def mixture(
        self, evidence: Evidence, aerial_map: AerialMap | None
    ) -> tuple[MixturePrior | None, Fix | None, str | None]:
        """This step's mixture, the largest fix, and why there is none."""
        fm = self.fixes
        used, fix, reason = fm.select(evidence)
        if not used:
            return None, fix, reason
        support = np.array([f.support for f in used], dtype=np.float64)
        area = self.null_area if self.null_area is not None else map_area(aerial_map)
        mix = MixturePrior(
            np.array([f.mean for f in used]),
            np.array([fm.covariance(f) for f in used]),
            (1.0 - self.null_weight) * support / support.sum(),
            self.null_weight,
            area,
            self.kernel,
            self.kernel_width,
            self.choose_by,
        )
        return mix, fix, None

    per_particle = True  # runs may be weighted in one call

    def log_likelihood(
        self, particles: np.ndarray, evidence: Evidence, aerial_map: AerialMap
    ) -> Update:
        mix, fix, reason = self.mixture(evidence, aerial_map)
        if mix is None:
            return Update(None, fix, reason)
        return Update(mix.log_density(particles), fix)

    def priors(
        self, evidence: Evidence, aerial_map: AerialMap | None, predicted: Gaussian
    ) -> Priors:
        mix, fix, reason = self.mixture(evidence, aerial_map)
        gate = self.hypothesis_gate
        if mix is not None and gate is not None and predicted is not None:
            mix = self.gated(mix, predicted)
        return Priors(() if mix is None else (mix,), fix, reason)

    def gated(self, mix: MixturePrior, predicted: Gaussian) -> MixturePrior:
        """``mix`` without the later hypotheses beyond ``hypothesis_gate`` of
        ``predicted``; the kept weights scaled back to the mixture's total."""
        keep = self.prediction_distances(mix, predicted) <= self.hypothesis_gate
        keep[0] = True  # the largest is kept, as the single-hypothesis model keeps it
        return mix if keep.all() else mix.reweighted(keep)

    def prediction_distances(
        self, mix: MixturePrior, predicted: Gaussian, one_step: bool = True
    ) -> np.ndarray:
        """Each hypothesis' squared Mahalanobis distance from ``predicted``:
        by its covariance, with ``one_step`` before the correlated-fix
        inflation, plus the prediction's."""
        shrink = self.fixes.correlation_steps if one_step else 1.0
        d = mix.means - predicted.mean
        return np.array(
            [
                r @ np.linalg.solve(c / shrink + predicted.cov, r)
                for r, c in zip(d, mix.covs, strict=True)
            ]
        )
