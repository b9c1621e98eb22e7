"""The CAPF evidence as the graph's prior: the grid site (a Gaussian fitted
to the likelihood × the graph's Gaussian prediction, ``graph.capf_site:
grid``) against the site that turns the graph's prediction into the
posterior of a ``pf:capf`` filter beside the graph (``cvgraph_pf.FilterSite``,
``graph.capf_site: filter``, the default), with the side filter's particle
count. Each variant is ``mode/particles`` (0: the filter's own count, 200;
``grid``: the grid site; the default ``graph.capf_particles`` is 1000).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/capf_filter_site.py \\
        --regime hard --seeds 7 --nees \\
        --variants isam2/grid,isam2/0,smoother/grid,smoother/0

Measured on the repetitive city, development seed 7, 5 runs (mean error m
and NEES ≤ 5.99 share, complete / test): pf:capf 6.42 / 8.29 (0.96 /
0.91); iSAM2 on the grid site 9.37 / 12.56 (0.86 / 0.75); the smoother on
it 6.68 / 9.67 (0.85 / 0.68).

The filter site, first as a Gaussian prior — the filter's posterior moments
divided by its own prediction's, a direction that did not narrow clipped to
a floor without pull (2026-12-21, stop 30): iSAM2 6.96 / 8.86 (0.92 /
0.86), 2000 particles 6.98 / 8.87; the smoother 4.87 / 6.95 (0.93 / 0.81),
2000 particles 4.78 / 6.59. Also tried then: the site's covariance ×1.5
(7.39 / 9.22, 0.93 / 0.88), only steps whose posterior narrows in every
direction (7.53 / 9.50, 0.93 / 0.86). Clipping was the loss: divided by
the filter's prediction a step lost a direction on 49 % of the steps
(8365 of 17 065), and nothing was gained on 4 %; divided by the graph's
prediction instead (the graph then follows the filter rather than keeping a
drift of its own; scratch code) 6.76 / 8.63 (0.93 / 0.88), clipped on 82 %
of the steps, since the graph's belief cannot widen under a Gaussian
prior. Now (stop 31) the site is exact — the ``InformationSite`` that turns
the graph's prediction into the filter's posterior moments, indefinite
where the cloud spread, a linear GTSAM factor: iSAM2 6.29 / 8.14 (0.96 /
0.92), fixed-lag 6.44 / 8.04 (0.96 / 0.92), the smoother 4.35 / 5.90
(0.97 / 0.93); with 1000 side particles iSAM2 6.24 / 8.02 (0.97 / 0.93),
the smoother 4.29 / 5.78 (0.97 / 0.93), so 1000 became the default.
"""

from __future__ import annotations

from dataclasses import replace

from _regimes import grid_site_method, variant_study

from cvgraph.harness import methods


def factory(spec: str):
    mode, particles = spec.split("/")
    if particles == "grid":
        return grid_site_method(mode)

    def build(cfg, amap, rng, step_s):
        graph = replace(
            cfg.graph, capf_site="filter", capf_particles=int(particles) or None
        )
        return methods.build(
            f"{mode}:capf", replace(cfg, graph=graph), amap, rng, step_s
        )

    return build


def main() -> None:
    variant_study(__doc__, "capf-site-", factory, "isam2/grid,isam2/0", ["pf:capf"])


if __name__ == "__main__":
    main()
