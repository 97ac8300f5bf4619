// \brief Internal to the joint estimator: the preprocessed data every solve of a flight shares
// (estimator/joint_estimator.cc builds it; estimator/joint_dynamic.cc reads it).
#pragma once

#include <chrono>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ceres/ceres.h>

#include "estimator/flight_config.h"
#include "estimator/joint_estimator.h"
#include "estimator/solution_output.h"
#include "models/frames.h"
#include "problems/magnetometer_residual.h"

namespace spinaxis::joint_detail {

using Clock = std::chrono::steady_clock;

inline double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Appends the wall time since the previous mark to a stage list (JointSolution::stage_seconds).
class StageClock {
 public:
  explicit StageClock(std::vector<std::pair<std::string, double>>* out) : out_(out), last_(Clock::now()) {}
  void Mark(const std::string& stage) {
    const Clock::time_point now = Clock::now();
    out_->emplace_back(stage, Seconds(last_, now));
    last_ = now;
  }

 private:
  std::vector<std::pair<std::string, double>>* out_;
  Clock::time_point last_;
};

// One low-passed, decimated magnetometer sample ready for the residual.
struct FitSample {
  MagnetometerResidualSample s;  ///< s.measured: what the residuals compare with [V]
  Eigen::Vector3d lowpassed_V = Eigen::Vector3d::Zero();  ///< the low-passed, decimated sample [V]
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
  size_t spikes = 0;  ///< spikes found in the raw channels and taken out (estimator/signal.h)
  /// The FIR low-pass the magnetometer samples went through (odd length, centred on the
  /// sample; empty: none) on the raw samples spaced raw_dt_s [s].
  std::vector<double> lowpass_kernel;
  double raw_dt_s = 0.0;
};

/// Names of a torque-free piece's tangent columns in covariance order: L.tangent_1/2, then the
/// five motion.* of problems/joint_parameters.h.
const std::vector<std::string>& PieceNames();

/// Names of the calibration's tangent columns in covariance order: bias.c0_x .. c2_z,
/// induced.b1 .. b9, clock_s, lunar_mu_rad.
std::vector<std::string> CalibrationNames();

/// Appends the calibration's values with their 1-sigma from cov, whose column first_col is c0_x
/// (the blocks in CalibrationNames order; those past cov's last column, e.g. no lunar data, are
/// left out).
void AppendCalibrationParameters(const CalibrationBlocks& cal, const Eigen::MatrixXd& cov, int first_col,
                                 std::vector<EstimatedParameter>* parameters);

/// Axis tangent error e = (d_el, cos(el) d_az) [rad] of `axis_N` relative to `ref` (NEU).
Eigen::Vector2d AxisTangentError(const Eigen::Vector3d& axis_N, const ElAz& ref);

/// The attitude row at t [s] for R_NED_B and the 2x2 covariance Pe [rad^2] of its axis error
/// (d_el, cos(el) d_az); sigma_axis = sqrt(trace).
SolutionAttitudeRow AttitudeRowWithAxisCovariance(double t_s, const Eigen::Matrix3d& R_NED_B,
                                                  const Eigen::Matrix2d& Pe);

/// The spread of the fitted magnetometer data, per axis: the RMS about its mean of each used
/// sample's low-passed value [V] (0 without used samples).
Eigen::Vector3d SignalRmsV(const FitData& data);

/// A fit whose magnetometer residuals leave more than this fraction of the data's spread
/// unexplained (|rms| over |SignalRmsV|, norms over the three axes) has not followed the motion:
/// the flights the model follows leave 0.1-0.2%, the failures seen 4-35% (a 6 deg cone; a window
/// of 51-90 s whose torque-free anchor is 27 s of torque).
inline constexpr double kFailedFitSignalFraction = 0.01;
/// True when residuals of rms_v [V per axis] leave more than that of a spread signal_rms_v
/// (SignalRmsV) unexplained, or are not finite.
inline bool LeavesDataUnexplained(const Eigen::Vector3d& rms_v, const Eigen::Vector3d& signal_rms_v) {
  return !(rms_v.norm() <= kFailedFitSignalFraction * signal_rms_v.norm());
}

/// Fills sol's lunar residual statistics (readout out-of-plane RMS, direct-angle RMS, over every
/// readout and direct angle; the counts of those the fit used, o's use_* flags) for the attitude
/// rotation_at(t) [R_NED_B at magnetometer time t] and the calibration's clock and lunar azimuth.
void LunarResidualStatistics(const FitData& data, const std::function<Eigen::Matrix3d(double)>& rotation_at,
                             const CalibrationBlocks& cal, const JointOptions& o, JointSolution* sol);

/// How a solve starts and stops beyond Ceres's tolerances (RunJointSolver).
struct JointSolverControl {
  /// Levenberg-Marquardt's initial trust region radius. A solve from a start near its optimum
  /// (the dynamic stage's global solves) wants it large: at 1e6 its steps were damped along the
  /// near-degenerate direction of the common roll, the magnetometer's roll misalignment, the
  /// clock and the lunar azimuth, and it crept for 10-15 iterations at cost changes of 1e-2 (1e10:
  /// 2-5 iterations, the same solution). From a rough start (the anchor's hypotheses, the
  /// growth) a large radius overshoots: 1e8 made the growth diverge on seed 1.
  double initial_radius = 1e6;
  /// The solve ends at the first accepted step that lowers the cost by less than this, or at a
  /// rejected one whose predicted and actual changes are both below it (0: only Ceres's
  /// tolerances). For the growth's local solves, which the global ones refine: 0.1 (chi^2 0.2)
  /// stopped their 20-iteration creeps, with the same final solution. Such an end is reported as
  /// ceres::CONVERGENCE.
  double min_cost_change = 0.0;
  /// The solve ends at an accepted step after which the next step's cost change, extrapolated
  /// from the last two accepted steps' at their rate (c_k^2 / c_k-1: linear convergence; an upper
  /// bound where the convergence is faster, as Gauss-Newton's near a small-residual optimum), is
  /// below this (0: never): that step and the Jacobian at its end are not worth their time. Also
  /// reported as ceres::CONVERGENCE.
  double min_extrapolated_change = 0.0;
  /// The solve ends at a rejected step whose linear model predicted a decrease below this (0:
  /// never), while the trust region is within 1e-3 of its start (so that the step is the
  /// Gauss-Newton one, and the prediction its Newton decrement): less than that is left to gain,
  /// and the cost is rougher than the model at that level. The dynamic stage's all-sample solves,
  /// on Jacobians from the coarser integration, ended 1/3 of the clean seeds with 3-4 rejected
  /// steps predicting 5e-4 to 5e-3 and finding -1e-3 to -8e-3, each a whole-window cost
  /// evaluation. Also reported as ceres::CONVERGENCE.
  double settled_prediction = 0.0;
  /// The solve ends after `abandon_after` iterations (0: never) if its cost is still above
  /// abandon_cost: a hypothesis far worse than the best one so far (the anchor's branches).
  int abandon_after = 0;
  double abandon_cost = 0.0;
};

/// Levenberg-Marquardt; dense or sparse normal Cholesky; start and stop per `control`.
ceres::Solver::Summary RunJointSolver(ceres::Problem* problem, int max_iterations, bool sparse,
                                      const JointSolverControl& control = {});

/// Gaussian priors on the weakly observable calibration terms (c0 nearly free, c1, c2, b1..b9,
/// the lunar clock and azimuth about the config's), for every calibration block the problem holds.
void AddCalibrationPriors(const JointOptions& o, const FlightConfig& config, CalibrationBlocks* cal,
                          ceres::Problem* problem);

/// The residuals and the tangent-space Jacobian of every residual block (in `residual_blocks`'
/// order, rows consecutive) at the current values, columns those of `blocks` in order (each its
/// tangent size; other parameter blocks held), the loss functions applied as Ceres's
/// Problem::Evaluate applies them (its Corrector: the residual scaled by sqrt(rho') / (1 - alpha)
/// and the Jacobian by sqrt(rho') (I - alpha r r^T / |r|^2), alpha = 1 - sqrt(1 + 2 |r|^2 rho'' /
/// rho') where rho'' > 0, else both by sqrt(rho')), each row's columns ascending. The same values
/// as Problem::Evaluate into a CRSMatrix, without its intermediate matrix and copy (half the
/// memory: 42 MB instead of 84 on a whole flight). False when a cost function fails or a value is
/// not finite; `blocks` must be variable in the problem (InputError otherwise).
bool EvaluateTangentJacobian(ceres::Problem* problem, const std::vector<double*>& blocks,
                             const std::vector<ceres::ResidualBlockId>& residual_blocks,
                             std::vector<double>* residuals, ceres::CRSMatrix* jacobian);

/// Covariance of the free blocks at the current values, from J^T J of the weighted residuals
/// (after the loss functions) in the tangent space, scaled to unit diagonal: by Cholesky (sparse
/// with AMD ordering and the Takahashi inverse when J^T J is sparse, else dense), the largest
/// eigenvalue by Lanczos and the weakest three by block inverse iteration; when the Cholesky fails
/// or the smallest eigenvalue is below 1e-12 x the largest, by the eigendecomposition with those
/// directions left out (pseudo-inverse). `blocks` are the free
/// blocks in column order, `constant_blocks` others the problem holds (evaluated, not in the
/// covariance). names: one per tangent column (for the weakest directions). Fills *observability;
/// nullptr skips the eigen-analysis (rank, condition, weakest directions) where the covariance
/// alone is wanted (a near-singular J^T J still goes the pseudo-inverse's way).
Eigen::MatrixXd TangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                  const std::vector<double*>& constant_blocks,
                                  const std::vector<std::string>& names, Observability* observability,
                                  struct EvaluatedRows* rows = nullptr);

/// The entries of the tangent covariance (J^T J)^-1 on the pattern of J^T J's sparse Cholesky
/// factor (which holds every pair of columns sharing a Jacobian row), by the selected
/// (Takahashi) inverse: for a caller that reads only j P j^T of single rows, as the variance
/// components' redundancies do. Costs about sum_j |L col j|^2 (a few ms on a whole-window dynamic
/// problem, against ~50 ms for the full inverse of its 1328 columns).
class SelectedCovariance {
 public:
  /// False when J^T J was not numerically positive definite, or not sparse enough for the
  /// sparse factor (at most 20% nonzero): the caller takes TangentCovariance instead.
  bool ok() const { return ok_; }
  int size() const { return static_cast<int>(scale_.size()); }
  /// P(a, b) [tangent columns, as TangentCovariance's]; ComputationError for a pair off the
  /// pattern (two columns that share no Jacobian row may still be on it through fill-in).
  double operator()(int a, int b) const;

 private:
  friend SelectedCovariance SelectedTangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks);
  bool ok_ = false;
  Eigen::VectorXi perm_;      // S's column a is column perm_(a) of the factor's P S P^T
  Eigen::VectorXd scale_;     // Jacobi scaling: S = D J^T J D, D = diag(scale_)
  std::vector<int> outer_;    // the factor's pattern (compressed columns, rows sorted ascending,
  std::vector<int> inner_;    // the diagonal first) with (P S P^T)^-1 on it
  std::vector<double> value_;
};

/// SelectedCovariance of `blocks` (all free; residuals after their loss functions).
SelectedCovariance SelectedTangentCovariance(ceres::Problem* problem, const std::vector<double*>& blocks);

/// A problem's weighted residuals and Jacobian (tangent columns, after the loss functions) at
/// its current values, every residual block in the problem's order (GetResidualBlocks), as
/// TangentCovariance evaluated them.
struct EvaluatedRows {
  ceres::CRSMatrix jacobian;
  std::vector<double> residuals;
  std::vector<ceres::ResidualBlockId> blocks;
  std::vector<int> first_row;  ///< of each block in `blocks`
};

/// The rows of a cluster-robust covariance (ClusterRobustCovariance) by kind.
struct RobustRows {
  /// Data blocks, their rows numbered consecutively in this order; cluster_of_row gives each
  /// row's cluster (non-decreasing, from 0).
  std::vector<ceres::ResidualBlockId> clustered;
  std::vector<int> cluster_of_row;
  /// Blocks whose first rows (second: how many) are exact for the truth: a constraint the solver
  /// holds softly (the attitude's continuity at a join), whose residual the truth makes zero, so
  /// that no error enters through them. They shape C but add nothing to M.
  std::vector<std::pair<ceres::ResidualBlockId, int>> exact;
};

/// Cluster-robust ("sandwich") covariance blocks: C M C restricted to each of `column_sets`
/// (tangent columns, as in TangentCovariance), C = `cov` (the model covariance, (J^T J)^-1) with
/// `ev` the rows it was computed from. M = sum_B g_B g_B^T over the clusters (g_B = J_B^T r_B)
/// + J^T J of every other block's rows (their information as stated: priors, process noise)
/// but the exact ones. Where the residuals are white at their stated sigmas, M = J^T J on
/// average and C M C = C; where they are correlated within a cluster, or larger than stated,
/// C M C grows; where their excess lies outside the columns' span it does not count. Throws
/// ComputationError when a block is not in `ev` or the labels do not match the rows.
std::vector<Eigen::MatrixXd> ClusterRobustCovariance(const EvaluatedRows& ev, const Eigen::MatrixXd& cov,
                                                     const RobustRows& rows,
                                                     const std::vector<std::vector<int>>& column_sets);

}  // namespace spinaxis::joint_detail
