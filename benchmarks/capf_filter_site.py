"""The CAPF evidence as the graph's prior, summarised by a particle filter:
a ``pf:capf`` filter runs beside the graph on the same odometry and
evidence, and each step's site is the filter's posterior moments divided by
its prediction's (``divide_gaussians``), the information the filter drew
from that step. The whole-grid Gaussian site (``isam2:capf``) fits the
likelihood × the graph's Gaussian prediction instead, so it cannot know a
prediction that is not one Gaussian; the filter's cloud can.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/capf_filter_site.py \\
        --regime hard --seeds 7 --variants isam2/1,isam2/1.5,isam2/1/1,smoother/1

Measured (repetitive city, development seed 7, 5 runs; mean error m and
NEES ≤ 5.99 share, complete / test): pf:capf 6.42 / 8.29 (0.96 / 0.91),
isam2:capf (grid site) 9.37 / 12.56 (0.86 / 0.75), filter site 6.96 / 8.86
(0.92 / 0.86), inflated ×1.5 7.39 / 9.22 (0.93 / 0.88), strict 7.53 / 9.50
(0.93 / 0.86), the smoother on filter sites 52.55 / 34.38 (0.80 / 0.81).
Online the graph follows its filter, nearly as well and less consistently;
smoothed, the sites fail: each is a difference of two particle-cloud
information matrices, a small difference of noisy quantities (one run of
the complete drive: filter-site information ÷ the grid site's on the same
cloud moments 0.71 / 1.12 / 1.90 / 4.47 at the 10th / 50th / 90th / 99th
percentile, site means apart by 36 m at the 90th), which the filter's own
posterior never exposes and a smoother sums over the drive. Not adopted.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _regimes import error_table, study_parser
from mh_persist import TellingLocalizer

import cvgraph_pf as pf
from cvgraph.harness import methods
from cvgraph_pf.priors import divide_gaussians


class FilterSite:
    """A measurement model for the graph whose site each step is what a
    particle filter ``filt`` gained from that step's evidence."""

    needs_prediction = False

    def __init__(
        self, filt, bandwidth: float, inflate: float = 1.0, strict: bool = False
    ) -> None:
        self.filt = filt
        self.bandwidth = bandwidth
        self.inflate, self.strict = inflate, strict

    def started(self, prior) -> None:
        self.filt.start(prior)

    def moved(self, motion) -> None:
        self.filt.predict(motion)

    def priors(self, evidence, aerial_map, predicted):
        f = self.filt
        before = f.estimate()
        f.update(evidence)
        after = f.estimate()
        if f.resample_below_ess is None or (
            after.ess < f.resample_below_ess * f.n_particles
        ):
            f.resample()
        site = None
        gains = np.linalg.eigvalsh(before.cov - after.cov).min() > 0
        if not after.degenerate and (gains or not self.strict):
            site = divide_gaussians(after.mean, after.cov, before.mean, before.cov)
        if site is not None and self.inflate != 1.0:
            site = pf.PositionPrior(site.mean, self.inflate * site.cov)
        if site is None:
            return pf.Priors((), after.fix, after.reason or "the filter gained nothing")
        return pf.Priors((site,), after.fix)


def factory(mode: str, inflate: float = 1.0, strict: bool = False, particles: int = 0):
    def build(cfg, amap, rng, step_s):
        if particles:
            cfg = replace(cfg, filter=replace(cfg.filter, n_particles=particles))
        filt = methods.build("pf:capf", cfg, amap, rng, step_s)
        model = FilterSite(filt, cfg.ppf.bandwidth, inflate, strict)
        return TellingLocalizer.from_config(
            cfg.graph, mode, step_s, cfg.ppf, model, amap
        )

    return build


def main() -> None:
    ap = study_parser(__doc__, "7", "hard")
    ap.add_argument(
        "--variants",
        default="isam2/1",
        help="mode/inflation[/strict[/particles]]: strict (1) drops a step whose "
        "filter posterior is not narrower than its prediction in every "
        "direction; particles: the side filter's count (0: the config's)",
    )
    ap.add_argument("--baselines", default="pf:capf,isam2:capf")
    args = ap.parse_args()
    names = [n for n in args.baselines.split(",") if n]
    for v in args.variants.split(","):
        mode, inflate, strict, particles = [*v.split("/"), "0", "0"][:4]
        name = f"{mode}:capf-pfsite-{v.partition('/')[2].replace('/', '-')}"
        build = factory(mode, float(inflate), strict == "1", int(particles))
        methods.register(name, build, timed=True)
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=True)


if __name__ == "__main__":
    main()
