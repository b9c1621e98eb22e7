# Finding 2's measured cause, tested: a higher aerial camera draws every
# street smaller in the same 64 x 64 pixels (50 m: 1.56 m per pixel looking
# down, 110 m: 3.44). The second grid flies at 110 m with 141 x 141 pixels,
# the 50 m camera's ground sampling: if recall and localisation come back to
# the 50 m cells, the sampling, not the height, is what changes them.
# For another seed: --set synthcity.seed=1 (or --name altitude-sampling-seed1).
# With --data-root on the data root of configs/sweeps/paper-findings.yaml the
# 64-pixel networks are reused; the 141-pixel ones train 2.9 x longer a batch.
name: altitude-sampling-seed0
runs: 5
splits: [complete, test]
threads: 1
base: {synthcity.seed: 0}
grids:
  - dataset.altitude: [50, 110]
    method: [dr, capf, fg-isam2]
  - dataset.altitude: 110         # held (a single value), not an axis
    synthcity.aerial_px: [141]     # the study: "synthcity.aerial_px"
    method: [dr, capf, fg-isam2]
