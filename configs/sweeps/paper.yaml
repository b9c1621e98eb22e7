# The paper's study (Dixit, Verma & Tokekar) on synthcity: each altitude, FOV and
# pitch trains its own network, as the paper does; every cell runs 5 times with
# common random numbers. Reference: 50 m, -50°, FOV 120°, 200 particles.
name: paper
runs: 5
splits: [complete, test]
threads: 1                 # per worker: two workers share the two cores
base: {}
grids:
  # Altitude: retrieval and localisation against altitude (FOV 120°, -50°).
  - dataset.altitude: [30, 50, 70, 90, 110]
    method: [dr, capf, fg-isam2]
  # Ground FOV (50 m, -50°).
  - dataset.fov: [90, 120, 150]
    method: [dr, capf, fg-isam2]
  # Aerial pitch (50 m, FOV 120°): look-ahead against top-down.
  - dataset.pitch: [-50, -90]
    method: [ppf, capf, fg-isam2, fg-smoother]
  # Fusion method at the reference setting; PPF's k.
  - method: [ppf]
    ppf.k: [5, 10, 20, 40]
  - method: [dr, ppf, capf, fg-isam2, fg-fixed-lag, fg-smoother]
  # Particle count.
  - method: [capf, ppf]
    filter.n_particles: [100, 200, 1000]
  # Odometry noise and the unknown start.
  - method: [capf, fg-isam2, fg-smoother]
    odometry.sigma: [1.0, 3.0]
    start.mode: [known, unknown]
