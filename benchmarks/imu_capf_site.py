"""The compare-all evidence on the raw-IMU chain: the grid site (a Gaussian
fitted to the likelihood × the chain's Gaussian prediction, ``graph.capf_site:
grid``) against the filter site (``graph.capf_site: filter``, the default),
whose ``pf:capf`` filter beside the chain moves by the displacement the IMU
predicts for each key, spread by the odometry's covariance plus the chain's
velocity covariance × dt², and whose site is taken against the IMU's
prediction; the filter following the chain, a fix relocaliser (the same
evidence's mean-shift fix under the graph's kernel) decides when the pair
is lost and re-anchors both, with no jump bound. ``isam2:capf`` (the
velocity graph's filter site) and ``imu:fix`` for reference.

Development (city seed 0, default city, 5 runs; error m complete / test,
NEES ≤ 5.99 share): the grid site 6.76 / 51.23 (0.64 / 0.27); the filter
site moved by the IMU, spread by the odometry's covariance alone, 4.30 /
48.76 (0.97 / 0.72), one test run lost from step 45 (a 30° start heading
from the first increment, kept by chain and filter together); with the
velocity spread 4.24 / 48.22 (0.97 / 0.74); with the relocaliser but the
re-anchor bound (50 m) that run still lost (677 jumps of 76–130 m refused:
the chain had agreed with its first 35 fixes); unbounded for a site 4.24 / 7.49 (0.97 /
0.92), ±3σ worse axis 0.99 / 0.96. A restart 10 steps in with the latest
increments' heading (no relocaliser) 3.96 / 54.83: it mended that run and
lost another (not kept).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_capf_site.py \\
        --regime default --seeds 7 --nees
"""

from __future__ import annotations

from _regimes import error_table, grid_site_method, imu_method, study_parser

from cvgraph.harness import methods


def main() -> None:
    ap = study_parser(__doc__, "7", "default")
    ap.add_argument("--nees", action="store_true", help="also NEES and ±3σ shares")
    ap.add_argument(
        "--unbounded-after",
        default="",
        help="comma list of imu.site_unbounded_after values (None: never) to "
        "add as imu:capf-afterN columns",
    )
    args = ap.parse_args()
    methods.register("imu:capf-grid", grid_site_method("imu"), timed=True)
    names = ["imu:capf", "imu:capf-grid", "isam2:capf", "imu:fix"]
    for v in filter(None, args.unbounded_after.split(",")):
        after = None if v == "None" else int(v)
        name = f"imu:capf-after{v}"
        methods.register(
            name, imu_method("capf", site_unbounded_after=after), timed=True
        )
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=args.nees, ms=True)


if __name__ == "__main__":
    main()
