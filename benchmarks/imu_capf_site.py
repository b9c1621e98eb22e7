"""The compare-all evidence on the raw-IMU chain: the grid site (a Gaussian
fitted to the likelihood × the chain's Gaussian prediction, ``graph.capf_site:
grid``) against the filter site (``graph.capf_site: filter``, the default),
whose ``pf:capf`` filter beside the chain moves by the displacement the IMU
predicts for each key, spread by the odometry's covariance plus the chain's
velocity covariance × dt², and whose site is taken against the IMU's
prediction; ``isam2:capf`` (the velocity graph's filter site) and
``imu:fix`` for reference.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_capf_site.py \\
        --regime default --seeds 7 --nees
"""

from __future__ import annotations

from _regimes import error_table, grid_site_method, study_parser

from cvgraph.harness import methods


def main() -> None:
    ap = study_parser(__doc__, "7", "default")
    ap.add_argument("--nees", action="store_true", help="also NEES and ±3σ shares")
    args = ap.parse_args()
    methods.register("imu:capf-grid", grid_site_method("imu"), timed=True)
    names = ["imu:capf", "imu:capf-grid", "isam2:capf", "imu:fix"]
    error_table(names, args.regime, args.seeds, nees=args.nees, ms=True)


if __name__ == "__main__":
    main()
