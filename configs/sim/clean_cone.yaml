# Noiseless torque-free cone for exact tests (schema: docs/simulation.md). A09.209-1's flight
# description (site, epoch, trajectory, mountings) with every error source switched off: closed-form
# coning, no noise, no quantisation, no motor line, no induced/permanent field or drift, a linear
# vendor curve (E = 2.40 + 0.004 H), lunar angles whenever readable, noise-free photometers.
flight: ../a09_209_1.yaml
seed: 1
span_s: [100, 130]            # [s] after launch
attitude:
  model: coning
  inertia: {axial_kgm2: 1.0}  # [kg m^2]; I_t follows from the periods
  initial:
    reference_time_s: 115     # [s]
    momentum_el_deg: 60       # angular momentum direction, NEU elevation [deg]
    momentum_az_deg: 240      # [deg] from north
    half_cone_deg: 12         # [deg]
    spin_period_s: 0.175      # [s]
    precession_period_s: 20   # [s]
    precession_phase_deg: 0   # [deg]
    spin_phase_deg: 0         # [deg]
magnetometer:
  motor: {enabled: false}
  noise_sigma_v: 0            # [V]
  telemetry_bits: 0           # no quantisation
  jitter_sigma_s: 0           # [s]
  vendor_curve: linear
lunar_sensor:
  timing_sigma_s: 0           # [s]
  saturation: never
photometers:
  rate_hz: 1000               # [Hz]
  noise_sigma: 0              # [a.u.]
truth: {rate_hz: 100, include_readout_times: true}
