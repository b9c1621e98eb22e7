# The rest of finding 2's cause: configs/sweeps/altitude-sampling.yaml at
# pitch -90 (top-down). At -50 the 110 m camera at 141 px has the 50 m
# camera's ground sampling but looks at a patch 92 m ahead instead of 42 m,
# with more context around it. Looking straight down both centres lie above
# the vehicle, so what still differs is the context (a footprint 2.2 x as
# wide) and the pooled map (8 x 8 against 4 x 4). If 110 m at 141 px comes
# back to 50 m here (the notebook's rule), the look-ahead is what remained
# at -50; if not, the wider view is. The third grid flies at 110 m with the
# 50 m camera's footprint instead (FOV 48.888 deg: 100 m across, 64 px, the
# same sampling): only the height itself, the perspective, still differs.
# The 50 m cells share their networks with the pitch cells of
# configs/sweeps/paper-findings.yaml (--data-root on that data root).
# For another seed: --set synthcity.seed=1 (or --name altitude-sampling-topdown-seed1).
name: altitude-sampling-topdown-seed0
runs: 5
splits: [complete, test]
threads: 1
base: {synthcity.seed: 0, dataset.pitch: -90}
grids:
  - dataset.altitude: [50]        # a list: the altitude study (one cell)
    method: [dr, capf, fg-isam2]
  - dataset.altitude: 110         # held (a single value), not an axis
    synthcity.aerial_px: [141]     # the study: "synthcity.aerial_px"
    method: [dr, capf, fg-isam2]
  - dataset.altitude: 110
    synthcity.aerial_fov: [48.888] # the study: "synthcity.aerial_fov"
    method: [dr, capf, fg-isam2]
