# Ute-Tomahawk A09.209-1, fired 16 April 1973 at White Sands Missile Range (AFCRL-TR-75-0087,
# the 1974 Boston College report in shared/reference/). Schema: docs/formats.md.
#
# Provenance of every value: "report" = stated in the report (section / figure given),
# "ASSUMED" = not in the report, chosen to be plausible. Data files are relative to this file's
# folder; they may be absent here (this file describes the flight; a bundle made from it, e.g. by
# simulation, holds the data). Degrees in this file, radians inside the code.

name: A09.209-1
description: "Ute-Tomahawk A09.209-1, White Sands, 16 April 1973 (AFCRL-TR-75-0087)"

# ASSUMED: the report gives Figure 29's readout times (11:10:18 GMT onwards, on descent) but not
# the launch time. 11:04:40 UTC puts the first Figure 29 readout at 338.02 s after launch, on
# descent before the 376 s end of the well-behaved portion (section 2.5.1).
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
  photometers:                                     # names = photometer.csv columns
    p2750: {lambda_deg: 85, mu_deg: 0}   # 2750 A photometer, 5 deg toward the nose (section 2.2, Figure 1)
    p2600: {lambda_deg: 80, mu_deg: 0}   # 2600 A photometer, 10 deg toward the nose (section 2.2, Figure 1)
  motor: {lambda_deg: 30, mu_deg: 90}   # Siemens brushless DC motor (section 2.4, Figure 1)
  probes: {}                            # angle-of-attack outputs: none configured yet

magnetometer:               # Schonstedt RAM-5C triaxial flux-gate (sections 2.3-2.5)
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

lunar_sensor:               # Bayshore LS-11-DR-2 (section 2.1)
  file: lunar_sensor.csv
  angle_range_deg: [-26, 70]   # readable angles from the centre line, + toward the nose [deg] (section 2.1)
  resolution_deg: 2            # [deg] (section 2.1)
  accuracy_deg: 1              # +- [deg] (section 2.1)
  reference_readouts:          # Figure 29, "A09.209-1 lunar angular readouts" (GMT, report notation)
    - {gmt: "11 hrs. 10 min. 18.02 sec.", angle_deg: 10}
    - {gmt: "11 hrs. 10 min. 18.2 sec", angle_deg: 5}    # (sic, no final dot in Figure 29)
    - {gmt: "11 hrs. 10 min. 18.575 sec.", angle_deg: 0}
    - {gmt: "11 hrs. 10 min. 24.445 sec.", angle_deg: 5}
    - {gmt: "11 hrs. 10 min. 24.625 sec.", angle_deg: 10}
    - {gmt: "11 hrs. 10 min. 26.575 sec.", angle_deg: 10}
    - {gmt: "11 hrs. 10 min. 27.05 sec.", angle_deg: 5}
    - {gmt: "11 hrs. 10 min. 27.35 sec.", angle_deg: 0}
  reference_accuracy_deg: 4    # +- [deg]: "all within +-4 deg of the true angular value" (Figure 29)

photometers:                # optional file
  file: photometer.csv
  window_s: [51, 376]       # usable [s] after launch (the well-behaved portion, section 2.5.1)

lunar_angles:               # optional file: angles derived from photometers (section 3.5's set L)
  file: lunar_angles.csv

segments:
  window_s: [51, 376]                # [s] after launch: 40 km on ascent to 40 km on descent (section 2.5.1, 4.1)
  # [s]: 62.8 and 90.2 from section 4.1 (ascent precession intervals); 330 (start of descent) ASSUMED
  boundaries_s: [62.8, 90.2, 330.0]
  bias_windows_s: [[65, 185], [185, 305], [305, 425]]   # [s] (section 2.5.1)
