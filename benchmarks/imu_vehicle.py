"""The raw-IMU graph with and without a ground vehicle's constraints: the
start level (``imu.level_sigma``), the non-holonomic constraint
(``imu.nhc_sigma``), a drive on a plane (``imu.plane_sigma``). Each variant is
``imu:fix`` (or ``--model mh``) with ``name=level/nhc/plane`` (``-`` for off),
beside ``isam2:fix``; one ``compare`` per seed, ``isam2:fix`` first (it pays
for the evidence's memoised fixes), so the milliseconds per step are
comparable within a seed (the median over the complete drive's steps).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_vehicle.py \\
        --regime hard --seeds 7 --variants plain=-/-/-,vehicle=0.02/0.1/-
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

from _regimes import regime_config, study_parser

from cvgraph.harness import methods
from cvgraph.harness.compare import run_comparison


def _value(text: str) -> float | None:
    return None if text == "-" else float(text)


def vehicle_variant(model: str, level, nhc, plane):
    def build(cfg, amap, rng, step_s):
        imu = replace(cfg.imu, level_sigma=level, nhc_sigma=nhc, plane_sigma=plane)
        return methods.build(f"imu:{model}", replace(cfg, imu=imu), amap, rng, step_s)

    return build


def main() -> None:
    ap = study_parser(__doc__, "7", "hard")
    ap.add_argument("--variants", default="plain=-/-/-,vehicle=0.02/0.1/-")
    ap.add_argument("--model", default="fix", help="fix or mh")
    ap.add_argument("--runs", type=int, default=None, help="default: the config's")
    args = ap.parse_args()
    names = ["isam2:fix"]
    for spec in args.variants.split(","):
        label, values = spec.split("=")
        name = f"imu:{args.model}-{label}"
        methods.register(
            name, vehicle_variant(args.model, *map(_value, values.split("/"))), True
        )
        names.append(name)
    print(
        "| seed | variant | mean error m, complete / test | NEES ≤ 5.99, test "
        "| ±3σ worse axis, test | ms/step, complete |"
    )
    print("|---:|---|---:|---:|---:|---:|")
    for s in args.seeds.split(","):
        cfg = regime_config(args.regime, int(s))
        runs = args.runs or cfg.runs
        out = Path(tempfile.mkdtemp(prefix="cvgraph-imu-vehicle-")) / "r"
        result = run_comparison(
            cfg, "synthcity", names, runs, "known", out, progress=False
        )
        by = {(r["method"], r["split"]): r for r in result["metrics"]}
        for name in names:
            c, t = by[(name, "complete")], by[(name, "test")]
            worse = min(t["within_3sigma_x"], t["within_3sigma_y"])
            print(
                f"| {s} | {name} | {c['mean_error']:.2f} / {t['mean_error']:.2f} "
                f"| {t['nees_within_95']:.2f} | {worse:.2f} | {c['step_ms']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
