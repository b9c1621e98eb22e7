# A tiny grid for CI: a small city, the tiny network, two altitudes, two methods.
name: smoke
runs: 2
splits: [complete, test]
threads: 1
base:
  synthcity.size_m: 420
  synthcity.drive_poses: 200
  synthcity.test_poses: 60
  synthcity.extra_poses: 60
  synthcity.extra_min_distance: 30
  synthcity.ground_height_px: 16
  synthcity.ground_width_px: 32
  synthcity.aerial_px: 24
  train.preset: tiny
  train.epochs: 2
  train.kmeans_init: false
  train.val_poses: 20
  filter.n_particles: 100
grids:
  - dataset.altitude: [50, 70]
    method: [capf, fg-isam2]
