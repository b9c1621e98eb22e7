"""The raw-IMU graph with and without a ground vehicle's constraints: the
start level (``imu.level_sigma``), the non-holonomic constraint
(``imu.nhc_sigma``), a drive on a plane (``imu.plane_sigma``). Each variant is
``imu:fix`` (or ``--model mh``) with ``name=level/nhc/plane`` (``-`` for off),
or with any ``imu`` fields as ``name=field:value;field:value`` (``-`` for
None; ``name=`` alone for the defaults), beside ``isam2:fix``; one
``compare`` per seed, ``isam2:fix`` first (it pays for the evidence's
memoised fixes), so the milliseconds per step are comparable within a seed.

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_vehicle.py \\
        --regime hard --seeds 7 --variants plain=-/-/-,vehicle=0.02/0.1/-
    … --variants "whole=window_steps:-,w50=window_steps:50"
"""

from __future__ import annotations

from _regimes import error_table, imu_method, study_parser

from cvgraph.config import parse_override
from cvgraph.harness import methods

FIELDS = ("level_sigma", "nhc_sigma", "plane_sigma")


def main() -> None:
    ap = study_parser(__doc__, "7", "hard")
    ap.add_argument("--variants", default="plain=-/-/-,vehicle=0.02/0.1/-")
    ap.add_argument("--model", default="fix", help="fix, mh, or both: fix,mh")
    ap.add_argument("--runs", type=int, default=None, help="default: the config's")
    args = ap.parse_args()
    names = ["isam2:fix"]
    for model in args.model.split(","):
        for spec in args.variants.split(","):
            label, values = spec.split("=")
            name = f"imu:{model}-{label}"
            methods.register(name, imu_method(model, **_fields(values)), timed=True)
            names.append(name)
    error_table(names, args.regime, args.seeds, nees=True, runs=args.runs, ms=True)


def _fields(values: str) -> dict:
    """A variant's ``imu`` fields: ``level/nhc/plane`` or ``field:value;…``."""
    if ":" not in values and values:
        sigmas = [None if v == "-" else float(v) for v in values.split("/")]
        return dict(zip(FIELDS, sigmas, strict=True))
    fields = {}
    for pair in filter(None, values.split(";")):
        key, value = pair.split(":")
        parsed = parse_override(f"{key}={value}")[key]  # as --set reads it
        fields[key] = None if value == "-" else parsed
    return fields


if __name__ == "__main__":
    main()
