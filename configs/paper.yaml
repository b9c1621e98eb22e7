# The paper's defaults (Dixit, Verma & Tokekar, "Evaluation of Cross-View Matching to Improve Ground Vehicle Localization with Aerial Perception"; docs/design.md lists where each number comes from).
# These equal cvgraph.config.Config's defaults; a test checks both.
seed: 0
runs: 5                    # filter runs averaged per setting

dataset:                   # the reference variant
  altitude: 50.0           # m: 30, 50, 70, 90 or 110
  pitch: -50.0             # deg: -50 look-ahead or -90 top-down
  fov: 120                 # deg ground FOV: 90, 120, 150, or 360 (panorama)

filter:
  n_particles: 200
  resampler: sus           # stochastic universal sampling
  resample_below_ess: null # null: resample every step

start:
  mode: known
  sigma: 4.0               # m, particles around the known start
  unknown_k: 20            # unknown start: top-20 of the first query ...
  unknown_sigma: 9.0       # ... largest mean-shift cluster, σ = 9 m

odometry:
  sigma: 1.0               # m per step on each axis, added to true velocity

ppf:
  k: 20
  sigma_o: [3.0, 3.0]      # the paper's Σo = diag(3, 3) ...
  sigma_o_is: variance     # ... read as variances (m²); 'std' reads them as σ
  bandwidth: 20.0          # m, mean-shift window: not given by the paper
  min_support: 1           # beyond the paper: reject smaller largest clusters
  gate: null               # beyond the paper: Mahalanobis gate on the fix

capf:
  max_reach: null          # m; null: the nearest aerial image, however far
