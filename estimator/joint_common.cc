// \brief What every solve of the joint estimator shares: solver settings, calibration priors,
// the covariance from J^T J in the tangent space (estimator/joint_data.h).
#include <algorithm>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "estimator/joint_data.h"
#include "models/frames.h"
#include "problems/prior_residuals.h"

namespace spinaxis::joint_detail {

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
