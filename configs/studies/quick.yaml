# A tiny study for tests and smoke runs (docs/sweep.md): 2 cells x 1 trial x joint + legacy on a 10 s
# window of the simulated A09.209-1 flight. Not a result: see lunar_uncertainty.yaml for that.
name: quick
experiment: ../sim/a09_209_1.yaml   # base experiment (relative to this file)
seed: 7                             # study seed: trial seeds derive from it
trials: 1                           # per cell (--trials overrides)
methods: [joint, legacy]
window_s: [150, 160]                # estimator fit window [s] after launch
experiment_overrides:               # fixed edits of the experiment, every cell
  span_s: [145, 165]                # [s]: simulate only around the window
factors:
  - key: photometers.angle_sigma_deg   # [deg] 1-sigma of the photometer-derived lunar angles
    levels: [1, 4]
