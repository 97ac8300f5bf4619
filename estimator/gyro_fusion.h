// \brief Gyro + magnetometer fusion (beyond the report): a drifting gyro platform corrected by the
// field. One Ceres problem over the window (problems/gyro_residual.h):
//   attitude   R_NED_B(t) = Exp(c(t)) R_gyro(t), c(t) a uniform cubic B-spline of a NED rotation
//              vector, knots every knot_spacing_s (2 s: the drift and the coning of a roll error
//              about e_r are slow; a per-sample correction would add 3 unknowns per sample for no
//              information the magnetometers have at 2 Hz spin);
//   gyro       GyroAngleResidual at every gyro_decimation-th gyro sample, sigma = the gimbal angle
//              noise, drift d(t) = b + w (t - drift_t_ref_s) per channel;
//   field      GyroMagnetometerResidual (volts through the vendor curve) on the despiked,
//              low-passed (motor line removed) and decimated magnetometer samples, with the shared
//              calibration blocks bias[9] (c0 free, c1/c2 priors as the joint estimator) and
//              induced[9] (prior sigma induced_prior_sigma);
//   priors     drift bias and rate (Gaussian, zero mean): the platform was aligned at uncaging
//              within drift_bias_prior_sigma_deg and drifts less than drift_rate_prior_sigma_deg_s;
//              they also fix what the field cannot see (a rotation about H).
// Solved with Levenberg-Marquardt and SPARSE_NORMAL_CHOLESKY (the spline makes J banded), twice:
// the magnetometer noise is re-estimated per axis from the first solve's residuals.
// The output attitude is R_NED_B at the rows of the gyro pipeline's attitude; the sigma columns are
// NaN (no covariance of the fused attitude yet: reported, not hidden).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/gyro_pipeline.h"
#include "estimator/json.h"
#include "problems/gyro_residual.h"
#include "problems/joint_parameters.h"

namespace spinaxis {

/// Options of FuseGyroMagnetometer.
struct GyroFusionOptions {
  double knot_spacing_s = 2.0;        ///< spline knot spacing [s]
  int gyro_decimation = 10;           ///< use every n-th gyro sample in the window
  double gyro_angle_sigma_deg = 0.05; ///< gimbal angle noise [deg] (the pipeline's when given)
  double drift_t_ref_s = 0.0;         ///< time of zero drift (uncaging) [s]
  double drift_bias_prior_sigma_deg = 0.5;      ///< [deg]
  double drift_rate_prior_sigma_deg_s = 0.02;   ///< [deg/s] (72 deg/h)
  double lowpass_cutoff_hz = 15.0;    ///< magnetometer low-pass [Hz]
  /// FIR half length [raw samples]; 0 (auto): 0.12 s, 40 samples at 333/s (SamplesAtRate).
  int lowpass_half_taps = 0;
  /// Keep every n-th low-passed sample; 0 (auto): every 24 ms, every 8th at 333/s.
  int magnetometer_decimation = 0;
  double magnetometer_sigma_v = 0.003;  ///< first-solve sigma [V] (re-estimated)
  double induced_prior_sigma = 0.05;    ///< b1..b9 prior [-]
  double bias_rate_prior_sigma_mG_per_s = 0.05;    ///< c1 [mG/s]
  double bias_accel_prior_sigma_mG_per_s2 = 1e-3;  ///< c2 [mG/s^2]
  int max_iterations = 50;
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// Result of the fusion.
struct GyroFusionResult {
  std::array<double, 6> drift{};        ///< b_roll, b_pitch, b_yaw [rad], w_roll, w_pitch, w_yaw [rad/s]
  std::array<double, 6> drift_sigma{};  ///< 1-sigma from J^T J (same units); NaN if not computed
  CalibrationBlocks calibration;        ///< bias, induced
  UniformCubicSpline3 spline;            ///< knot layout
  std::vector<std::array<double, 3>> control_points;  ///< c_i [rad], NED rotation vectors
  AttitudeSolution attitude;            ///< at the pipeline's attitude rows
  Eigen::Vector3d magnetometer_rms_v = Eigen::Vector3d::Zero();  ///< per axis [V]
  double gyro_rms_deg = 0.0;            ///< RMS gimbal-angle residual [deg]
  double max_correction_deg = 0.0;      ///< largest |c(t)| over the window [deg]
  size_t magnetometer_used = 0, magnetometer_rejected = 0, gyro_used = 0;
  bool converged = false;
  std::string termination;
  int iterations = 0;
  double seconds = 0.0;
};

/// Fuse the converted gyro angles of `gyro` (RunGyroPipeline) with the bundle's magnetometer over
/// the pipeline's window. Throws InputError (bad options, too few samples) or ComputationError
/// (no usable solve).
GyroFusionResult FuseGyroMagnetometer(const FlightBundle& bundle, const GyroPipelineResult& gyro,
                                      const GyroFusionOptions& options);

/// summary.json block "fusion".
JsonValue GyroFusionJson(const GyroFusionResult& result, const GyroFusionOptions& options);

/// The text a user reads.
std::string GyroFusionText(const GyroFusionResult& result);

}  // namespace spinaxis
