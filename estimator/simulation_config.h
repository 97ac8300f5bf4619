// \brief SimulationConfig: the experiment description of `spinaxis simulate` (configs/sim/*.yaml),
//        its strict loader and its writer. Schema, key by key with units: docs/simulation.md.
//
// Degrees in the file, radians in the struct (converted in the loader and the writer). Unknown
// keys, wrong types and out-of-range values are InputErrors naming the file, the line and the key
// path (estimator/yaml_util.h). Everything optional has the default documented at its member.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/flight_config.h"
#include "models/aero_torque.h"

namespace spinaxis {

/// Key `attitude`: the truth motion.
struct SimAttitudeConfig {
  enum class Model { kRigidBody, kConing };
  Model model = Model::kRigidBody;

  // inertia (key `inertia`)
  double axial_kgm2 = 1.0;                     ///< I_a about body x [kg m^2]
  std::optional<double> transverse_kgm2;       ///< I_t; absent: derived from precession_period_s
  double transverse_asymmetry = 0.0;           ///< e: I_yy = I_t (1 + e), I_zz = I_t (1 - e) [-]
  Eigen::Vector3d products_kgm2 = Eigen::Vector3d::Zero();  ///< I_xy, I_xz, I_yz [kg m^2]

  // closed-form motion at the reference time (key `initial`)
  double reference_time_s = 0.0;               ///< t_ref [s] after launch
  double momentum_el_rad = 0.0;                ///< elevation of L (NEU) [rad]
  double momentum_az_rad = 0.0;                ///< azimuth of L [rad]
  double half_cone_rad = 0.0;                  ///< alpha [rad]
  double spin_period_s = 0.175;                ///< 2 pi / omega_x (body axial rate) [s]
  std::optional<double> precession_period_s;   ///< 2 pi / w_p [s]; exactly one of this and I_t
  double precession_phase_rad = 0.0;           ///< phi0 at t_ref [rad] (models/coning.h)
  double spin_phase_rad = 0.0;                 ///< psi0 at t_ref [rad]

  std::optional<AeroTorqueParams> aero;        ///< key `aero_torque` (rigid_body only)
  std::vector<DespinEvent> despins;            ///< key `events.despin` (rigid_body, t > t_ref)
  std::vector<NutationKick> nutation_kicks;    ///< key `events.nutation_kick`

  // integrator (key `integrator`, rigid_body only)
  bool use_rk4 = false;                        ///< method: dp45 (default) or rk4
  double rk4_step_s = 1e-4;                    ///< RK4 step [s]
  double dp45_tol = 1e-14;                     ///< DP45 rel_tol = abs_tol [-]
  double grid_step_s = 0.002;                  ///< stored-state spacing for interpolation [s]
};

/// Key `magnetometer` (mountings, sample rate, telemetry range and vendor table: flight config).
struct SimMagnetometerConfig {
  Eigen::Matrix3d induced = Eigen::Matrix3d::Zero();        ///< b1..b9 row-wise [-]
  Eigen::Vector3d permanent_mG = Eigen::Vector3d::Zero();   ///< X/Y/Z_perm [mG]
  Eigen::Vector3d bias_c0_mG = Eigen::Vector3d::Zero();     ///< drift c0 [mG]
  Eigen::Vector3d bias_c1_mG_per_s = Eigen::Vector3d::Zero();   ///< drift c1 [mG/s]
  Eigen::Vector3d bias_c2_mG_per_s2 = Eigen::Vector3d::Zero();  ///< drift c2 [mG/s^2]
  double bias_t_ref_s = 0.0;                                ///< drift reference time [s]
  bool motor_enabled = true;                                ///< motor line on/off
  std::optional<double> motor_frequency_hz;                 ///< default: flight config (50 Hz)
  std::optional<Eigen::Vector3d> motor_amplitude_mG;        ///< default: flight config [mG]
  Eigen::Vector3d motor_phase_rad = Eigen::Vector3d::Zero();  ///< per axis [rad]
  double motor_frequency_rate_hz_per_s = 0.0;               ///< linear drift [Hz/s]
  double motor_wobble_amplitude_hz = 0.0;                   ///< [Hz]
  double motor_wobble_period_s = 60.0;                      ///< [s]
  double motor_wobble_phase_rad = 0.0;                      ///< [rad]
  double motor_t_ref_s = 0.0;                               ///< [s]
  double noise_sigma_V = 0.002;                             ///< white noise [V]
  int telemetry_bits = 10;                                  ///< 0 = no quantisation
  double jitter_sigma_s = 0.0;                              ///< sample-time jitter [s]
  bool linear_vendor_curve = false;  ///< true: E = 2.40 + 0.004 H on +-600 mG replaces the table
};

/// Key `lunar_sensor` (mounting, range and resolution: flight config).
struct SimLunarSensorConfig {
  double timing_sigma_s = 0.0;  ///< Gaussian error of the reported readout times [s]
  enum class Saturation { kAlways, kNever, kSchedule };
  Saturation saturation = Saturation::kNever;
  std::vector<TimeInterval> schedule;  ///< kSchedule: intervals when angles are output [s]
  double angle_noise_sigma_rad = 0.0;  ///< Gaussian error added before quantisation [rad]
  /// Per flight (seed): the true mounting azimuth mu is the flight config's + this x N(0,1) [rad]
  /// (the bundle's flight.yaml keeps the nominal: an analyst never knows the mounting exactly).
  double mu_error_sigma_rad = 0.0;
  /// Per flight (seed): a clock offset of this x N(0,1) [s] added to every readout time, on top
  /// of faults.lunar_clock_offset_s.
  double clock_offset_sigma_s = 0.0;
};

/// One photometer's response (key `photometers.<name>`); the mounting is the flight config's.
struct SimPhotometerResponse {
  double fwhm_rad = 5.0 * kDegToRad;     ///< [rad]
  double cutoff_rad = 10.0 * kDegToRad;  ///< [rad]
  double brightness = 1.0;               ///< [a.u.]
  double background = 0.1;               ///< [a.u.]
  double noise_sigma = 0.01;             ///< [a.u.]
};

/// Key `photometers`.
struct SimPhotometersConfig {
  bool enabled = true;                   ///< false: no photometer.csv / lunar_angles.csv
  double rate_hz = 1000.0;               ///< samples per second [Hz]
  std::optional<TimeInterval> window;    ///< default: flight photometers.window_s, else the span
  SimPhotometerResponse default_response;
  std::vector<std::pair<std::string, SimPhotometerResponse>> per_photometer;  ///< overrides
  double peak_threshold = 0.5;           ///< [a.u.] (models/photometer.h)
  double peak_min_separation_s = 1.0;    ///< [s] (above a spin: one angle per pass)
  double angle_sigma_rad = 4.0 / 1.7320508075688772 * kDegToRad;  ///< [rad] (+-4 deg uniform)
  double time_sigma_s = 0.5 / 1.7320508075688772;                 ///< [s] (+-0.5 s uniform)
  /// Extra Gaussian error added to every derived angle [rad] (0: none). The sigma written to
  /// lunar_angles.csv is then hypot(angle_sigma, angle_error_sigma): the true uncertainty of a
  /// derived angle can be raised for sensitivity studies while the stated one stays honest.
  double angle_error_sigma_rad = 0.0;
};

/// A stuck magnetometer channel.
struct StuckFault {
  int channel = 0;  ///< 0 = x, 1 = y, 2 = z
  TimeInterval interval;  ///< [s]: holds the last value before start_s
};

/// Key `faults` (all off by default).
struct SimFaultsConfig {
  double dropout_fraction = 0.0;        ///< fraction of magnetometer rows removed [-]
  double dropout_mean_length = 10.0;    ///< mean run length [samples]
  double spike_fraction = 0.0;          ///< fraction of channel samples spiked [-]
  double spike_amplitude_V = 0.5;       ///< +- spike size [V]
  std::vector<StuckFault> stuck;
  double lunar_clock_offset_s = 0.0;    ///< added to lunar sensor times [s]
};

/// A held gyro channel (key `gyro.faults.stuck`).
struct GyroStuckFault {
  std::string channel;    ///< a gyro.csv column of the platform, e.g. "pitch_count"
  TimeInterval interval;  ///< [s]: holds the last value before start_s
};

/// Key `gyro` (platform, references, channel parameters and sample rate: flight config `gyro:`).
/// The gyro telemetry is made only when the flight config has a `gyro:` section.
struct SimGyroConfig {
  bool enabled = true;                      ///< false: no gyro.csv (and no `gyro:` in flight.yaml)
  double angle_noise_sigma_rad = 0.0;       ///< white noise on each gimbal angle before the model [rad]
  double noise_sigma_V = 0.0;               ///< white telemetry noise after the model [V] (MARS, ACS)
  Eigen::Vector3d drift_rad_s = Eigen::Vector3d::Zero();  ///< roll, pitch, yaw drift rates [rad/s]
  double drift_t_ref_s = 0.0;               ///< time of zero drift [s] (0: uncaged at launch)
  // Telemetry faults, as the magnetometer's (SimFaultsConfig): rows dropped, values spiked, held.
  double dropout_fraction = 0.0;            ///< expected fraction of gyro rows removed [-]
  double dropout_mean_length = 10.0;        ///< mean run length [samples]
  double spike_fraction = 0.0;              ///< fraction of channel values spiked [-]
  std::optional<double> spike_amplitude_V;        ///< +- spike [V] (MARS, ACS); default 0.5 V
  std::optional<double> spike_amplitude_counts;   ///< +- spike [counts] (MIDAS, integer); default 100
  std::vector<GyroStuckFault> stuck;
};

/// Key `truth`.
struct SimTruthConfig {
  double rate_hz = 100.0;               ///< truth.csv rows per second [Hz]
  bool include_readout_times = true;    ///< also a row at every true lunar readout time
};

/// The whole experiment.
struct SimulationConfig {
  std::string flight_file;        ///< as written (relative to the experiment file's folder)
  std::uint64_t seed = 1;         ///< default seed (--seed overrides)
  TimeInterval span;              ///< simulated span [s]
  double trajectory_step_s = 0.5; ///< trajectory.csv step [s]
  SimAttitudeConfig attitude;
  SimMagnetometerConfig magnetometer;
  SimLunarSensorConfig lunar_sensor;
  SimPhotometersConfig photometers;
  SimFaultsConfig faults;
  std::optional<SimGyroConfig> gyro;  ///< key `gyro` (needs `gyro:` in the flight config)
  SimTruthConfig truth;

  std::string source_path;  ///< path as given
  std::string base_dir;     ///< folder of the experiment file
  std::string FlightPath() const;  ///< flight_file resolved against base_dir
};

/// Load an experiment YAML. Throws InputError (LocatedInputError) naming file, line, key.
SimulationConfig LoadSimulationConfig(const std::string& path);

/// Parse experiment YAML text; `source_name` names it in messages.
SimulationConfig ParseSimulationConfig(const std::string& text, const std::string& source_name,
                                       const std::string& base_dir);

/// The experiment as YAML (the writer of simulation.yaml); ParseSimulationConfig of it gives the
/// same values (angles to within 1 ulp of the degree text).
std::string SimulationConfigToYaml(const SimulationConfig& config);

}  // namespace spinaxis
