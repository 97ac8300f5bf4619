// \brief Internal to the simulator (estimator/simulator.cc): the magnetometer chain of
// models/magnetometer_model.h behind a header that includes neither it nor flight_config.h.
//
// It was split out when flight_config.h's motor struct clashed with magnetometer_model.h's
// `MotorInterference` alias; the config struct is now MotorInterferenceConfig, so the split only
// keeps the simulator's magnetometer code in one place.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <random>
#include <vector>

#include <Eigen/Core>

namespace spinaxis::sim_internal {

/// Everything the magnetometer chain needs, in plain numbers (units as in magnetometer_model.h).
struct MagnetometerSimSetup {
  std::array<double, 3> lambda_rad{};  ///< sensor axis angle from the rocket axis [rad]
  std::array<double, 3> mu_rad{};      ///< sensor axis azimuth [rad]
  Eigen::Matrix3d induced = Eigen::Matrix3d::Zero();        ///< b1..b9 [-]
  Eigen::Vector3d permanent_mG = Eigen::Vector3d::Zero();   ///< [mG]
  Eigen::Vector3d c0_mG = Eigen::Vector3d::Zero();          ///< [mG]
  Eigen::Vector3d c1_mG_per_s = Eigen::Vector3d::Zero();    ///< [mG/s]
  Eigen::Vector3d c2_mG_per_s2 = Eigen::Vector3d::Zero();   ///< [mG/s^2]
  double bias_t_ref_s = 0.0;                                ///< [s]
  Eigen::Vector3d motor_amplitude_mG = Eigen::Vector3d::Zero();  ///< [mG] (0: no motor)
  Eigen::Vector3d motor_phase_rad = Eigen::Vector3d::Zero();     ///< [rad]
  double motor_frequency_hz = 50.0;            ///< [Hz]
  double motor_frequency_rate_hz_per_s = 0.0;  ///< [Hz/s]
  double motor_wobble_amplitude_hz = 0.0;      ///< [Hz]
  double motor_wobble_period_s = 60.0;         ///< [s]
  double motor_wobble_phase_rad = 0.0;         ///< [rad]
  double motor_t_ref_s = 0.0;                  ///< [s]
  double noise_sigma_V = 0.0;                  ///< [V]
  int telemetry_bits = 10;                     ///< 0 = no quantisation
  double telemetry_min_V = 0.0;                ///< [V]
  double telemetry_max_V = 5.0;                ///< [V]
  double jitter_sigma_s = 0.0;                 ///< [s]
  double sample_rate_hz = 333.0;               ///< [Hz]
  std::vector<double> table_field_mG;          ///< vendor table (same for the three axes) [mG]
  std::vector<double> table_volts_V;           ///< [V]
};

/// Simulated telemetry.
struct MagnetometerSimOutput {
  std::vector<double> t_s;                ///< nominal sample times [s]
  std::vector<Eigen::Vector3d> volts_V;   ///< telemetered x, y, z [V]
  std::size_t sensor_saturated = 0;       ///< channel samples the vendor curve clipped
  std::size_t telemetry_clipped = 0;      ///< channel samples outside the telemetry range
};

/// `count` samples from t_start_s at sample_rate_hz (MagnetometerModel::SampleSeries). Throws
/// InputError on bad parameters.
MagnetometerSimOutput SimulateMagnetometer(const MagnetometerSimSetup& setup,
                                           const std::function<Eigen::Vector3d(double)>& field_B_mG_at,
                                           double t_start_s, std::size_t count, std::mt19937_64& rng);

/// The deterministic chain without the vendor curve, noise, jitter and telemetry [mG] (for the
/// truth parameters and tests).
Eigen::Vector3d MagnetometerFieldMg(const MagnetometerSimSetup& setup, const Eigen::Vector3d& field_B_mG,
                                    double t_s);

}  // namespace spinaxis::sim_internal
