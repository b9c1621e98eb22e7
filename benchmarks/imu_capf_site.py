"""The compare-all evidence on the raw-IMU chain: the grid site (a Gaussian
fitted to the likelihood × the chain's Gaussian prediction, ``graph.capf_site:
grid``) against the filter site (``graph.capf_site: filter``, the default),
whose ``pf:capf`` filter beside the chain moves by the velocity odometry
and whose site is its own update over its own prediction (since stop 35;
in stop 34 it moved by the displacement the IMU predicts for each key,
spread by the odometry's covariance plus the chain's velocity covariance
× dt², its site taken against the IMU's prediction — the figures below
are that design's); the filter following the chain, a fix relocaliser (the same
evidence's mean-shift fix under the graph's kernel) decides when the pair
is lost and re-anchors both, under the fix chains' jump bound
(``imu.reanchor_max_m``, 50 m).
``isam2:capf`` (the velocity graph's filter site) and ``imu:fix`` for
reference.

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

The site's bound, development seed 7 (known start, 5 runs, complete / test,
NEES share): first as "unbounded once found lost N steps in a row", on the
repetitive city N = 0 / 25 / 50 / 100 / never 3.11 / 13.01 (1.00 / 0.84),
3.09 / 13.62, 3.21 / 28.13, 3.17 / 134.12, 3.14 / 43.62; then as a bound of
its own (``--site-bounds``), repetitive 100 / 200 / 400 m 3.13 / 36.60
(1.00 / 0.67), 3.17 / 8.37 (1.00 / 0.92), 3.16 / 12.01 (1.00 / 0.87), and
the default city 100 / 200 / 400 / none 3.36 / 8.54, 3.31 / 8.80, 3.46 /
8.18, 3.40 / 8.27 (NEES 0.93–0.94 on the test drive): 200 m it was, as
``imu.site_reanchor_max_m``. With the filter on the velocity odometry (stop
35) the bound decided nothing on seed 7, and on report seeds 0–2 of both
cities (stop 36, ``--bounds 50``) the fix chains' 50 m gave every drive
within 0.3 m of 200 m's and the same NEES and ±3σ shares, so the site
chain's own bound went.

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
        "--bounds",
        default="",
        help="comma list of imu.reanchor_max_m values (None: unbounded) "
        "to add as imu:capf-boundN columns",
    )
    args = ap.parse_args()
    methods.register("imu:capf-grid", grid_site_method("imu"), timed=True)
    names = ["imu:capf", "imu:capf-grid", "isam2:capf", "imu:fix"]
    for v in filter(None, args.bounds.split(",")):
        bound = None if v == "None" else float(v)
        name = f"imu:capf-bound{v}"
        methods.register(name, imu_method("capf", reanchor_max_m=bound), timed=True)
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=args.nees, ms=True)


if __name__ == "__main__":
    main()
