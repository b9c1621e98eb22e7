"""The CAPF evidence as the graph's prior: the grid site (a Gaussian fitted
to the likelihood × the graph's Gaussian prediction, ``graph.capf_site:
grid``) against what a ``pf:capf`` filter beside the graph gained each step
(``cvgraph_pf.FilterSite``, ``graph.capf_site: filter``, the default), with
the side filter's particle count. Each variant is ``mode/particles`` (0: the
config's filter count; ``grid``: the grid site).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/capf_filter_site.py \\
        --regime hard --seeds 7 --nees \\
        --variants isam2/grid,isam2/0,smoother/grid,smoother/0

Measured before it was adopted (repetitive city, development seed 7, 5
runs; mean error m and NEES ≤ 5.99 share, complete / test): pf:capf 6.42 /
8.29 (0.96 / 0.91); iSAM2 on the grid site 9.37 / 12.56 (0.86 / 0.75), on
filter sites 6.96 / 8.86 (0.92 / 0.86), 2000 particles 6.98 / 8.87 (0.93 /
0.87); the smoother on the grid site 6.68 / 9.67 (0.85 / 0.68), on filter
sites 4.87 / 6.95 (0.93 / 0.81), 2000 particles 4.78 / 6.59 (0.94 / 0.85).
Also tried, not kept: the site's covariance ×1.5 (iSAM2 7.39 / 9.22, 0.93 /
0.88) and only steps whose posterior narrows in every direction (7.53 /
9.50, 0.93 / 0.86). A site is a small difference of two noisy particle-cloud
information matrices (one complete-drive run: its information ÷ the grid
site's from the same cloud moments 0.71 / 1.12 / 1.90 / 4.47 at the 10th /
50th / 90th / 99th percentile), which more particles calm.
"""

from __future__ import annotations

from dataclasses import replace

from _regimes import variant_study

from cvgraph.harness import methods


def factory(spec: str):
    mode, particles = spec.split("/")

    def build(cfg, amap, rng, step_s):
        if particles == "grid":
            graph = replace(cfg.graph, capf_site="grid")
        else:
            graph = replace(cfg.graph, capf_site="filter")
            graph = replace(graph, capf_particles=int(particles) or None)
        return methods.build(
            f"{mode}:capf", replace(cfg, graph=graph), amap, rng, step_s
        )

    return build


def main() -> None:
    variant_study(__doc__, "capf-site-", factory, "isam2/grid,isam2/0", ["pf:capf"])


if __name__ == "__main__":
    main()
