# Simulated MIDAS gyro flight GYRO-SIM-1 (report section 1; schema: docs/simulation.md). The flight
# (vehicle, site, epoch, MIDAS platform, side probe) is configs/gyro_flight.yaml; this file sets
# the truth motion and the errors. The bundle holds gyro.csv (t,roll_count,pitch_count,yaw_count)
# besides the magnetometer and lunar sensor files that every flight config requires.
#
# Provenance: every value here is ASSUMED (a plausible spinning sounding rocket with a MIDAS
# platform); the report gives no gyro flight's motion.
flight: ../gyro_flight.yaml
seed: 1
span_s: [120, 180]           # [s] after launch: a 60 s piece near apogee (fast tests)
trajectory_step_s: 0.5        # trajectory.csv step [s]

attitude:
  model: rigid_body
  inertia:
    axial_kgm2: 1.5           # I_a [kg m^2]; I_t from the periods
  initial:
    reference_time_s: 200     # [s]: near apogee (215 s)
    momentum_el_deg: 76       # angular momentum direction, NEU elevation [deg]
    momentum_az_deg: 20       # [deg] from north
    half_cone_deg: 6          # [deg]
    spin_period_s: 0.5        # [s]: 2 Hz spin (720 deg/s of roll: 7.2 deg = 20.5 counts per gyro sample)
    precession_period_s: 14   # [s]
    precession_phase_deg: 30  # [deg]
    spin_phase_deg: 0         # [deg]
  aero_torque:
    restoring_Nm_per_Pa_per_rad: 0.2   # [N m / (Pa rad)] as configs/sim/a09_209_1.yaml
    atmosphere: exponential
  integrator: {method: dp45, tolerance: 1.0e-12, grid_step_s: 0.002}

magnetometer:                 # as the A09.209-1 preset, simpler: no induced/permanent field or drift
  motor: {enabled: true}      # section 2.4 line, amplitudes from the flight config
  noise_sigma_v: 0.002        # [V]
  telemetry_bits: 10
  vendor_curve: flight

lunar_sensor:
  timing_sigma_s: 0.0005      # [s]
  saturation: never

photometers: {enabled: false} # the flight has none

gyro:                         # MIDAS: encoder counts (1024 per turn) of the drifting platform
  angle_noise_sigma_deg: 0.05 # pickoff / servo jitter on each gimbal angle before the encoder [deg]
  drift_deg_s: [0.02, -0.015, 0.02]   # roll, pitch, yaw platform drift [deg/s] (72, -54, 72 deg/h: a poor platform)
  drift_t_ref_s: 0            # [s]: uncaged (zero drift) at launch
  faults:
    spikes: {fraction: 0.0005, amplitude_counts: 200}   # rare telemetry bit errors [counts]
    dropouts: {fraction: 0.001, mean_length_samples: 5}

truth: {rate_hz: 100, include_readout_times: true}
