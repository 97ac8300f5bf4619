// \brief Internal to the joint estimator: the preprocessed data every solve of a flight shares
// (estimator/joint_estimator.cc builds it; estimator/joint_dynamic.cc reads it).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ceres/ceres.h>

#include "estimator/flight_config.h"
#include "estimator/joint_estimator.h"
#include "models/frames.h"
#include "problems/magnetometer_residual.h"

namespace spinaxis::joint_detail {

// One low-passed, decimated magnetometer sample ready for the residual.
struct FitSample {
  MagnetometerResidualSample s;
  double field_norm_mG = 0.0;
};

struct Readout {
  double t_s = 0.0;
  Eigen::Vector3d moon_NED;
  double angle_rad = NAN;  // measured angle, NaN: time only
  double sigma_angle_rad = NAN;
  double sigma_t_s = 0.0;  // time uncertainty of a photometer-derived angle [s]
};

// Everything a solve needs besides the blocks.
struct FitData {
  std::vector<FitSample> mag;
  std::vector<Readout> readouts;  // times (+ optional sensor angle)
  std::vector<Readout> angles;    // lunar_angles.csv
  MagnetometerChainConstants constants;
  /// Per piece magnetometer sigma [V] (empty: constants.sigma everywhere): a piece the model
  /// misfits carries its own larger noise, so that its readouts keep their weight.
  std::vector<Eigen::Vector3d> piece_sigma;
  double lunar_lambda_rad = kPi / 2;
  double readout_sigma_g = 1e-3;
  size_t rejected = 0;
};

/// Levenberg-Marquardt with a large initial trust region; dense or sparse normal Cholesky.
ceres::Solver::Summary RunJointSolver(ceres::Problem* problem, int max_iterations, bool sparse);

/// Gaussian priors on the weakly observable calibration terms (c0 nearly free, c1, c2, b1..b9,
/// the lunar clock and azimuth about the config's), for every calibration block the problem holds.
void AddCalibrationPriors(const JointOptions& o, const FlightConfig& config, CalibrationBlocks* cal,
                          ceres::Problem* problem);

/// Covariance of the free blocks at the current values, from J^T J of the weighted residuals
/// (after the loss functions) in the tangent space, by a scaled eigendecomposition: directions
/// with eigenvalue below 1e-12 x the largest are left out (pseudo-inverse). `blocks` are the free
/// blocks in column order, `constant_blocks` others the problem holds (evaluated, not in the
/// covariance). names: one per tangent column (for the weakest directions). Fills *observability.
Eigen::MatrixXd TangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                  const std::vector<double*>& constant_blocks,
                                  const std::vector<std::string>& names, Observability* observability);

}  // namespace spinaxis::joint_detail
