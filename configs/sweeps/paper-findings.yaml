# The findings part of configs/sweeps/paper.yaml (the reference methods,
# altitude, FOV, pitch) at today's training defaults (12 epochs), city seed 0.
# For another seed: --set synthcity.seed=1 (a table of its own name, or
# --name paper-findings-seed1); stops 37-38 ran it with base
# {synthcity.seed: 2, train.epochs: 9} as paper-seed2-findings.
# With `--data-root` a data root that already holds the networks (one
# training thread, as a sweep trains), they are reused, not trained again.
name: paper-findings-seed0
runs: 5
splits: [complete, test]
threads: 1
base: {synthcity.seed: 0}
grids:
  - dataset.altitude: [30, 50, 70, 90, 110]
    method: [dr, capf, fg-isam2]
  - dataset.fov: [90, 120, 150]
    method: [dr, capf, fg-isam2]
  - dataset.pitch: [-50, -90]
    method: [ppf, capf, fg-isam2, fg-smoother]
  - method: [dr, ppf, capf, fg-isam2, fg-fixed-lag, fg-smoother]
