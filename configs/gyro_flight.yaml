# A simulated MIDAS gyro flight (report section 1): spinaxis's gyro-platform test flight. NOT a
# real flight: the vehicle, site and epoch are those of configs/a09_209_1.yaml (A09.209-1, White
# Sands, 16 April 1973; AFCRL-TR-75-0087 in shared/reference/), with a MIDAS platform (section 1.1)
# and a side probe added. Simulate it with configs/sim/gyro_flight.yaml. Schema: docs/formats.md.
#
# Provenance of every value: "report" = stated in the report (section / figure given),
# "ASSUMED" = not in the report, chosen to be plausible; the A09.209-1 values keep their
# provenance from configs/a09_209_1.yaml. Degrees in this file, radians inside the code.

name: GYRO-SIM-1
description: "Simulated MIDAS gyro flight on A09.209-1's vehicle, site and epoch (spinaxis test flight)"

# ASSUMED: A09.209-1's assumed launch time (configs/a09_209_1.yaml explains it).
launch_epoch_utc: "1973-04-16T11:04:40Z"    # ISO 8601 UTC, t = 0 [s]
dut1_s: 0.0                                  # UT1 - UTC [s] (ASSUMED; |DUT1| < 0.9 s by definition)

site:                       # launcher, geodetic WGS84 (ASSUMED: White Sands Missile Range, NM)
  latitude_deg: 32.38       # [deg], + north
  longitude_deg: -106.48    # [deg], + east
  altitude_m: 1200.0        # above the WGS84 ellipsoid [m]

trajectory:                 # no trajectory.csv for this flight: a drag-free ballistic model
  source: ballistic
  launch_elevation_deg: 84.0      # launcher elevation [deg] (ASSUMED)
  launch_azimuth_deg: 0.0         # launcher azimuth [deg] from north, + east (ASSUMED)
  # Speed at burnout [m/s] and apogee above the launcher [m] (both ASSUMED), chosen so that the
  # drag-free model crosses 40 km at 51.9 s on ascent and 378.4 s on descent, close to the
  # 51 s and 376 s that bound the well-behaved portion (section 2.5.1, 4.1). The model then has
  # a 51.8 s boost, apogee at 215 s and impact at 402.5 s (1900 m/s cannot reach only 165 km:
  # even an instantaneous boost at 1900 m/s coasts to 187 km).
  burnout_velocity_mps: 1550.0
  apogee_m: 165000.0
  end_time_s: 450.0               # last time needed [s]; the model stops earlier, at impact

instruments:   # mounting: lambda_deg from the rocket axis, mu_deg about it [deg]
               # (report section 1.3.1; values from Figure 1, whose "elevation" is lambda and
               # "azimuth" is mu)
  magnetometer_x: {lambda_deg: 0, mu_deg: 0}      # axial (Figure 1)
  magnetometer_y: {lambda_deg: 90, mu_deg: 225}   # Figure 1
  magnetometer_z: {lambda_deg: 90, mu_deg: 315}   # Figure 1
  lunar_sensor: {lambda_deg: 90, mu_deg: 0}       # Figure 1; defines body +y (mu = 0)
  motor: {lambda_deg: 30, mu_deg: 90}   # Siemens brushless DC motor (section 2.4, Figure 1)
  probes:                               # angle-of-attack outputs (section 1.3.1)
    side: {lambda_deg: 90, mu_deg: 45}  # a side probe, mu from the TDC (ASSUMED)

magnetometer:               # Schonstedt RAM-5C triaxial flux-gate (sections 2.3-2.5), as on A09.209-1 (a required section)
  file: magnetometer.csv
  sample_rate_hz: 333       # per channel [Hz] (report, section 2.5.1)
  telemetry_range_v: [0.0, 5.0]   # [V] (ASSUMED: 0-5 V telemetry channels)
  vendor_calibration:       # Figure 19, all 25 rows (nearly E = 2.40 + 0.004 H, section 2.3)
    field_mG: [-600, -550, -500, -450, -400, -350, -300, -250, -200, -150, -100, -50, 0,
               50, 100, 150, 200, 250, 300, 350, 400, 450, 500, 550, 600]             # [mG]
    volts: [0.02, 0.19, 0.38, 0.58, 0.79, 1.00, 1.21, 1.41, 1.61, 1.81, 2.01, 2.21, 2.40,
            2.60, 2.80, 3.00, 3.20, 3.40, 3.61, 3.81, 4.02, 4.23, 4.43, 4.62, 4.80]   # [V]
  motor_interference:       # section 2.4: motor at about 3000 RPM = 50 Hz
    frequency_hz: 50.0      # [Hz]
    amplitude_mG: [26.88, 35.28, 72.0]   # peak on x, y, z [mG] (0.112, 0.147, 0.3 V; section 2.4)

lunar_sensor:               # Bayshore LS-11-DR-2 (section 2.1), as on A09.209-1 (a required section)
  file: lunar_sensor.csv
  angle_range_deg: [-26, 70]   # readable angles from the centre line, + toward the nose [deg] (section 2.1)
  resolution_deg: 2            # [deg] (section 2.1)
  accuracy_deg: 1              # +- [deg] (section 2.1)

gyro:                       # MIDAS optical encoders (section 1.1), file gyro.csv: t,roll_count,pitch_count,yaw_count
  file: gyro.csv
  platform: midas
  sample_rate_hz: 100       # per channel [Hz] (ASSUMED)
  reference:                # launch elevation/azimuth: from trajectory (84, 0 deg) when absent
    notch_angle_deg: 180    # gyro yaw axis +Z: in the vertical plane, down (section 1.1: "normally set in the vertical plane")
    rail_angle_deg: 0       # launch rail = 0 deg roll (Figure 4), here "up" (ASSUMED)
    tdc_from_rail_deg: 0    # probe azimuth mu = 0 mark at the rail (ASSUMED)
  channels:                 # 1024 counts = 360 deg (section 1.1)
    roll: {sense: +1, initial_angle_deg: 0}    # angle at the first sample, selects the turn [deg]
    pitch: {sense: +1, initial_angle_deg: 0}
    yaw: {sense: +1, initial_angle_deg: 0}

segments:                            # (ASSUMED: the simulated span of configs/sim/gyro_flight.yaml)
  window_s: [60, 360]                # [s] after launch
  boundaries_s: [210.0]              # [s]: apogee near 215 s
  bias_windows_s: [[60, 210], [210, 360]]   # magnetometer bias intervals [s]
