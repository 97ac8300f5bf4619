// \brief What every solve of the joint estimator shares: solver settings, calibration priors,
// the covariance from J^T J in the tangent space (estimator/joint_data.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <unordered_map>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "estimator/joint_data.h"
#include "models/errors.h"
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
                             const CalibrationBlocks& cal, const JointOptions& o, JointSolution* sol) {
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
  sol->readouts_used = o.use_readout_times ? data.readouts.size() : 0;
  sol->angles_used = (o.use_sensor_angles ? na : 0) + (o.use_lunar_angles ? data.angles.size() : 0);
  sol->readout_rms_deg = data.readouts.empty() ? NAN : RadToDeg(std::sqrt(s2 / data.readouts.size()));
  sol->angle_rms_deg = na == 0 ? NAN : RadToDeg(std::sqrt(a2 / na));
}

namespace {

// Ends a solve successfully at the first accepted step that lowers the cost by less than
// min_cost_change or after which the next is extrapolated to lower it by less than
// min_extrapolated_change, or after abandon_after iterations at a cost above abandon_cost
// (JointSolverControl).
struct EarlyStop final : ceres::IterationCallback {
  explicit EarlyStop(const JointSolverControl& control) : c(control) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
    // A rejected step whose model predicted a decrease below min_cost_change too: the solve is
    // at its optimum, and what it tries is rounding (the all-sample solves of the dynamic stage
    // spent 2-6 such steps at cost changes of 1e-5 on a cost of 5e4). Only while the trust region
    // is still within 1e-3 of its start (about 4 rejections in a row): a step shrunk by many
    // rejections predicts little because it is short, not because the solve is at its optimum.
    // Or one whose model predicted a decrease below settled_prediction, whatever it found.
    const double predicted = it.relative_decrease != 0.0 ? it.cost_change / it.relative_decrease : INFINITY;
    const bool near_start = it.trust_region_radius > 1e-3 * c.initial_radius;
    const bool settled_small = !it.step_is_successful && near_start &&
                               std::abs(it.cost_change) < c.min_cost_change && std::abs(predicted) < c.min_cost_change;
    const bool settled_predicted = !it.step_is_successful && near_start && std::abs(predicted) < c.settled_prediction;
    const bool settled = settled_small || settled_predicted;
    const bool small = it.iteration > 0 &&
                       ((c.min_cost_change > 0.0 && it.step_is_successful && it.cost_change < c.min_cost_change) ||
                        settled);
    // An accepted step after which the next one, at the rate of the last two accepted ones
    // (linear convergence; faster convergence makes this an upper bound), would lower the cost by
    // less than min_extrapolated_change.
    bool extrapolated = false;
    if (it.iteration > 0 && it.step_is_successful) {
      extrapolated = c.min_extrapolated_change > 0.0 && last_accepted_change > 0.0 &&
                     it.cost_change * it.cost_change < c.min_extrapolated_change * last_accepted_change;
      last_accepted_change = it.cost_change;
    }
    const bool hopeless = c.abandon_after > 0 && it.iteration >= c.abandon_after && it.cost > c.abandon_cost;
    if (small || extrapolated) {
      converged = true;
      by_extrapolation = !small;
      by_prediction = small && settled_predicted && !settled_small;
    }
    return small || extrapolated || hopeless ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }
  JointSolverControl c;
  bool converged = false;  // ended on a small cost change (not abandoned)
  bool by_extrapolation = false;  // ... by min_extrapolated_change
  bool by_prediction = false;     // ... by settled_prediction
  double last_accepted_change = 0.0;
};

}  // namespace

ceres::Solver::Summary RunJointSolver(ceres::Problem* problem, int max_iterations, bool sparse,
                                      const JointSolverControl& control) {
  ceres::Solver::Options so;
  so.linear_solver_type = sparse ? ceres::SPARSE_NORMAL_CHOLESKY : ceres::DENSE_NORMAL_CHOLESKY;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = control.initial_radius;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  // No projected line search on a problem with bounds (the dynamic stage's log torque offsets):
  // Ceres's evaluates the gradient, i.e. the whole Jacobian, at every step's end point once more,
  // which doubled the Jacobian evaluations of every dynamic solve (seed 1: the coarse solve 12
  // for 5 iterations). The steps stay in the bounds without it (ParameterBlock::Plus clamps).
  so.max_num_line_search_step_size_iterations = 0;
  EarlyStop stop(control);
  if (control.min_cost_change > 0.0 || control.min_extrapolated_change > 0.0 || control.settled_prediction > 0.0 ||
      control.abandon_after > 0)
    so.callbacks.push_back(&stop);
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  if (stop.converged && summary.termination_type == ceres::USER_SUCCESS) {
    summary.termination_type = ceres::CONVERGENCE;
    char buf[128];
    if (stop.by_extrapolation)
      std::snprintf(buf, sizeof buf, "Next cost change extrapolated below %g (JointSolverControl::min_extrapolated_change).",
                    control.min_extrapolated_change);
    else if (stop.by_prediction)
      std::snprintf(buf, sizeof buf, "A rejected step predicted a decrease below %g (JointSolverControl::settled_prediction).",
                    control.settled_prediction);
    else
      std::snprintf(buf, sizeof buf, "Cost change below %g (JointSolverControl::min_cost_change).", control.min_cost_change);
    summary.message = buf;
  }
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

namespace {

// ---- Helpers of TangentCovariance: the scaled J^T J's inverse and extreme eigenpairs without a
// full eigendecomposition (see TangentCovariance). ----

// Relative eigenvalue threshold below which a direction counts as unobservable.
constexpr double kRankThreshold = 1e-12;

// The weakest direction as "eigenvalue <lambda>: <name> (<c1>), <name> (<c2>)": its two largest
// components, the eigenvector's sign chosen so that the largest is positive (an eigenvector's sign
// is arbitrary; this keeps the text the same whichever path computed it).
std::string WeakDirectionText(double lambda, const Eigen::VectorXd& vector,
                              const std::vector<std::string>& names) {
  auto name = [&](int i) { return i < static_cast<int>(names.size()) ? names[i] : "column " + std::to_string(i); };
  int i1 = 0, i2 = 0;
  vector.cwiseAbs().maxCoeff(&i1);
  const Eigen::VectorXd v = vector(i1) < 0.0 ? Eigen::VectorXd(-vector) : vector;
  Eigen::VectorXd w = v.cwiseAbs();
  w(i1) = 0.0;
  if (v.size() > 1) w.maxCoeff(&i2);
  char buf[200];
  std::snprintf(buf, sizeof buf, "eigenvalue %.3g: %s (%.2f), %s (%.2f)", lambda, name(i1).c_str(), v(i1),
                name(i2).c_str(), v(i2));
  return buf;
}

// Deterministic start vectors (n x m, entries in [-0.5, 0.5)): std::mt19937's sequence is fixed
// by the standard, so every run and platform starts from the same vectors.
Eigen::MatrixXd StartVectors(int n, int m) {
  std::mt19937 gen(20240611u);
  Eigen::MatrixXd X(n, m);
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) X(i, j) = static_cast<double>(gen()) / 4294967296.0 - 0.5;
  return X;
}

// Orthonormal basis (n x m) of X's columns (Householder QR).
Eigen::MatrixXd Orthonormalize(const Eigen::MatrixXd& X) {
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(X);
  return qr.householderQ() * Eigen::MatrixXd::Identity(X.rows(), X.cols());
}

// S and S^-1 as operators on n x m blocks of vectors (S symmetric positive definite).
struct ScaledOperators {
  std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)> times;  // S X
  std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)> solve;  // S^-1 X
};

// Largest eigenvalue of S by Lanczos with full reorthogonalisation, from a fixed start vector;
// stops when the Ritz residual is below 1e-10 of the value, when the value changes by less than
// 1e-14 relative, or after 100 steps (or n).
double LargestEigenvalue(const ScaledOperators& op, int n) {
  const int max_steps = std::min(n, 100);
  Eigen::MatrixXd Q(n, max_steps);
  Eigen::VectorXd alpha(max_steps), beta(max_steps);
  Q.col(0) = StartVectors(n, 1).col(0).normalized();
  double theta = 0.0;
  for (int j = 0; j < max_steps; ++j) {
    Eigen::VectorXd w = op.times(Q.col(j));
    alpha(j) = Q.col(j).dot(w);
    for (int pass = 0; pass < 2; ++pass) w -= Q.leftCols(j + 1) * (Q.leftCols(j + 1).transpose() * w);
    beta(j) = w.norm();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> t;
    t.computeFromTridiagonal(alpha.head(j + 1), beta.head(j), Eigen::ComputeEigenvectors);
    const double theta_new = t.eigenvalues()(j);
    const double residual = beta(j) * std::abs(t.eigenvectors()(j, j));
    const bool settled = j > 0 && std::abs(theta_new - theta) <= 1e-14 * std::abs(theta_new);
    theta = theta_new;
    if (residual <= 1e-10 * std::abs(theta) || settled || beta(j) <= 1e-300 || j + 1 == max_steps) break;
    Q.col(j + 1) = w / beta(j);
  }
  return theta;
}

// The `count` smallest eigenpairs of S (ascending) by block inverse (subspace) iteration with a
// Rayleigh-Ritz step on S each iteration, block size min(6, n), until the `count` smallest Ritz
// values change by less than 1e-10 relative or 1e-14 lambda_max (the rounding level of a Ritz
// value from S, which a value near the rank threshold never gets below), at most 100 iterations.
void SmallestEigenpairs(const ScaledOperators& op, int n, int count, double lambda_max, Eigen::VectorXd* lambda,
                        Eigen::MatrixXd* vectors) {
  const int p = std::min(6, n);
  Eigen::MatrixXd Q = Orthonormalize(StartVectors(n, p));
  Eigen::VectorXd previous = Eigen::VectorXd::Constant(p, NAN);
  for (int it = 0; it < 100; ++it) {
    Q = Orthonormalize(op.solve(Q));
    Eigen::MatrixXd H = Q.transpose() * op.times(Q);
    H = 0.5 * (H + H.transpose()).eval();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> rr(H);
    Q = Q * rr.eigenvectors();  // Ritz vectors, Ritz values ascending
    *lambda = rr.eigenvalues().head(count);
    *vectors = Q.leftCols(count);
    bool converged = true;
    for (int i = 0; i < count; ++i)
      converged = converged && std::abs(rr.eigenvalues()(i) - previous(i)) <=
                                   std::max(1e-10 * std::abs(rr.eigenvalues()(i)), 1e-14 * lambda_max);
    if (converged) return;
    previous = rr.eigenvalues();
  }
}

// True when L (sparse Cholesky factor) is stored as TakahashiInverse reads it: compressed
// columns, the positive diagonal first in each.
bool TakahashiLayout(const Eigen::SparseMatrix<double>& L) {
  if (!L.isCompressed()) return false;
  const int* outer = L.outerIndexPtr();
  for (int i = 0; i < L.cols(); ++i)
    if (outer[i] == outer[i + 1] || L.innerIndexPtr()[outer[i]] != i || !(L.valuePtr()[outer[i]] > 0.0))
      return false;
  return true;
}

// Z = (L L^T)^-1 in full, overwriting the n x n *Z, by the Takahashi recurrence
//   Z(i,j) = (delta_ij / L(i,i) - sum_{k > i} L(k,i) Z(k,j)) / L(i,i),  i <= j,
// columns j from the last, each first completed below the diagonal from the columns already
// found (symmetry). Cost about sum_i (n - i) nnz(L col i). L as TakahashiLayout accepts.
void TakahashiInverse(const Eigen::SparseMatrix<double>& L, Eigen::MatrixXd* Z) {
  const int n = static_cast<int>(L.cols());
  const int* outer = L.outerIndexPtr();
  const int* inner = L.innerIndexPtr();
  const double* value = L.valuePtr();
  for (int j = n - 1; j >= 0; --j) {
    double* zj = Z->col(j).data();
    for (int k = j + 1; k < n; ++k) zj[k] = (*Z)(j, k);
    for (int i = j; i >= 0; --i) {
      const double lii = value[outer[i]];
      double s = i == j ? 1.0 / lii : 0.0;
      for (int q = outer[i] + 1; q < outer[i + 1]; ++q) s -= value[q] * zj[inner[q]];
      zj[i] = s / lii;
    }
  }
}

// In place: M(i, j) <- scale(i) scale(j) M(perm(i), perm(j)) (columns moved along the
// permutation's cycles, then each column gathered and scaled).
void PermuteAndScale(const Eigen::VectorXi& perm, const Eigen::VectorXd& scale, Eigen::MatrixXd* M) {
  const int n = static_cast<int>(M->cols());
  std::vector<char> done(n, 0);
  Eigen::VectorXd tmp(n);
  for (int j0 = 0; j0 < n; ++j0) {
    if (done[j0]) continue;
    tmp = M->col(j0);
    for (int j = j0;;) {
      done[j] = 1;
      const int k = perm(j);
      if (k == j0) {
        M->col(j) = tmp;
        break;
      }
      M->col(j) = M->col(k);
      j = k;
    }
  }
  for (int j = 0; j < n; ++j) {
    tmp = M->col(j);
    double* out = M->col(j).data();
    for (int i = 0; i < n; ++i) out[i] = scale(i) * scale(j) * tmp(perm(i));
  }
}

// Fast path of TangentCovariance. On entry *M holds the unit-diagonal S = D J^T J D (its lower
// triangle is read). S^-1 comes from a Cholesky factorisation: sparse with AMD ordering and the
// Takahashi inverse, computed in *M's storage, when at most 20% of S is nonzero (the joint
// problems are block banded with a dense calibration border), dense Eigen::LLT otherwise; the
// largest eigenvalue by Lanczos, the `count` smallest eigenpairs by block inverse iteration.
// Returns true with *M = D S^-1 D (the covariance). Returns false, *M's lower triangle still S,
// when S is not numerically positive definite (the Cholesky fails, a value is not finite, or
// lambda_min <= 1e-12 lambda_max): the caller then takes the full eigendecomposition. Without
// `analyse` the eigenpairs are not computed (*lambda_max, *lambda_small, *vectors_small left
// alone) and lambda_min is only bounded through S^-1's diagonal (1 / lambda_min >= its largest
// entry, S having a unit diagonal).
bool FastCovariance(const Eigen::VectorXd& scale, int count, Eigen::MatrixXd* M, double* lambda_max,
                    Eigen::VectorXd* lambda_small, Eigen::MatrixXd* vectors_small, bool analyse) {
  const int n = static_cast<int>(M->rows());
  const Eigen::MatrixXd& S = *M;
  for (int j = 0; j < n; ++j)
    if (!S.col(j).tail(n - j).allFinite()) return false;
  auto full_rank = [&]() {
    if (!analyse) return true;
    *lambda_max = std::max(*lambda_max, lambda_small->maxCoeff());
    return std::isfinite(*lambda_max) && lambda_small->allFinite() && vectors_small->allFinite() &&
           (*lambda_small)(0) > kRankThreshold * *lambda_max;
  };
  // Nonzeros of S's lower triangle per column, up to the sparse limit.
  const double max_lower = 0.1 * n * static_cast<double>(n) + n;
  Eigen::VectorXi column_nonzeros = Eigen::VectorXi::Zero(n);
  double lower_nonzeros = 0.0;
  for (int j = 0; j < n && lower_nonzeros <= max_lower; ++j) {
    for (int i = j; i < n; ++i) column_nonzeros(j) += S(i, j) != 0.0;
    lower_nonzeros += column_nonzeros(j);
  }
  ScaledOperators op;
  if (lower_nonzeros <= max_lower) {
    Eigen::SparseMatrix<double> S_lower(n, n);
    S_lower.reserve(column_nonzeros);
    for (int j = 0; j < n; ++j)
      for (int i = j; i < n; ++i)
        if (S(i, j) != 0.0) S_lower.insert(i, j) = S(i, j);
    S_lower.makeCompressed();
    Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> llt(S_lower);
    if (llt.info() != Eigen::Success) return false;
    const Eigen::SparseMatrix<double>& L = llt.matrixL().nestedExpression();
    if (TakahashiLayout(L)) {
      op.times = [&S_lower](const Eigen::MatrixXd& X) -> Eigen::MatrixXd {
        return S_lower.selfadjointView<Eigen::Lower>() * X;
      };
      op.solve = [&llt](const Eigen::MatrixXd& X) -> Eigen::MatrixXd { return llt.solve(X); };
      if (analyse) {
        *lambda_max = LargestEigenvalue(op, n);
        SmallestEigenpairs(op, n, count, *lambda_max, lambda_small, vectors_small);
      }
      if (!full_rank()) return false;
      TakahashiInverse(L, M);  // (P S P^T)^-1, P S P^T = L L^T with (P x)(perm(i)) = x(i)
      if (M->allFinite() && (analyse || M->diagonal().maxCoeff() < 1.0 / kRankThreshold)) {
        PermuteAndScale(llt.permutationP().indices(), scale, M);
        return true;
      }
      M->setZero();  // restore S for the caller
      for (int j = 0; j < n; ++j)
        for (Eigen::SparseMatrix<double>::InnerIterator it(S_lower, j); it; ++it)
          (*M)(it.row(), j) = (*M)(j, it.row()) = it.value();
      return false;
    }
  }
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) return false;
  op.times = [&S](const Eigen::MatrixXd& X) -> Eigen::MatrixXd { return S.selfadjointView<Eigen::Lower>() * X; };
  op.solve = [&llt](const Eigen::MatrixXd& X) -> Eigen::MatrixXd { return llt.solve(X); };
  if (analyse) {
    *lambda_max = LargestEigenvalue(op, n);
    SmallestEigenpairs(op, n, count, *lambda_max, lambda_small, vectors_small);
  }
  if (!full_rank()) return false;
  Eigen::MatrixXd S_inv = llt.solve(Eigen::MatrixXd::Identity(n, n));
  if (!S_inv.allFinite() || (!analyse && !(S_inv.diagonal().maxCoeff() < 1.0 / kRankThreshold))) return false;
  S_inv = 0.5 * (S_inv + S_inv.transpose()).eval();
  *M = scale.asDiagonal() * S_inv * scale.asDiagonal();
  return true;
}

// J^T J of the CRS Jacobian's first free_cols columns (the others: constant blocks). Runs of
// consecutive rows with the same columns (the rows of one residual block, and of neighbouring
// blocks on the same parameters) are gathered into a dense block G, whose G^T G is one small
// product added once per run instead of once per row.
Eigen::MatrixXd NormalMatrix(const ceres::CRSMatrix& crs, int free_cols) {
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(free_cols, free_cols);
  constexpr int kMaxRun = 256;
  std::vector<int> positions, columns;  // within a row: offsets of the free columns, their columns
  Eigen::MatrixXd G;
  int r = 0;
  while (r < crs.num_rows) {
    const int begin = crs.rows[r], length = crs.rows[r + 1] - begin;
    int end = r + 1;
    while (end < crs.num_rows && end - r < kMaxRun && crs.rows[end + 1] - crs.rows[end] == length &&
           std::equal(crs.cols.begin() + begin, crs.cols.begin() + begin + length,
                      crs.cols.begin() + crs.rows[end]))
      ++end;
    positions.clear();
    columns.clear();
    for (int a = 0; a < length; ++a)
      if (crs.cols[begin + a] < free_cols) {
        positions.push_back(a);
        columns.push_back(crs.cols[begin + a]);
      }
    const int k = static_cast<int>(columns.size());
    if (k > 0) {
      G.resize(end - r, k);
      for (int row = r; row < end; ++row)
        for (int a = 0; a < k; ++a) G(row - r, a) = crs.values[crs.rows[row] + positions[a]];
      Eigen::MatrixXd H = Eigen::MatrixXd::Zero(k, k);
      H.selfadjointView<Eigen::Lower>().rankUpdate(G.transpose());  // lower triangle of G^T G
      for (int b = 0; b < k; ++b) {
        JtJ(columns[b], columns[b]) += H(b, b);
        for (int a = b + 1; a < k; ++a) {  // both triangles from the one value: JtJ stays symmetric
          JtJ(columns[a], columns[b]) += H(a, b);
          JtJ(columns[b], columns[a]) += H(a, b);
        }
      }
    }
    r = end;
  }
  return JtJ;
}

}  // namespace

bool EvaluateTangentJacobian(ceres::Problem* problem, const std::vector<double*>& blocks,
                             const std::vector<ceres::ResidualBlockId>& residual_blocks,
                             std::vector<double>* residuals, ceres::CRSMatrix* jacobian) {
  struct Column {
    int first = 0, tangent = 0, ambient = 0;
    const ceres::Manifold* manifold = nullptr;
  };
  std::unordered_map<const double*, Column> columns;
  int num_cols = 0;
  for (double* b : blocks) {
    if (problem->IsParameterBlockConstant(b))
      throw InputError("EvaluateTangentJacobian: a constant parameter block among the columns");
    Column c;
    c.first = num_cols;
    c.tangent = problem->ParameterBlockTangentSize(b);
    c.ambient = problem->ParameterBlockSize(b);
    c.manifold = problem->GetManifold(b);
    if (!columns.emplace(b, c).second) throw InputError("EvaluateTangentJacobian: a parameter block listed twice");
    num_cols += c.tangent;
  }
  // The rows and the nonzeros first, so that the matrix is allocated once.
  std::vector<std::vector<double*>> params(residual_blocks.size());
  size_t num_rows = 0, nonzeros = 0;
  for (size_t k = 0; k < residual_blocks.size(); ++k) {
    problem->GetParameterBlocksForResidualBlock(residual_blocks[k], &params[k]);
    const size_t m = static_cast<size_t>(problem->GetCostFunctionForResidualBlock(residual_blocks[k])->num_residuals());
    size_t width = 0;
    for (const double* b : params[k]) {
      const auto it = columns.find(b);
      if (it != columns.end()) width += static_cast<size_t>(it->second.tangent);
    }
    num_rows += m;
    nonzeros += m * width;
  }
  jacobian->num_rows = static_cast<int>(num_rows);
  jacobian->num_cols = num_cols;
  jacobian->rows.assign(num_rows + 1, 0);
  jacobian->cols.resize(nonzeros);
  jacobian->values.resize(nonzeros);
  residuals->resize(num_rows);
  std::vector<std::vector<double>> ambient;  // per parameter block of a residual: rows x ambient
  std::vector<double*> jac_ptrs;
  struct Listed {
    int first = 0;                  // the block's first column
    size_t index = 0;               // its position in the residual block's parameters
    const Column* column = nullptr;
    bool operator<(const Listed& o) const { return first < o.first; }
  };
  std::vector<Listed> order;  // the residual block's listed parameters, by column
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> tangent;
  std::vector<double> plus;
  size_t row = 0, nz = 0;
  for (size_t k = 0; k < residual_blocks.size(); ++k) {
    const ceres::CostFunction* cost = problem->GetCostFunctionForResidualBlock(residual_blocks[k]);
    const int m = cost->num_residuals();
    const std::vector<double*>& p = params[k];
    ambient.resize(p.size());
    jac_ptrs.assign(p.size(), nullptr);
    order.clear();
    for (size_t i = 0; i < p.size(); ++i) {
      const auto it = columns.find(p[i]);
      if (it == columns.end()) continue;
      ambient[i].resize(static_cast<size_t>(m) * static_cast<size_t>(it->second.ambient));
      jac_ptrs[i] = ambient[i].data();
      order.push_back({it->second.first, i, &it->second});
    }
    std::sort(order.begin(), order.end());
    double* r = residuals->data() + row;
    if (!cost->Evaluate(p.data(), r, order.empty() ? nullptr : jac_ptrs.data())) return false;
    for (int a = 0; a < m; ++a)
      if (!std::isfinite(r[a])) return false;
    // Each listed block's Jacobian in its tangent space.
    tangent.resize(order.size());
    for (size_t o = 0; o < order.size(); ++o) {
      const size_t i = order[o].index;
      const Column& c = *order[o].column;
      const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(
          ambient[i].data(), m, c.ambient);
      if (c.manifold == nullptr) {
        tangent[o] = J;
      } else {
        plus.resize(static_cast<size_t>(c.ambient) * static_cast<size_t>(c.tangent));
        if (!c.manifold->PlusJacobian(p[i], plus.data())) return false;
        tangent[o].noalias() =
            J * Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
                    plus.data(), c.ambient, c.tangent);
      }
      if (!tangent[o].allFinite()) return false;
    }
    if (const ceres::LossFunction* loss = problem->GetLossFunctionForResidualBlock(residual_blocks[k])) {
      Eigen::Map<Eigen::VectorXd> rv(r, m);
      const double sq_norm = rv.squaredNorm();
      double rho[3];
      loss->Evaluate(sq_norm, rho);
      const double sqrt_rho1 = std::sqrt(rho[1]);
      double residual_scaling = sqrt_rho1, alpha_sq_norm = 0.0;
      if (sq_norm != 0.0 && rho[2] > 0.0) {
        const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * sq_norm * rho[2] / rho[1]);
        residual_scaling = sqrt_rho1 / (1.0 - alpha);
        alpha_sq_norm = alpha / sq_norm;
      }
      for (auto& T : tangent) {
        if (alpha_sq_norm == 0.0) T *= sqrt_rho1;
        else T = sqrt_rho1 * (T - alpha_sq_norm * rv * (rv.transpose() * T));
      }
      rv *= residual_scaling;
      if (!rv.allFinite()) return false;
    }
    for (int a = 0; a < m; ++a, ++row) {
      for (size_t o = 0; o < order.size(); ++o) {
        const Column& c = *order[o].column;
        for (int t = 0; t < c.tangent; ++t, ++nz) {
          jacobian->cols[nz] = c.first + t;
          jacobian->values[nz] = tangent[o](a, t);
        }
      }
      jacobian->rows[row + 1] = static_cast<int>(nz);
    }
  }
  return true;
}

Eigen::MatrixXd TangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                  const std::vector<double*>& constant_blocks,
                                  const std::vector<std::string>& names, Observability* observability,
                                  EvaluatedRows* rows) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  int free_cols = 0;
  for (double* b : blocks) free_cols += problem->ParameterBlockTangentSize(b);
  for (double* b : constant_blocks)
    if (problem->HasParameterBlock(b)) eo.parameter_blocks.push_back(b);
  eo.apply_loss_function = true;
  ceres::CRSMatrix local;
  ceres::CRSMatrix& crs = rows ? rows->jacobian : local;
  if (rows) {
    problem->GetResidualBlocks(&rows->blocks);
    rows->first_row.clear();
    int row = 0;
    for (ceres::ResidualBlockId id : rows->blocks) {
      rows->first_row.push_back(row);
      row += problem->GetCostFunctionForResidualBlock(id)->num_residuals();
    }
  }
  // With only free blocks, our own evaluation (the same values in half the memory); with constant
  // ones listed (their columns zero), Ceres's.
  bool evaluated;
  if (eo.parameter_blocks.size() == blocks.size()) {
    std::vector<ceres::ResidualBlockId> all_blocks;
    if (!rows) problem->GetResidualBlocks(&all_blocks);
    std::vector<double> unused_residuals;
    evaluated = EvaluateTangentJacobian(problem, blocks, rows ? rows->blocks : all_blocks,
                                        rows ? &rows->residuals : &unused_residuals, &crs);
  } else {
    evaluated = problem->Evaluate(eo, nullptr, rows ? &rows->residuals : nullptr, nullptr, &crs);
  }
  if (!evaluated)
    throw ComputationError("covariance: the Jacobian at the solution is not finite (a residual or derivative is NaN "
                           "or infinite)");
  Eigen::MatrixXd M = NormalMatrix(crs, free_cols);  // J^T J, then S, then the covariance
  Observability unused;
  const bool analyse = observability != nullptr;
  if (!analyse) observability = &unused;
  observability->tangent_size = free_cols;
  observability->weakest.clear();
  if (free_cols == 0) {
    observability->rank = 0;
    observability->condition = 0.0;
    return M;
  }
  const Eigen::VectorXd scale = M.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  for (int j = 0; j < free_cols; ++j)
    for (int i = 0; i < free_cols; ++i) M(i, j) = scale(i) * M(i, j) * scale(j);  // S = D J^T J D
  const Eigen::MatrixXd& S = M;
  const int weakest = std::min(3, free_cols);

  // Fast path: S positive definite (the usual case), no full eigendecomposition.
  {
    double lmax = 0.0;
    Eigen::VectorXd lambda;
    Eigen::MatrixXd vectors;
    if (FastCovariance(scale, weakest, &M, &lmax, &lambda, &vectors, analyse)) {
      observability->rank = free_cols;
      if (!analyse) return M;
      observability->condition = lmax / std::max(lambda(0), 1e-300);
      for (int i = 0; i < weakest; ++i)
        observability->weakest.push_back(WeakDirectionText(lambda(i), vectors.col(i), names));
      return M;
    }
  }

  // Rank deficient or not positive definite: eigendecomposition and pseudo-inverse.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double lmax = lambda.maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(free_cols);
  int rank = 0;
  for (int i = 0; i < free_cols; ++i) {
    if (lambda(i) > kRankThreshold * lmax) {
      inv(i) = 1.0 / lambda(i);
      ++rank;
    }
  }
  observability->rank = rank;
  observability->condition = lmax / std::max(lambda.minCoeff(), 1e-300);
  for (int i = 0; i < weakest; ++i)  // eigenvalues ascend: weakest first
    observability->weakest.push_back(WeakDirectionText(lambda(i), eig.eigenvectors().col(i), names));
  return scale.asDiagonal() * eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() *
         scale.asDiagonal();
}

double SelectedCovariance::operator()(int a, int b) const {
  const int n = size();
  if (!ok_ || a < 0 || b < 0 || a >= n || b >= n)
    throw ComputationError("selected covariance: entry (" + std::to_string(a) + ", " + std::to_string(b) +
                           ") outside the " + std::to_string(n) + " columns");
  int i = perm_(a), j = perm_(b);
  if (i < j) std::swap(i, j);
  const auto first = inner_.begin() + outer_[static_cast<size_t>(j)];
  const auto last = inner_.begin() + outer_[static_cast<size_t>(j) + 1];
  const auto it = std::lower_bound(first, last, i);
  if (it == last || *it != i)
    throw ComputationError("selected covariance: entry (" + std::to_string(a) + ", " + std::to_string(b) +
                           ") is not on the factor's pattern");
  return scale_(a) * scale_(b) * value_[static_cast<size_t>(it - inner_.begin())];
}

SelectedCovariance SelectedTangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks) {
  SelectedCovariance out;
  int n = 0;
  for (double* b : blocks) n += problem->ParameterBlockTangentSize(b);
  if (n == 0) return out;
  ceres::CRSMatrix crs;
  std::vector<ceres::ResidualBlockId> residual_blocks;
  problem->GetResidualBlocks(&residual_blocks);
  std::vector<double> residuals;
  if (!EvaluateTangentJacobian(problem, blocks, residual_blocks, &residuals, &crs)) return out;  // not ok: non-finite rows
  const Eigen::MatrixXd M = NormalMatrix(crs, n);
  out.scale_ = M.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  // S's lower triangle, sparse, on the Jacobian's structure: every pair of columns a row holds,
  // stored even where its value is 0 (two derivatives whose product underflows: a negligible
  // torque's log offset and scale), so that the factor's pattern has it.
  std::vector<char> pair(static_cast<size_t>(n) * static_cast<size_t>(n), 0);  // (i, j), i >= j
  std::vector<int> cols, previous;
  for (int r = 0; r < crs.num_rows; ++r) {
    cols.clear();
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k)
      if (crs.cols[k] < n) cols.push_back(crs.cols[k]);
    if (cols == previous) continue;  // the rows of one block share their columns
    for (int a : cols)
      for (int b : cols)
        if (a >= b) pair[static_cast<size_t>(b) * n + static_cast<size_t>(a)] = 1;
    previous.swap(cols);
  }
  Eigen::VectorXi column_nonzeros = Eigen::VectorXi::Zero(n);
  double lower_nonzeros = 0.0;
  for (int j = 0; j < n; ++j) {
    if (!M.col(j).tail(n - j).allFinite()) return out;
    pair[static_cast<size_t>(j) * n + static_cast<size_t>(j)] = 1;
    for (int i = j; i < n; ++i) column_nonzeros(j) += pair[static_cast<size_t>(j) * n + static_cast<size_t>(i)];
    lower_nonzeros += column_nonzeros(j);
  }
  if (lower_nonzeros > 0.1 * n * static_cast<double>(n) + n) return out;
  Eigen::SparseMatrix<double> S_lower(n, n);
  S_lower.reserve(column_nonzeros);
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i)
      if (pair[static_cast<size_t>(j) * n + static_cast<size_t>(i)])
        S_lower.insert(i, j) = out.scale_(i) * M(i, j) * out.scale_(j);
  S_lower.makeCompressed();
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> llt(S_lower);
  if (llt.info() != Eigen::Success) return out;
  const Eigen::SparseMatrix<double>& L = llt.matrixL().nestedExpression();
  if (!TakahashiLayout(L)) return out;
  out.perm_ = llt.permutationP().indices();
  // The pattern with each column's rows sorted (the diagonal first), L's values along.
  out.outer_.assign(L.outerIndexPtr(), L.outerIndexPtr() + n + 1);
  out.inner_.resize(static_cast<size_t>(out.outer_.back()));
  std::vector<double> l(out.inner_.size());
  {
    std::vector<std::pair<int, double>> col;
    for (int j = 0; j < n; ++j) {
      col.clear();
      for (int q = L.outerIndexPtr()[j]; q < L.outerIndexPtr()[j + 1]; ++q)
        col.emplace_back(L.innerIndexPtr()[q], L.valuePtr()[q]);
      std::sort(col.begin(), col.end());
      for (size_t k = 0; k < col.size(); ++k) {
        out.inner_[static_cast<size_t>(out.outer_[j]) + k] = col[k].first;
        l[static_cast<size_t>(out.outer_[j]) + k] = col[k].second;
      }
    }
  }
  // Z = (L L^T)^-1 on the pattern, columns from the last: with r the rows below j of column j,
  //   Z(r, j) = -Z(r, r) L(r, j) / L(j, j),  Z(j, j) = (1 / L(j, j) - L(r, j)^T Z(r, j)) / L(j, j),
  // where Z(r, r) is on the pattern (the factor's pattern is chordal) and already found.
  out.value_.assign(out.inner_.size(), 0.0);
  std::vector<int> slot(static_cast<size_t>(n), -1);  // row -> position in the column being gathered
  Eigen::MatrixXd Zrr;
  Eigen::VectorXd lr, zr;
  for (int j = n - 1; j >= 0; --j) {
    const int begin = out.outer_[j] + 1, end = out.outer_[j + 1], m = end - begin;
    const double ljj = l[static_cast<size_t>(begin - 1)];
    lr.resize(m);
    Zrr.resize(m, m);
    for (int p = 0; p < m; ++p) {
      lr(p) = l[static_cast<size_t>(begin + p)];
      slot[static_cast<size_t>(out.inner_[static_cast<size_t>(begin + p)])] = p;
    }
    for (int q = 0; q < m; ++q) {  // column k = r_q of Z: its rows below k that are in r
      const int k = out.inner_[static_cast<size_t>(begin + q)];
      Zrr(q, q) = out.value_[static_cast<size_t>(out.outer_[k])];
      for (int t = out.outer_[k] + 1; t < out.outer_[k + 1]; ++t) {
        const int p = slot[static_cast<size_t>(out.inner_[static_cast<size_t>(t)])];
        if (p >= 0) Zrr(p, q) = Zrr(q, p) = out.value_[static_cast<size_t>(t)];
      }
    }
    for (int p = 0; p < m; ++p) slot[static_cast<size_t>(out.inner_[static_cast<size_t>(begin + p)])] = -1;
    zr = -(Zrr * lr) / ljj;
    for (int p = 0; p < m; ++p) out.value_[static_cast<size_t>(begin + p)] = zr(p);
    const double zjj = (1.0 / ljj - lr.dot(zr)) / ljj;
    if (!std::isfinite(zjj) || !(zjj < 1.0 / kRankThreshold)) return out;  // near-singular: not ok
    out.value_[static_cast<size_t>(begin - 1)] = zjj;
  }
  out.ok_ = true;
  return out;
}

std::vector<Eigen::MatrixXd> ClusterRobustCovariance(const EvaluatedRows& ev, const Eigen::MatrixXd& cov,
                                                     const RobustRows& rows,
                                                     const std::vector<std::vector<int>>& column_sets) {
  const int free_cols = static_cast<int>(cov.rows());
  const ceres::CRSMatrix& J = ev.jacobian;
  std::unordered_map<ceres::ResidualBlockId, size_t> index;
  for (size_t b = 0; b < ev.blocks.size(); ++b) index[ev.blocks[b]] = b;
  const auto find = [&](ceres::ResidualBlockId id) {
    const auto it = index.find(id);
    if (it == index.end()) throw ComputationError("cluster-robust covariance: a residual block not evaluated");
    return it->second;
  };
  const auto end_row = [&](size_t b) { return b + 1 < ev.blocks.size() ? ev.first_row[b + 1] : J.num_rows; };

  // Clustered rows: the scores g_B = J_B^T r_B, as the rows of G^T (clusters x free_cols).
  std::vector<char> in_cluster(ev.blocks.size(), 0);
  std::vector<Eigen::Triplet<double>> g;
  Eigen::VectorXd acc = Eigen::VectorXd::Zero(free_cols);
  std::vector<int> touched;
  std::vector<char> mark(static_cast<size_t>(free_cols), 0);
  size_t clustered_rows = 0;
  for (ceres::ResidualBlockId id : rows.clustered) {
    const size_t b = find(id);
    in_cluster[b] = 1;
    clustered_rows += static_cast<size_t>(end_row(b) - ev.first_row[b]);
  }
  if (clustered_rows != rows.cluster_of_row.size())
    throw ComputationError("cluster-robust covariance: " + std::to_string(clustered_rows) + " rows, " +
                           std::to_string(rows.cluster_of_row.size()) + " cluster labels");
  size_t label = 0;
  const auto flush = [&](int cluster) {
    for (int c : touched) {
      g.emplace_back(c, cluster, acc(c));
      acc(c) = 0.0;
      mark[static_cast<size_t>(c)] = 0;
    }
    touched.clear();
  };
  for (ceres::ResidualBlockId id : rows.clustered) {
    const size_t b = find(id);
    for (int row = ev.first_row[b]; row < end_row(b); ++row, ++label) {
      const int cluster = rows.cluster_of_row[label];
      if (label > 0 && cluster != rows.cluster_of_row[label - 1]) flush(rows.cluster_of_row[label - 1]);
      const double r = ev.residuals[static_cast<size_t>(row)];
      for (int k = J.rows[row]; k < J.rows[row + 1]; ++k) {
        const int c = J.cols[k];
        if (c >= free_cols) continue;
        if (!mark[static_cast<size_t>(c)]) {
          mark[static_cast<size_t>(c)] = 1;
          touched.push_back(c);
        }
        acc(c) += J.values[k] * r;
      }
    }
  }
  const int clusters = rows.cluster_of_row.empty() ? 0 : rows.cluster_of_row.back() + 1;
  if (!rows.cluster_of_row.empty()) flush(rows.cluster_of_row.back());

  // Every other block's rows with their information as stated, but the exact ones (zero for
  // the truth: no error enters through them), as more columns after the scores: U =
  // [g_1 .. g_clusters, j_1^T .. j_stated^T] (free_cols x (clusters + stated)), so that
  // C M C = (C U)(C U)^T.
  std::vector<int> skip(ev.blocks.size(), 0);
  for (const auto& [id, k] : rows.exact) skip[find(id)] = k;
  int stated_rows = 0;
  for (size_t b = 0; b < ev.blocks.size(); ++b) {
    if (in_cluster[b]) continue;
    for (int row = ev.first_row[b] + skip[b]; row < end_row(b); ++row, ++stated_rows)
      for (int k = J.rows[row]; k < J.rows[row + 1]; ++k)
        if (J.cols[k] < free_cols) g.emplace_back(J.cols[k], clusters + stated_rows, J.values[k]);
  }
  Eigen::SparseMatrix<double> U(free_cols, clusters + stated_rows);
  U.setFromTriplets(g.begin(), g.end());
  // C U column by column (contiguous columns of C; the rows (C g_B)^T of the transposed product
  // had taken 3x as long on a whole-window problem), in chunks of kChunk columns (the whole of
  // it is 1330 x 4355 on a whole flight), each set's rows gathered from the chunk while it is
  // in cache and added to the set's C M C (C U whole, then each set's rows gathered from it,
  // strided: 0.15 s of seed 1's run, now 0.06 s; U^T C as one product: 0.12 s).
  constexpr Eigen::Index kChunk = 128;
  std::vector<Eigen::MatrixXd> out;
  out.reserve(column_sets.size());
  for (const std::vector<int>& S : column_sets)
    out.push_back(Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(S.size()), static_cast<Eigen::Index>(S.size())));
  Eigen::MatrixXd CU, CU_S;
  for (Eigen::Index k0 = 0; k0 < U.cols(); k0 += kChunk) {
    const Eigen::Index w = std::min(kChunk, U.cols() - k0);
    CU.noalias() = cov * U.middleCols(k0, w);
    for (size_t s = 0; s < column_sets.size(); ++s) {
      CU_S = CU(column_sets[s], Eigen::all);
      out[s].selfadjointView<Eigen::Lower>().rankUpdate(CU_S);
    }
  }
  for (Eigen::MatrixXd& block : out) block = Eigen::MatrixXd(block.selfadjointView<Eigen::Lower>());
  return out;
}

Eigen::Vector3d SignalRmsV(const FitData& data) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  double n = 0.0;
  for (const FitSample& f : data.mag) {
    if (!(f.s.weight > 0.0)) continue;
    sum += f.lowpassed_V;
    sum2 += f.lowpassed_V.cwiseProduct(f.lowpassed_V);
    n += 1.0;
  }
  if (n < 1.0) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = sum / n;
  return (sum2 / n - mean.cwiseProduct(mean)).cwiseMax(0.0).cwiseSqrt();
}

}  // namespace spinaxis::joint_detail
