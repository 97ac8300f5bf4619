// \brief LSQMAG (report section 2.5, Figure 23): per-axis gains sqrt(A_i) and offsets alpha_i of
// the
//        magnetometers from the theoretical field magnitude, by a grid search over alpha with the
//        A_i from 3x3 normal equations; plus a continuous refinement of alpha (kept separate).
//
// Model (section 2.5):   H^2 = A1 (X + a1)^2 + A2 (Y + a2)^2 + A3 (Z + a3)^2
//   X, Y, Z [mG]: vendor-calibrated outputs; H [mG]: theoretical |field| at each sample (input);
//   a_i = alpha_i [mG]: offsets; A_i [-]: squared gains. The corrected components are
//   sqrt(A_i) (X_i + alpha_i).
// For each trial alpha, A minimises I = sum_k [H_k^2 - sum_i A_i u_ik^2]^2 with u_ik = X_ik + a_i:
//   dI/dA_i = 0  <=>  N A = r,   N_ij = sum_k u_ik^2 u_jk^2,   r_i = sum_k H_k^2 u_ik^2.
// The trial's score is the report's RMS between the theoretical and the corrected total field,
//   RMS = sqrt( mean_k (H_k - M_k)^2 ),   M_k = sqrt(sum_i A_i u_ik^2).
// The least RMS over the grid gives the result.
//
// O(1) trials (LsqmagPowerSums): with phi = [1, X, X^2, Y, Y^2, Z, Z^2] (one sample's monomials),
// u_i^2 = c_i(a)^T phi where c_i has a_i^2 at the "1" slot, 2 a_i at the X_i slot and 1 at the
// X_i^2 slot. So with the 7x7 power-sum matrix G = sum_k phi_k phi_k^T and g = sum_k H_k^2 phi_k,
//   N = C^T G C,  r = C^T g,  I = sum H^4 - 2 A.r + A^T N A,   C = [c_1 c_2 c_3] (7x3),
// all independent of the number of samples once G, g are summed (one O(N) pass). The RMS of
// |H| - M needs a square root per sample; its O(1) form uses H - M = (H^2 - M^2)/(H + M) ~
// (H^2 - M^2) / (2H), i.e. the same algebra with weights 1/(4 H^2) (second-order accurate in
// (H-M)/H). The fast grid search ranks the trials by that and rescores the best few exactly.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

namespace spinaxis {

/// The correction found by LSQMAG: corrected_i = sqrt_gain_i * (raw_i + offset_i).
struct LsqmagCorrection {
  Eigen::Vector3d sqrt_gain = Eigen::Vector3d::Ones();  ///< sqrt(A_i) [-], X, Y, Z
  Eigen::Vector3d offset_mG = Eigen::Vector3d::Zero();  ///< alpha_i [mG], X, Y, Z
  /// sqrt_gain_axis * (raw_mG + offset_axis) [mG] for every sample of one axis (0 = X, 1 = Y, 2 =
  /// Z). Throws InputError for an axis outside 0..2.
  std::vector<double> Apply(int axis, const std::vector<double>& raw_mG) const;
};

/// The iteration grid of alpha: per axis, alpha = min + k step for k = 0, 1, ... while <= max
/// (+1e-9 step of slack). An axis with min == max is held fixed (its step is ignored).
struct LsqmagGrid {
  Eigen::Vector3d alpha_min_mG = Eigen::Vector3d::Zero();   ///< [mG]
  Eigen::Vector3d alpha_max_mG = Eigen::Vector3d::Zero();   ///< [mG], >= min
  Eigen::Vector3d alpha_step_mG = Eigen::Vector3d::Ones();  ///< [mG], > 0 where min < max
  /// Throws InputError unless every value is finite, max >= min, step > 0 where max > min, and the
  /// grid has at most 5e7 points.
  void Check() const;
  /// Number of grid values on `axis` (0..2).
  size_t CountOnAxis(int axis) const;
  /// Total number of trials (product over the axes).
  size_t Count() const;
  /// The k-th value [mG] on `axis`.
  double ValueOnAxis(int axis, size_t k) const;
};

/// How trials are scored in the grid search.
enum class LsqmagScoring {
  /// Each trial O(1): normal equations from power sums, RMS linearised (weights 1/(4 H^2)); the
  /// `rescore_best` trials with the least linearised RMS are then rescored exactly (O(N) each) and
  /// the least exact RMS wins. Default.
  kFast,
  /// Each trial O(N): normal equations summed sample by sample and the exact RMS (the reference).
  kExact,
};

/// Options of LsqmagGridSearch.
struct LsqmagOptions {
  LsqmagGrid grid;
  LsqmagScoring scoring = LsqmagScoring::kFast;
  size_t rescore_best = 64;  ///< kFast: trials rescored exactly, >= 1
  bool keep_trials = false;  ///< fill LsqmagResult::trials with every trial (the report's table)
  /// A trial is singular when the determinant of N scaled to unit diagonal
  /// (det(D^-1/2 N D^-1/2), D = diag(N), in [0, 1]) is below this, or a diagonal is not > 0.
  double singular_tolerance = 1e-12;
  /// Throws InputError for a bad grid, rescore_best == 0 or a tolerance outside (0, 1).
  void Check() const;
};

/// One trial of the grid.
struct LsqmagTrial {
  Eigen::Vector3d alpha_mG = Eigen::Vector3d::Zero();  ///< [mG]
  Eigen::Vector3d A = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  ///< [-]
  double rms_mG =
      std::numeric_limits<double>::quiet_NaN();  ///< exact RMS [mG], NaN if not computed
  double rms_linearised_mG = std::numeric_limits<double>::quiet_NaN();  ///< kFast score [mG]
  double scaled_determinant = 0.0;  ///< det of N scaled to unit diagonal
  bool singular = false;            ///< vanishing determinant: no A for this alpha
  bool nonpositive_gain = false;    ///< some A_i <= 0: no real sqrt(A_i), trial not eligible
};

/// Result of the grid search or of the refinement.
struct LsqmagResult {
  LsqmagCorrection correction;                  ///< sqrt(A_i) and alpha_i of the least RMS
  Eigen::Vector3d A = Eigen::Vector3d::Zero();  ///< A_i [-] (= sqrt_gain^2)
  double rms_mG = 0.0;                          ///< exact RMS of H - M at the optimum [mG]
  double rms_h2_mG2 = 0.0;  ///< sqrt(I / n): RMS of H^2 - M^2 at the optimum [mG^2]
  size_t n_samples = 0;
  size_t n_trials = 0;       ///< trials evaluated (grid size; objective evaluations for Refine)
  size_t n_singular = 0;     ///< trials with a vanishing determinant
  size_t n_nonpositive = 0;  ///< trials with some A_i <= 0
  bool optimum_on_grid_edge = false;  ///< the best alpha is on the edge of a free grid axis
  std::vector<LsqmagTrial> trials;    ///< every trial, grid order (axis 0 fastest), if asked
};

/// Normal equations of one trial.
struct LsqmagNormalEquations {
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();  ///< N_ij = sum u_i^2 u_j^2 [mG^4]
  Eigen::Vector3d r = Eigen::Vector3d::Zero();  ///< r_i = sum H^2 u_i^2 [mG^4]
  double sum_h4 = 0.0;                          ///< sum H^4 [mG^4]
  size_t n = 0;                                 ///< samples
  /// I(A) = sum [H^2 - sum A_i u_i^2]^2 = sum_h4 - 2 A.r + A^T N A [mG^4].
  double Objective(const Eigen::Vector3d& A) const {
    return sum_h4 - 2.0 * A.dot(r) + A.dot(N * A);
  }
};

/// Solution of the normal equations.
struct LsqmagSolution {
  Eigen::Vector3d A = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double scaled_determinant = 0.0;  ///< det(D^-1/2 N D^-1/2) in [0, 1]
  bool singular = true;             ///< scaled determinant < tolerance (or a diagonal <= 0)
};

/// Solves N A = r unless singular (then A is NaN and singular = true). Never throws.
LsqmagSolution SolveLsqmagNormalEquations(const LsqmagNormalEquations& equations,
                                          double singular_tolerance = 1e-12);

/// The one-pass power sums: G = sum phi phi^T, g = sum H^2 phi, and the 1/(4H^2)-weighted ones.
class LsqmagPowerSums {
 public:
  /// x, y, z [mG] vendor-calibrated components, h [mG] theoretical magnitudes (> 0), all the same
  /// length >= 3 and finite. Throws InputError otherwise (naming the first bad sample).
  LsqmagPowerSums(const std::vector<double>& x_mG, const std::vector<double>& y_mG,
                  const std::vector<double>& z_mG, const std::vector<double>& h_mG);
  /// Normal equations at alpha [mG], O(1).
  LsqmagNormalEquations At(const Eigen::Vector3d& alpha_mG) const;
  /// Linearised RMS of H - M [mG] at alpha with gains A, O(1):
  /// sqrt(mean ((H^2 - M^2) / (2H))^2). NaN if the weighted sum comes out negative (rounding).
  double LinearisedRms(const Eigen::Vector3d& alpha_mG, const Eigen::Vector3d& A) const;
  size_t size() const { return n_; }

 private:
  Eigen::Matrix<double, 7, 3> CoefficientMatrix(const Eigen::Vector3d& alpha_mG) const;
  size_t n_ = 0;
  Eigen::Matrix<double, 7, 7> g_phi_phi_;  ///< sum phi phi^T
  Eigen::Matrix<double, 7, 1> g_h2_phi_;   ///< sum H^2 phi
  double sum_h4_ = 0.0;                    ///< sum H^4
  Eigen::Matrix<double, 7, 7> w_phi_phi_;  ///< sum phi phi^T / (4 H^2)
  Eigen::Matrix<double, 7, 1> w_h2_phi_;   ///< sum phi / 4
  double w_sum_h4_ = 0.0;                  ///< sum H^2 / 4
};

/// The same normal equations summed sample by sample, O(N): the reference for LsqmagPowerSums.
/// Same input rules and exceptions as LsqmagPowerSums.
LsqmagNormalEquations LsqmagNormalEquationsDirect(const std::vector<double>& x_mG,
                                                  const std::vector<double>& y_mG,
                                                  const std::vector<double>& z_mG,
                                                  const std::vector<double>& h_mG,
                                                  const Eigen::Vector3d& alpha_mG);

/// Exact RMS [mG] of H - sqrt(sum A_i (X_i + alpha_i)^2) over the samples, O(N). NaN if a corrected
/// squared magnitude is negative (some A_i < 0). Inputs as LsqmagPowerSums (not re-validated).
double LsqmagRms(const std::vector<double>& x_mG, const std::vector<double>& y_mG,
                 const std::vector<double>& z_mG, const std::vector<double>& h_mG,
                 const Eigen::Vector3d& alpha_mG, const Eigen::Vector3d& A);

/// The faithful LSQMAG grid search. Throws InputError for bad inputs or options, ComputationError
/// when no trial is usable (every trial singular or with some A_i <= 0; the message says which,
/// e.g. a channel that is constant zero with its alpha fixed at 0 makes every N singular).
LsqmagResult LsqmagGridSearch(const std::vector<double>& x_mG, const std::vector<double>& y_mG,
                              const std::vector<double>& z_mG, const std::vector<double>& h_mG,
                              const LsqmagOptions& options);

/// Options of LsqmagRefine.
struct LsqmagRefineOptions {
  /// Initial simplex edge per axis [mG]; an axis with 0 is held fixed. Usually the grid steps
  /// (0 on the axes the grid held fixed).
  Eigen::Vector3d initial_step_mG = Eigen::Vector3d::Ones();
  double alpha_tolerance_mG = 1e-4;   ///< stop when the simplex is this small [mG], > 0
  int max_evaluations = 2000;         ///< >= 10
  double singular_tolerance = 1e-12;  ///< as LsqmagOptions
  void Check() const;                 ///< throws InputError for values out of range
};

/// Refinement beside the grid search (not part of the report): Nelder-Mead on alpha, from `start`
/// (usually the grid's best alpha), minimising the same exact RMS with A from the normal equations
/// at each alpha (so only alpha is searched; A stays the report's least-squares A). The result's
/// n_trials is the number of objective evaluations; trials is empty. Throws InputError for bad
/// inputs/options, ComputationError when the objective is not finite at the start.
LsqmagResult LsqmagRefine(const std::vector<double>& x_mG, const std::vector<double>& y_mG,
                          const std::vector<double>& z_mG, const std::vector<double>& h_mG,
                          const Eigen::Vector3d& start_alpha_mG,
                          const LsqmagRefineOptions& options);

/// Initial simplex steps from a grid: the grid steps, 0 where the grid held an axis fixed.
LsqmagRefineOptions RefineOptionsFromGrid(const LsqmagGrid& grid);

}  // namespace spinaxis
