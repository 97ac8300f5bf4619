# The study the 1974 report could not do (docs/sweep.md): how the rocket-axis error grows with the
# uncertainty of the photometer-derived lunar angles (the report's +-4 deg is sigma 2.3 deg), for the
# joint estimator and the report's (legacy) method, on simulated A09.209-1 flights.
#
# Sized to run in a few minutes on 2 cores: a 60 s fit window in the well-behaved middle of the flight
# and 16 trials per cell (5 cells x 16 trials, ~2 s per trial). For a publication-grade study raise
# `trials` (--trials 200) and the window, and run it as a Slurm job array (tools/sweep_slurm.sbatch).
name: lunar_uncertainty
experiment: ../sim/a09_209_1.yaml   # base experiment (relative to this file)
seed: 1973                          # study seed: every trial's seed derives from it
trials: 16                          # per cell (--trials overrides)
methods: [joint, legacy]
window_s: [130, 190]                # estimator fit window [s] after launch
out: sweeps/lunar_uncertainty       # default output folder (--out overrides)
experiment_overrides:
  span_s: [125, 195]                # [s]: simulate only around the window (saves ~80% of the time)
factors:
  # Extra Gaussian error of each photometer-derived lunar angle [deg], on top of the photometer
  # geometry's own; the stated sigma follows it (docs/simulation.md). (photometers.angle_sigma_deg
  # alone would change only the stated sigma, not the error.)
  - key: photometers.angle_error_sigma_deg
    levels: [0, 1, 2.3, 4, 8]
