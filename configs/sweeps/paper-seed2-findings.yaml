# The findings part of configs/sweeps/paper.yaml (the reference methods,
# altitude, FOV, pitch) on city seed 2, 9 epochs: what stop 38 ran (README,
# "Seed 2 on generator 4"). For another seed, change base.synthcity.seed and name.
name: paper-seed2-findings
runs: 5
splits: [complete, test]
threads: 1
base: {synthcity.seed: 2, train.epochs: 9}
grids:
  - dataset.altitude: [30, 50, 70, 90, 110]
    method: [dr, capf, fg-isam2]
  - dataset.fov: [90, 120, 150]
    method: [dr, capf, fg-isam2]
  - dataset.pitch: [-50, -90]
    method: [ppf, capf, fg-isam2, fg-smoother]
  - method: [dr, ppf, capf, fg-isam2, fg-fixed-lag, fg-smoother]
