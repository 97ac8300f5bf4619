// \brief The joint estimator (first version): one torque-free coning segment and the shared
// magnetometer calibration fitted jointly to raw magnetometer volts, lunar readout times and lunar
// angles in one Ceres problem, with covariance and the attitude time series with sigmas.
//
// Pipeline (SolveJoint):
//   1. environment (IGRF field, topocentric Moon) along the bundle's trajectory;
//   2. magnetometer preprocessing: samples outside the vendor table or flagged as spikes (a robust
//      test against the median of their neighbours) get weight 0; the motor line (~50 Hz) is
//      removed by a zero-phase windowed-sinc low-pass (cutoff 15 Hz, far above the ~5.7 Hz spin)
//      and the series is decimated (default 4: 83 samples/s), so the motor block stays constant
//      (amplitudes 0) in this version;
//   3. initialisation from the data alone (estimator/joint_init.h): ranked hypotheses;
//   4. for the best few hypotheses: solve on a decimated subset, then on all samples; keep the
//      lowest cost (Levenberg-Marquardt, DENSE_NORMAL_CHOLESKY, residuals batched 16 per block);
//   5. per-axis noise re-estimated from the residuals, one more solve, then the covariance from
//      J^T J of the weighted residuals (tangent space of L), with its rank and weakest directions;
//   6. attitude at output_rate_hz with the axis covariance propagated from the segment's block.
// Not yet modelled (so reported, not hidden): drifting precession on ascent/descent (splines),
// several segments with continuity, the photometer intensity residual.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/json.h"
#include "problems/joint_parameters.h"

namespace spinaxis {

/// Options of the joint estimator.
struct JointOptions {
  double t_begin_s = -1.0;       ///< fit window start [s]; < 0: the config's segments.window
  double t_end_s = -1.0;         ///< fit window end [s]; < 0: the config's segments.window
  double output_rate_hz = 50.0;  ///< attitude.csv rate [Hz]
  int decimation = 4;            ///< keep every n-th low-passed magnetometer sample, >= 1
  double lowpass_cutoff_hz = 15.0;  ///< magnetometer low-pass cutoff [Hz]
  int lowpass_half_taps = 40;    ///< FIR half length [samples at the raw rate]
  bool use_readout_times = true;   ///< lunar readout-time residuals
  bool use_sensor_angles = true;   ///< unsaturated lunar sensor angles
  bool use_lunar_angles = true;    ///< lunar_angles.csv (photometer-derived)
  double readout_timing_sigma_s = 0.001;  ///< readout time sigma [s]
  double sensor_angle_sigma_deg = 1.0;    ///< unsaturated angle sigma [deg] (+-1 deg, 2 deg steps)
  int hypotheses = 3;            ///< initial hypotheses tried, >= 1
  int max_iterations = 60;       ///< Levenberg-Marquardt iterations per solve
  double clock_prior_sigma_s = 0.001;      ///< prior sigma of the lunar clock offset [s]
  double lunar_mu_prior_sigma_deg = 0.25;  ///< prior sigma of the lunar sensor azimuth [deg]
  double induced_prior_sigma = 0.05;       ///< prior sigma of b1..b9 [-]
  double bias_rate_prior_sigma_mG_per_s = 0.05;     ///< prior sigma of c1 [mG/s]
  double bias_accel_prior_sigma_mG_per_s2 = 1e-3;   ///< prior sigma of c2 [mG/s^2]
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// One estimated parameter with its 1-sigma.
struct EstimatedParameter {
  std::string name;   ///< e.g. "motion.half_cone_rad", "bias.c0_x_mG"
  double value = 0.0;
  double sigma = 0.0;  ///< NaN when not estimated or unobservable
};

/// Observability of the fitted problem.
struct Observability {
  int tangent_size = 0;     ///< free parameters (tangent space)
  int rank = 0;             ///< numerical rank of J^T J (relative threshold 1e-12)
  double condition = 0.0;   ///< largest / smallest eigenvalue of the scaled J^T J
  std::vector<std::string> weakest;  ///< the weakest directions, by their largest components
};

/// Result of a joint solve.
struct JointSolution {
  SegmentBlocks segment;
  CalibrationBlocks calibration;
  std::vector<EstimatedParameter> parameters;
  Observability observability;
  AttitudeSolution attitude;           ///< at output_rate_hz over the window
  std::string hypothesis;              ///< label of the winning initial hypothesis
  int hypotheses_tried = 0;
  bool converged = false;
  std::string termination;             ///< Ceres's message
  int iterations = 0;
  double final_cost = 0.0;
  Eigen::Vector3d magnetometer_rms_v = Eigen::Vector3d::Zero();  ///< per axis, used samples [V]
  double readout_rms_deg = 0.0;        ///< RMS out-of-plane angle at readouts [deg]
  double angle_rms_deg = 0.0;          ///< RMS lunar angle residual [deg]
  size_t magnetometer_used = 0, magnetometer_rejected = 0, readouts_used = 0, angles_used = 0;
  double t_begin_s = 0.0, t_end_s = 0.0;
  double seconds_total = 0.0, seconds_solve = 0.0, seconds_covariance = 0.0;
};

/// Run the joint estimator on a bundle. Throws InputError (bad options, nothing to fit in the
/// window) or ComputationError (no hypothesis, no usable solve).
JointSolution SolveJoint(const FlightBundle& bundle, const JointOptions& options);

/// Write the solution folder: attitude.csv, angles.csv (lunar pitch, magnetic pitch, the
/// generated lunar sensor angle, angle of attack of the axis and of every probe), summary.json.
/// Writes into out_dir (created); each file atomically.
void WriteJointSolution(const FlightBundle& bundle, const JointSolution& solution,
                        const JointOptions& options, std::uint64_t seed, const std::string& out_dir);

/// The text a user reads after a run.
std::string JointSolutionText(const JointSolution& solution);

}  // namespace spinaxis
