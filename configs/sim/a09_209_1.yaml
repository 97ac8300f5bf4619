# Simulated A09.209-1 (Ute-Tomahawk, White Sands, 16 April 1973; AFCRL-TR-75-0087, the 1974
# Boston College report in shared/reference/). Schema: docs/simulation.md.
#
# Provenance: "report" = stated in the report (section / figure given); "ASSUMED" = not in the
# report, chosen to be plausible; "TUNED" = assumed, then tuned by running the simulator so that
# the report's observations are reproduced (docs/simulation.md, "The A09.209-1 preset", gives the
# check numbers).
flight: ../a09_209_1.yaml     # base flight description (site, epoch, trajectory, mountings)
seed: 1
# [s] after launch. 40 s: 40 km on ascent is crossed near 51 s (section 2.5.1); 400 s: the
# flight config's drag-free ballistic trajectory is back on the ground at 402.5 s, so the report's
# last bias window [305, 425) s cannot be covered (ASSUMED trajectory, see configs/a09_209_1.yaml).
span_s: [40, 400]
trajectory_step_s: 0.5        # trajectory.csv step [s]

attitude:
  model: rigid_body
  inertia:
    axial_kgm2: 1.5           # I_a [kg m^2] (ASSUMED: a 0.36 m Tomahawk payload); I_t from the periods
    transverse_asymmetry: 0.0 # I_yy = I_t (1 + e), I_zz = I_t (1 - e): axisymmetric (the mismatch flight has 0.008)
  initial:                    # closed-form state at the reference time (models/coning.h)
    reference_time_s: 342     # [s]: on descent, in the middle of Figure 29's readouts (ASSUMED)
    momentum_el_deg: 69.934   # angular momentum direction, NEU elevation [deg] (TUNED)
    momentum_az_deg: 105.93   # [deg] from north (TUNED)
    half_cone_deg: 26.215     # [deg] (TUNED)
    spin_period_s: 0.175      # [s] (report, section 2.5.1: "rotation rate ... ~.175 seconds")
    precession_period_s: 8.671  # [s] (TUNED; the report gives none)
    precession_phase_deg: 241.341  # [deg] (TUNED)
    spin_phase_deg: 0         # [deg] (ASSUMED: sets only the roll origin)
  aero_torque:                # restoring torque k q sin(angle of attack) (section 4: the
                              # precession axis drifts on ascent and descent, where q is large)
    restoring_Nm_per_Pa_per_rad: 0.2   # [N m / (Pa rad)] (ASSUMED: q S d C_m_alpha with S 0.1 m^2, d 0.36 m, C_m_alpha ~ 5/rad)
    atmosphere: exponential
  integrator: {method: dp45, tolerance: 1.0e-12, grid_step_s: 0.002}

magnetometer:                 # Schonstedt RAM-5C; mounting, 333/s and Figure 19 from the flight config
  # Eq. (2.5-1) induced fields b1..b9 [-] (ASSUMED: the report could not determine them, section 2.5)
  induced: [0.010, 0.004, -0.003, 0.002, -0.008, 0.005, -0.004, 0.003, 0.012]
  permanent_mG: [15.0, -22.0, 9.0]      # X/Y/Z_perm [mG] (ASSUMED)
  bias_drift:                 # B(t) = c0 + c1 (t - t_ref) + c2 (t - t_ref)^2 per axis (section 2.5.2's form; values ASSUMED)
    c0_mG: [0.0, 0.0, 0.0]
    c1_mG_per_s: [0.004, -0.006, 0.003]
    c2_mG_per_s2: [2.0e-5, 1.0e-5, -1.5e-5]
    t_ref_s: 200
  motor:                      # section 2.4: ~3000 RPM, 26.88/35.28/72 mG peak (amplitudes from the flight config)
    enabled: true
    phase_deg: [0, 40, 110]   # per axis [deg] (ASSUMED: the report gives none)
    wobble_amplitude_hz: 0.5  # slow speed variation [Hz] (ASSUMED: "approximately 3,000 RPM")
    wobble_period_s: 90       # [s] (ASSUMED)
  noise_sigma_v: 0.002        # white noise [V] = 0.5 mG (ASSUMED)
  telemetry_bits: 10          # (ASSUMED: 10-bit PCM over 0-5 V)
  jitter_sigma_s: 0.00002     # sample-time jitter [s] (ASSUMED)
  vendor_curve: flight        # Figure 19 table

lunar_sensor:                 # Bayshore LS-11-DR-2 (section 2.1): range, 2 deg resolution from the flight config
  timing_sigma_s: 0.0005      # readout-time error [s] (ASSUMED)
  mu_error_sigma_deg: 0.25    # per flight, the true mounting azimuth differs from the config's by this x N(0,1) [deg] (ASSUMED: no mounting is known exactly)
  clock_offset_sigma_s: 0.001 # per flight, a lunar clock offset of this x N(0,1) [s] (ASSUMED)
  saturation: schedule        # saturated nearly all flight (section 3); angles only around Figure 29's times
  schedule_s: [[337.9, 347.5]]   # [s] after launch (Figure 29: 338.02-347.35 s with the flight's launch epoch)
  angle_noise_sigma_deg: 0.5  # [deg] before the 2 deg quantisation (+-1 deg accuracy, section 2.1)

photometers:                  # 2750 A (5 deg) and 2600 A (10 deg toward the nose), section 2.2 / Figure 1
  enabled: true
  rate_hz: 1000               # [Hz] (ASSUMED)
  window_s: [51, 376]         # [s]: the photometers functioned 51-376 s (section 4)
  fwhm_deg: 5                 # [deg] (ASSUMED: "limited field of view", section 2.2)
  cutoff_deg: 10              # [deg] (ASSUMED)
  brightness: 1.0             # [a.u.]
  background: 0.1             # [a.u.]
  noise_sigma: 0.02           # [a.u.] (ASSUMED)
  peak_threshold: 0.5         # [a.u.]
  peak_min_separation_s: 1.0  # [s]: one lunar angle per pass of the Moon (section 3.5 reading)
  angle_sigma_deg: 2.3094     # [deg]: +-4 deg uniform (section 3.5)
  time_sigma_s: 0.288675      # [s]: +-0.5 s uniform (section 3.5)

faults:                       # all off: the report mentions none explicitly
  lunar_clock_offset_s: 0.0

truth: {rate_hz: 100, include_readout_times: true}
