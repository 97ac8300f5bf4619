// \brief What every solve of the joint estimator shares: solver settings, calibration priors,
// the covariance from J^T J in the tangent space (estimator/joint_data.h).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "estimator/joint_data.h"
#include "models/frames.h"
#include "models/lunar_sensor.h"
#include "problems/prior_residuals.h"

namespace spinaxis::joint_detail {

const std::vector<std::string>& PieceNames() {
  static const std::vector<std::string> n = {
      "L.tangent_1", "L.tangent_2", "motion.half_cone_rad", "motion.precession_rate_rad_s",
      "motion.relative_spin_rate_rad_s", "motion.precession_phase_rad", "motion.spin_phase_rad"};
  return n;
}

std::vector<std::string> CalibrationNames() {
  std::vector<std::string> n;
  const char* ax = "xyz";
  for (const char* k : {"c0", "c1", "c2"})
    for (int i = 0; i < 3; ++i) n.push_back(std::string("bias.") + k + "_" + ax[i]);
  for (int i = 0; i < 9; ++i) n.push_back("induced.b" + std::to_string(i + 1));
  n.push_back("clock_s");
  n.push_back("lunar_mu_rad");
  return n;
}

void AppendCalibrationParameters(const CalibrationBlocks& cal, const Eigen::MatrixXd& cov, int first_col,
                                 std::vector<EstimatedParameter>* parameters) {
  const std::vector<const double*> values = {cal.bias.data(), cal.induced.data(), cal.clock.data(),
                                             cal.lunar_mu.data()};
  const int sizes[4] = {9, 9, 1, 1};
  const std::vector<std::string> names = CalibrationNames();
  int col = first_col;
  size_t ni = 0;
  for (size_t blk = 0; blk < values.size() && col < cov.rows(); ++blk)
    for (int i = 0; i < sizes[blk]; ++i, ++col, ++ni)
      parameters->push_back({names[ni], values[blk][i], std::sqrt(std::max(cov(col, col), 0.0))});
}

Eigen::Vector2d AxisTangentError(const Eigen::Vector3d& axis_N, const ElAz& ref) {
  const ElAz a = ElAzFromN(axis_N);
  return {a.el_rad - ref.el_rad, std::cos(ref.el_rad) * WrapPi(a.az_rad - ref.az_rad)};
}

SolutionAttitudeRow AttitudeRowWithAxisCovariance(double t_s, const Eigen::Matrix3d& R_NED_B,
                                                  const Eigen::Matrix2d& Pe) {
  SolutionAttitudeRow row;
  row.attitude = AttitudeSampleFromRotation(t_s, R_NED_B);
  row.cov_ee_rad2 = Pe(0, 0);
  row.cov_ea_rad2 = Pe(0, 1);
  row.cov_aa_rad2 = Pe(1, 1);
  row.sigma_axis_rad = std::sqrt(std::max(Pe(0, 0) + Pe(1, 1), 0.0));
  return row;
}

void LunarResidualStatistics(const FitData& data, const std::function<Eigen::Matrix3d(double)>& rotation_at,
                             const CalibrationBlocks& cal, bool use_lunar_angles, JointSolution* sol) {
  double s2 = 0.0, a2 = 0.0;
  size_t na = 0;
  for (const Readout& r : data.readouts) {
    const Eigen::Matrix3d R = rotation_at(r.t_s - cal.clock[0]);
    const LunarGeometryT<double> g =
        LunarSensorGeometry(data.lunar_lambda_rad, cal.lunar_mu[0], Eigen::Vector3d(R.transpose() * r.moon_NED));
    s2 += std::pow(std::asin(std::clamp(g.plane_residual, -1.0, 1.0)), 2);
    if (std::isfinite(r.angle_rad)) {
      a2 += std::pow(WrapPi(g.angle_rad - r.angle_rad), 2);
      ++na;
    }
  }
  sol->readouts_used = data.readouts.size();
  sol->angles_used = na + (use_lunar_angles ? data.angles.size() : 0);
  sol->readout_rms_deg = data.readouts.empty() ? NAN : RadToDeg(std::sqrt(s2 / data.readouts.size()));
  sol->angle_rms_deg = na == 0 ? NAN : RadToDeg(std::sqrt(a2 / na));
}

ceres::Solver::Summary RunJointSolver(ceres::Problem* problem, int max_iterations, bool sparse) {
  ceres::Solver::Options so;
  so.linear_solver_type = sparse ? ceres::SPARSE_NORMAL_CHOLESKY : ceres::DENSE_NORMAL_CHOLESKY;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = 1e6;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  return summary;
}

void AddCalibrationPriors(const JointOptions& o, const FlightConfig& config, CalibrationBlocks* cal,
                          ceres::Problem* problem) {
  Eigen::Matrix<double, 9, 1> bias_sigma;
  for (int i = 0; i < 3; ++i) {
    bias_sigma(i) = 200.0;  // c0 [mG]: essentially free
    bias_sigma(3 + i) = o.bias_rate_prior_sigma_mG_per_s;
    bias_sigma(6 + i) = o.bias_accel_prior_sigma_mG_per_s2;
  }
  if (problem->HasParameterBlock(cal->bias.data()))
    problem->AddResidualBlock(GaussianPrior<9>::CreateDiagonal(Eigen::Matrix<double, 9, 1>::Zero(), bias_sigma),
                              nullptr, cal->bias.data());
  if (problem->HasParameterBlock(cal->induced.data()))
    problem->AddResidualBlock(
        GaussianPrior<9>::CreateDiagonal(Eigen::Matrix<double, 9, 1>::Zero(),
                                         Eigen::Matrix<double, 9, 1>::Constant(o.induced_prior_sigma)),
        nullptr, cal->induced.data());
  if (problem->HasParameterBlock(cal->clock.data()))
    problem->AddResidualBlock(
        GaussianPrior<1>::CreateDiagonal(Eigen::Matrix<double, 1, 1>::Zero(),
                                         Eigen::Matrix<double, 1, 1>(o.clock_prior_sigma_s)),
        nullptr, cal->clock.data());
  if (problem->HasParameterBlock(cal->lunar_mu.data()))
    problem->AddResidualBlock(
        GaussianPrior<1>::CreateDiagonal(Eigen::Matrix<double, 1, 1>(config.instruments.lunar_sensor.mu_rad),
                                         Eigen::Matrix<double, 1, 1>(DegToRad(o.lunar_mu_prior_sigma_deg))),
        nullptr, cal->lunar_mu.data());
}

Eigen::MatrixXd TangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                  const std::vector<double*>& constant_blocks,
                                  const std::vector<std::string>& names, Observability* observability) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  int free_cols = 0;
  for (double* b : blocks) free_cols += problem->ParameterBlockTangentSize(b);
  for (double* b : constant_blocks)
    if (problem->HasParameterBlock(b)) eo.parameter_blocks.push_back(b);
  eo.apply_loss_function = true;
  ceres::CRSMatrix crs;
  problem->Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(free_cols, free_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int a = crs.rows[r]; a < crs.rows[r + 1]; ++a) {
      const int ca = crs.cols[a];
      if (ca >= free_cols) continue;
      for (int bb = a; bb < crs.rows[r + 1]; ++bb) {
        const int cb = crs.cols[bb];
        if (cb >= free_cols) continue;
        const double v = crs.values[a] * crs.values[bb];
        JtJ(ca, cb) += v;
        if (cb != ca) JtJ(cb, ca) += v;
      }
    }
  }
  const Eigen::VectorXd scale = JtJ.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd S = scale.asDiagonal() * JtJ * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double lmax = lambda.maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(free_cols);
  int rank = 0;
  for (int i = 0; i < free_cols; ++i) {
    if (lambda(i) > 1e-12 * lmax) {
      inv(i) = 1.0 / lambda(i);
      ++rank;
    }
  }
  observability->tangent_size = free_cols;
  observability->rank = rank;
  observability->condition = lmax / std::max(lambda.minCoeff(), 1e-300);
  observability->weakest.clear();
  auto name = [&](int i) { return i < static_cast<int>(names.size()) ? names[i] : "column " + std::to_string(i); };
  for (int i = 0; i < std::min(3, free_cols); ++i) {  // eigenvalues ascend: weakest first
    const Eigen::VectorXd v = eig.eigenvectors().col(i);
    int i1 = 0, i2 = 0;
    v.cwiseAbs().maxCoeff(&i1);
    Eigen::VectorXd w = v.cwiseAbs();
    w(i1) = 0.0;
    w.maxCoeff(&i2);
    char buf[200];
    std::snprintf(buf, sizeof buf, "eigenvalue %.3g: %s (%.2f), %s (%.2f)", lambda(i), name(i1).c_str(),
                  v(i1), name(i2).c_str(), v(i2));
    observability->weakest.push_back(buf);
  }
  return scale.asDiagonal() * eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() *
         scale.asDiagonal();
}

}  // namespace spinaxis::joint_detail
