"""The IMU chain's mixtures chosen again: each variant ``n`` is ``imu:mh``
with ``imu.redecide_steps: n`` (the mixtures of the last n keys assigned
again at their keys' estimates after each update, their factors swapped
where the choice changed), against ``imu:fix`` and ``imu:mh`` (committed at
the prediction).

    CVGRAPH_DATA=… PYTHONPATH=.:benchmarks python benchmarks/imu_redecide.py \\
        --regime hard --seeds 7,8,9 --variants 1,5,15,50 --nees

Measured (stop 40; repetitive development seed 7, 5 runs; mean error m,
complete / test): imu:fix 2.08 / 2.92, imu:mh 1.83 / 2.51, N = 5 and N = 50
1.83 / 2.51 each; seeds 8 / 9 imu:mh 1.67 / 2.70, 1.89 / 3.38, N = 50 1.67 /
2.68, 1.89 / 3.40. On repetitive seed 1 (one run, N = 50) 5 of 3411 steps'
choices changed: the choice at the IMU's prediction is nearly always the one
at the estimate. At N = 50 a step costs about 1.5 ms more (idle machine, one
run each: median 1.52 → 3.05 ms on seed 7's complete drive, 1.08 → 2.57 on
repetitive seed 1's).
"""

from __future__ import annotations

from _regimes import imu_method, variant_study

if __name__ == "__main__":
    variant_study(
        __doc__,
        "imu:mh-again",
        lambda v: imu_method("mh", redecide_steps=int(v)),
        "1,5,15,50",
        ["imu:fix", "imu:mh"],
    )
