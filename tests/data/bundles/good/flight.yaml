# Small good bundle for tests/estimator/bundle_test.cc and bundle_check_test.cc (not a real flight).
name: TEST.001
launch_epoch_utc: "1973-04-16T11:04:40Z"   # ISO 8601 UTC
dut1_s: 0.0                                 # [s]
site: {latitude_deg: 32.38, longitude_deg: -106.48, altitude_m: 1200.0}
trajectory:
  source: ballistic
  launch_elevation_deg: 84.0
  launch_azimuth_deg: 0.0
  burnout_velocity_mps: 1900.0
  apogee_m: 165000.0
  end_time_s: 450.0
instruments:
  magnetometer_x: {lambda_deg: 0, mu_deg: 0}
  magnetometer_y: {lambda_deg: 90, mu_deg: 225}
  magnetometer_z: {lambda_deg: 90, mu_deg: 315}
  lunar_sensor: {lambda_deg: 90, mu_deg: 0}
  photometers: {p2750: {lambda_deg: 85, mu_deg: 0}, p2600: {lambda_deg: 80, mu_deg: 0}}
magnetometer:
  file: magnetometer.csv
  sample_rate_hz: 333                 # [Hz]
  telemetry_range_v: [0.0, 5.0]       # [V]
  vendor_calibration:
    field_mG: [-600, 0, 600]          # [mG]
    volts: [0.02, 2.40, 4.80]         # [V]
lunar_sensor:
  file: lunar_sensor.csv
  angle_range_deg: [-26, 70]
  resolution_deg: 2
  accuracy_deg: 1
photometers: {file: photometer.csv}
lunar_angles: {file: lunar_angles.csv}
segments:
  window_s: [100.0, 100.17]
