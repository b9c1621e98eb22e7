"""Why the graph with the compare-all model trails the particle filter: a
particle filter whose likelihood is, each step, the Gaussian site the graph
gets (moment-matched to its own particles' prediction) against the paper's CAPF
filter and iSAM2 with the CAPF model. If the site filter scores like iSAM2, the
Gaussian summary of the compare-all likelihood, not the estimator, is the gap.

    CVGRAPH_DATA=… python benchmarks/capf_gap.py --seeds 0,1,2
"""

from __future__ import annotations

import argparse

import numpy as np
from _regimes import error_table

import cvgraph_pf as pf
from cvgraph.harness import methods


class SiteCAPF:
    """CAPF, read through the Gaussian site a graph would get."""

    def __init__(self, capf: pf.CAPF) -> None:
        self.capf = capf

    def log_likelihood(self, particles, evidence, aerial_map):
        mean = particles.mean(axis=0)
        cov = np.cov(particles.T) + np.eye(2) * 1e-6
        answer = self.capf.priors(evidence, aerial_map, pf.Gaussian(mean, cov))
        if not answer.priors:
            return pf.Update(None, None, answer.reason)
        (site,) = answer.priors
        d = particles - site.mean
        info = np.linalg.inv(site.cov)
        return pf.Update(-0.5 * np.einsum("ij,jk,ik->i", d, info, d))


def site_filter(cfg, amap, rng):
    return pf.ParticleFilter.from_config(
        cfg.filter, amap, SiteCAPF(pf.CAPF.from_config(cfg.capf)), rng
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    args = ap.parse_args()
    methods.register("pf:capf-site", site_filter)
    names = ["pf:capf", "pf:capf-site", "isam2:capf"]
    error_table(names, "default", args.seeds)


if __name__ == "__main__":
    main()
