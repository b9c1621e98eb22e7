"""A likelihood as a factor graph's prior, summarised by a particle filter
that runs beside the graph on the same odometry and evidence
(``FilterSite``). Each step's site is what the filter drew from that step's
evidence: its posterior moments divided by its prediction's. The grid site
(``site_from_likelihood``) fits the likelihood times the graph's Gaussian
prediction instead, and so cannot know a prediction that is not one
Gaussian; the filter's cloud carries that shape from step to step."""

from __future__ import annotations

from .filter import ParticleFilter
from .priors import Priors, divide_gaussians
from .state import Gaussian, Motion


class FilterSite:
    """A graph's measurement model made of the particle filter ``filt`` (its
    likelihood, particles and resampling). The graph tells it each start
    (``started``) and each step's odometry (``moved``); ``priors`` then
    updates the filter with the step's evidence and answers the Gaussian
    site ``N(posterior) / N(prediction)`` of the filter's moments, or no
    prior when the filter could not use the evidence or gained nothing."""

    # The site comes from the filter's own prediction, not the graph's, so a
    # batch smoother needs no online solve beside it.
    needs_prediction = False

    def __init__(self, filt: ParticleFilter) -> None:
        self.filt = filt

    def __repr__(self) -> str:
        return (
            f"FilterSite({self.filt.likelihood!r}, {self.filt.n_particles} particles)"
        )

    def started(self, prior: Gaussian) -> None:
        self.filt.start(prior)

    def moved(self, motion: Motion) -> None:
        self.filt.predict(motion)

    def priors(self, evidence, aerial_map, predicted: Gaussian) -> Priors:
        before = self.filt.estimate()
        self.filt.update(evidence)
        after = self.filt.estimate()
        self.filt.resample_if_due()
        if after.degenerate:
            return Priors((), after.fix, after.reason)
        site = divide_gaussians(after.mean, after.cov, before.mean, before.cov)
        if site is None:
            return Priors((), after.fix, "the filter gained nothing this step")
        return Priors((site,), after.fix)
