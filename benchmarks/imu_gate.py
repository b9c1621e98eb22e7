"""The raw-IMU graph's lost lock: what its fixes' kernel judges a fix by.
``imu:fix`` judges by the fix's covariance (as the velocity graph does);
``imu:fix-by-innovation`` by the fix's plus the prediction's (``imu.kernel_by:
innovation``), so that a chain that has drifted takes fixes again; with
``--reanchor N`` also each of them re-anchored after N fixes that agree
beyond the gate (``imu.reanchor_steps``).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_gate.py \\
        --regime hard --seeds 1 --nees
"""

from __future__ import annotations

from _regimes import error_table, imu_method, study_parser

from cvgraph.harness import methods


def main() -> None:
    ap = study_parser(__doc__, "1", "hard")
    ap.add_argument("--reanchor", type=int, default=None)
    ap.add_argument("--kernels", default="fix,innovation", help="imu.kernel_by values")
    ap.add_argument("--nees", action="store_true", help="also NEES and ±3σ shares")
    args = ap.parse_args()
    names = ["isam2:fix"]
    for kernel_by in args.kernels.split(","):
        name = f"imu:fix-by-{kernel_by}"
        methods.register(
            name, imu_method(kernel_by=kernel_by, reanchor_steps=None), timed=True
        )
        names.append(name)
        if args.reanchor:
            name += f"-reanchor{args.reanchor}"
            methods.register(
                name,
                imu_method(kernel_by=kernel_by, reanchor_steps=args.reanchor),
                timed=True,
            )
            names.append(name)
    error_table(names, args.regime, args.seeds, nees=args.nees)


if __name__ == "__main__":
    main()
