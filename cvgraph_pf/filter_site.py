"""A likelihood as a factor graph's prior, summarised by a particle filter
that runs beside the graph on the same odometry and evidence
(``FilterSite``). Each step's site is what turns the graph's Gaussian
prediction into the filter's posterior moments: the graph's belief then
follows the filter's cloud, which carries a shape that is not one Gaussian
from step to step. The grid site (``site_from_likelihood``) fits the
likelihood times the graph's Gaussian prediction instead, and cannot know
that shape."""

from __future__ import annotations

from .filter import ParticleFilter
from .priors import InformationSite, Priors
from .state import Gaussian, Motion


class FilterSite:
    """A graph's measurement model made of the particle filter ``filt`` (its
    likelihood, particles and resampling). The graph tells it each start
    (``started``) and each step's odometry (``moved``); ``priors`` then
    updates the filter with the step's evidence and answers the
    ``InformationSite`` ``N(posterior) / predicted`` of the filter's posterior
    moments over the graph's prediction — exact, so it may widen the graph's
    belief where the filter's cloud spread — or no prior when the filter
    could not use the evidence."""

    # The site divides by the graph's own prediction (a filter's is a noisy
    # cloud estimate, and a graph whose belief has drifted from the filter's
    # would keep the drift), so a batch smoother keeps an iSAM2 beside it.
    needs_prediction = True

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

    def prediction(self) -> Gaussian:
        """The filter's own prediction: its cloud's moments after ``moved``."""
        b = self.filt.estimate()
        return Gaussian(b.mean, b.cov)

    def priors(self, evidence, aerial_map, predicted: Gaussian) -> Priors:
        self.filt.update(evidence)
        after = self.filt.estimate()
        self.filt.resample_if_due()
        if after.degenerate:
            return Priors((), after.fix, after.reason)
        site = InformationSite.between(after, predicted)
        if site is None:
            return Priors((), after.fix, "the filter's cloud collapsed this step")
        return Priors((site,), after.fix)
