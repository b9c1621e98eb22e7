"""Multi-hypothesis fix priors: which clusters become hypotheses. Each variant
is ``isam2:mh`` with its own retrieval depth k, mean-shift bandwidth (m),
number of hypotheses and minimum support (and optionally its kernel, null
weight, how the factor chooses its hypothesis: ``kernel`` or ``gaussian``
cost, and the share of the largest cluster's support that a later one needs
to be a hypothesis), against ``isam2:fix`` (the paper's k = 20 and 20 m, one cluster).

    CVGRAPH_DATA=… PYTHONPATH=. python benchmarks/mh_variants.py \\
        --regime hard --seeds 7 --variants 20/20/3/3,50/10/8/3/gm/0.2/gaussian
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from _regimes import graph_method, variant_study

import cvgraph_pf as pf


@dataclass
class SharedFixes(pf.FixModel):
    """A fix model whose clusters after the largest need at least ``share`` of
    the largest one's support to be used."""

    share: float = 0.0

    def used(self, fixes):
        used = super().used(fixes)
        if not used:
            return used
        least = self.share * used[0].support
        return [used[0], *(f for f in used[1:] if f.support >= least)]


def factory(spec: str):
    k, bw, h, ms, *rest = spec.split("/")
    kernel, null, choose_by, share = [*rest, None, None, None, None][:4]

    def model_of(cfg):
        base = pf.MixtureFix.from_config(cfg.graph, cfg.ppf)
        fixes = replace(base.fixes, k=int(k), bandwidth=float(bw), min_support=int(ms))
        if share is not None:
            fixes = SharedFixes(**vars(fixes), share=float(share))
        return pf.MixtureFix(
            fixes,
            int(h),
            float(null or base.null_weight),
            base.null_area,
            kernel or base.kernel,
            base.kernel_width,
            choose_by or base.choose_by,
        )

    return graph_method(model_of)


def main() -> None:
    variant_study(
        __doc__, "isam2:mh-", factory, "20/20/3/3,50/10/8/3", ["isam2:fix", "isam2:mh"]
    )


if __name__ == "__main__":
    main()
