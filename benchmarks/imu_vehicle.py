"""The raw-IMU graph with and without a ground vehicle's constraints: the
start level (``imu.level_sigma``), the non-holonomic constraint
(``imu.nhc_sigma``), a drive on a plane (``imu.plane_sigma``). Each variant is
``imu:fix`` (or ``--model mh``) with ``name=level/nhc/plane`` (``-`` for off),
beside ``isam2:fix``; one ``compare`` per seed, ``isam2:fix`` first (it pays
for the evidence's memoised fixes), so the milliseconds per step are
comparable within a seed.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_vehicle.py \\
        --regime hard --seeds 7 --variants plain=-/-/-,vehicle=0.02/0.1/-
"""

from __future__ import annotations

from _regimes import error_table, imu_method, study_parser

from cvgraph.harness import methods

FIELDS = ("level_sigma", "nhc_sigma", "plane_sigma")


def main() -> None:
    ap = study_parser(__doc__, "7", "hard")
    ap.add_argument("--variants", default="plain=-/-/-,vehicle=0.02/0.1/-")
    ap.add_argument("--model", default="fix", help="fix or mh")
    ap.add_argument("--runs", type=int, default=None, help="default: the config's")
    args = ap.parse_args()
    names = ["isam2:fix"]
    for spec in args.variants.split(","):
        label, values = spec.split("=")
        sigmas = [None if v == "-" else float(v) for v in values.split("/")]
        name = f"imu:{args.model}-{label}"
        fields = dict(zip(FIELDS, sigmas, strict=True))
        methods.register(name, imu_method(args.model, **fields), timed=True)
        names.append(name)
    error_table(names, args.regime, args.seeds, nees=True, runs=args.runs, ms=True)


if __name__ == "__main__":
    main()
