// \brief LSQMAG grid search, power sums and refinement (see lsqmag.h for the algebra).
#include "estimator/lsqmag.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <sstream>
#include <utility>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr size_t kMaxGridPoints = 50'000'000;

const char* AxisName(int axis) { return axis == 0 ? "X" : axis == 1 ? "Y" : "Z"; }

/// Validates the four LSQMAG series (same length >= 3, finite, h > 0).
void CheckSeries(const std::vector<double>& x, const std::vector<double>& y,
                 const std::vector<double>& z, const std::vector<double>& h) {
  const size_t n = x.size();
  if (y.size() != n || z.size() != n || h.size() != n) {
    std::ostringstream msg;
    msg << "LSQMAG: the series must have the same length, got X " << x.size() << ", Y " << y.size()
        << ", Z " << z.size() << ", theoretical |H| " << h.size() << " samples";
    throw InputError(msg.str());
  }
  if (n < 3) {
    throw InputError("LSQMAG: needs at least 3 samples to determine A1, A2, A3, got " +
                     std::to_string(n));
  }
  for (size_t k = 0; k < n; ++k) {
    if (!std::isfinite(x[k]) || !std::isfinite(y[k]) || !std::isfinite(z[k])) {
      std::ostringstream msg;
      msg << "LSQMAG: sample " << k << " has a non-finite component (X " << x[k] << ", Y " << y[k]
          << ", Z " << z[k] << " mG); drop flagged or missing samples before the fit";
      throw InputError(msg.str());
    }
    if (!(h[k] > 0.0) || !std::isfinite(h[k])) {
      std::ostringstream msg;
      msg << "LSQMAG: theoretical |H| at sample " << k << " is " << h[k]
          << " mG; it must be finite and > 0";
      throw InputError(msg.str());
    }
  }
}

LsqmagNormalEquations DirectUnchecked(const std::vector<double>& x, const std::vector<double>& y,
                                      const std::vector<double>& z, const std::vector<double>& h,
                                      const Eigen::Vector3d& alpha) {
  LsqmagNormalEquations eq;
  eq.n = x.size();
  for (size_t k = 0; k < eq.n; ++k) {
    const Eigen::Vector3d u(x[k] + alpha(0), y[k] + alpha(1), z[k] + alpha(2));
    const Eigen::Vector3d u2 = u.cwiseProduct(u);
    const double h2 = h[k] * h[k];
    eq.N.noalias() += u2 * u2.transpose();
    eq.r += h2 * u2;
    eq.sum_h4 += h2 * h2;
  }
  return eq;
}

double RmsUnchecked(const std::vector<double>& x, const std::vector<double>& y,
                    const std::vector<double>& z, const std::vector<double>& h,
                    const Eigen::Vector3d& alpha, const Eigen::Vector3d& A) {
  double sum = 0.0;
  const size_t n = x.size();
  for (size_t k = 0; k < n; ++k) {
    const double ux = x[k] + alpha(0), uy = y[k] + alpha(1), uz = z[k] + alpha(2);
    const double m2 = A(0) * ux * ux + A(1) * uy * uy + A(2) * uz * uz;
    if (m2 < 0.0) return kNaN;
    const double e = h[k] - std::sqrt(m2);
    sum += e * e;
  }
  return std::sqrt(sum / static_cast<double>(n));
}

double RmsH2(const LsqmagNormalEquations& eq, const Eigen::Vector3d& A) {
  return std::sqrt(std::max(0.0, eq.Objective(A)) / static_cast<double>(eq.n));
}

}  // namespace

// ---- LsqmagCorrection ----

std::vector<double> LsqmagCorrection::Apply(int axis, const std::vector<double>& raw_mG) const {
  if (axis < 0 || axis > 2) {
    throw InputError("LsqmagCorrection::Apply: axis must be 0 (X), 1 (Y) or 2 (Z), got " +
                     std::to_string(axis));
  }
  std::vector<double> out(raw_mG.size());
  for (size_t k = 0; k < raw_mG.size(); ++k) {
    out[k] = sqrt_gain(axis) * (raw_mG[k] + offset_mG(axis));
  }
  return out;
}

// ---- LsqmagGrid ----

void LsqmagGrid::Check() const {
  for (int i = 0; i < 3; ++i) {
    std::ostringstream where;
    where << "LSQMAG grid, axis " << AxisName(i) << ": ";
    if (!std::isfinite(alpha_min_mG(i)) || !std::isfinite(alpha_max_mG(i)) ||
        !std::isfinite(alpha_step_mG(i))) {
      throw InputError(where.str() + "alpha range and step [mG] must be finite");
    }
    if (alpha_max_mG(i) < alpha_min_mG(i)) {
      std::ostringstream msg;
      msg << where.str() << "alpha max " << alpha_max_mG(i) << " mG is below min "
          << alpha_min_mG(i) << " mG";
      throw InputError(msg.str());
    }
    if (alpha_max_mG(i) > alpha_min_mG(i) && !(alpha_step_mG(i) > 0.0)) {
      std::ostringstream msg;
      msg << where.str() << "alpha step must be > 0 mG for the range [" << alpha_min_mG(i) << ", "
          << alpha_max_mG(i) << "] mG, got " << alpha_step_mG(i);
      throw InputError(msg.str());
    }
  }
  double total = 1.0;
  for (int i = 0; i < 3; ++i) total *= static_cast<double>(CountOnAxis(i));
  if (total > static_cast<double>(kMaxGridPoints)) {
    std::ostringstream msg;
    msg << "LSQMAG grid: " << CountOnAxis(0) << " x " << CountOnAxis(1) << " x " << CountOnAxis(2)
        << " trials exceed the limit of " << kMaxGridPoints
        << "; use coarser steps and LsqmagRefine from the best grid point";
    throw InputError(msg.str());
  }
}

size_t LsqmagGrid::CountOnAxis(int axis) const {
  const double span = alpha_max_mG(axis) - alpha_min_mG(axis);
  if (!(span > 0.0)) return 1;
  const double steps = std::floor(span / alpha_step_mG(axis) + 1e-9);
  if (!(steps < 1e12)) return std::numeric_limits<size_t>::max() / 4;  // Check() rejects it
  return static_cast<size_t>(steps) + 1;
}

size_t LsqmagGrid::Count() const { return CountOnAxis(0) * CountOnAxis(1) * CountOnAxis(2); }

double LsqmagGrid::ValueOnAxis(int axis, size_t k) const {
  if (!(alpha_max_mG(axis) > alpha_min_mG(axis))) return alpha_min_mG(axis);
  return alpha_min_mG(axis) + static_cast<double>(k) * alpha_step_mG(axis);
}

void LsqmagOptions::Check() const {
  grid.Check();
  if (rescore_best == 0) throw InputError("LSQMAG: rescore_best must be >= 1");
  if (!(singular_tolerance > 0.0 && singular_tolerance < 1.0)) {
    throw InputError("LSQMAG: singular_tolerance must be in (0, 1), got " +
                     std::to_string(singular_tolerance));
  }
}

// ---- Normal equations ----

LsqmagSolution SolveLsqmagNormalEquations(const LsqmagNormalEquations& eq,
                                          double singular_tolerance) {
  LsqmagSolution sol;
  const Eigen::Vector3d d = eq.N.diagonal();
  if (!(d.minCoeff() > 0.0) || !d.allFinite()) return sol;  // a column u_i^2 is identically zero
  const Eigen::Vector3d s = d.cwiseSqrt().cwiseInverse();
  const Eigen::Matrix3d scaled = s.asDiagonal() * eq.N * s.asDiagonal();
  sol.scaled_determinant = scaled.determinant();
  if (!(sol.scaled_determinant >= singular_tolerance)) return sol;
  // Solve in the scaled variables: (S N S) (S^-1 A) = S r.
  const Eigen::Vector3d y = scaled.ldlt().solve(s.cwiseProduct(eq.r));
  sol.A = s.cwiseProduct(y);
  sol.singular = !sol.A.allFinite();
  return sol;
}

LsqmagPowerSums::LsqmagPowerSums(const std::vector<double>& x, const std::vector<double>& y,
                                 const std::vector<double>& z, const std::vector<double>& h) {
  CheckSeries(x, y, z, h);
  n_ = x.size();
  g_phi_phi_.setZero();
  g_h2_phi_.setZero();
  w_phi_phi_.setZero();
  w_h2_phi_.setZero();
  for (size_t k = 0; k < n_; ++k) {
    Eigen::Matrix<double, 7, 1> phi;
    phi << 1.0, x[k], x[k] * x[k], y[k], y[k] * y[k], z[k], z[k] * z[k];
    const double h2 = h[k] * h[k];
    const double w = 0.25 / h2;
    g_phi_phi_.noalias() += phi * phi.transpose();
    g_h2_phi_ += h2 * phi;
    sum_h4_ += h2 * h2;
    w_phi_phi_.noalias() += w * (phi * phi.transpose());
    w_h2_phi_ += 0.25 * phi;
    w_sum_h4_ += 0.25 * h2;
  }
}

Eigen::Matrix<double, 7, 3> LsqmagPowerSums::CoefficientMatrix(const Eigen::Vector3d& a) const {
  Eigen::Matrix<double, 7, 3> c = Eigen::Matrix<double, 7, 3>::Zero();
  for (int i = 0; i < 3; ++i) {
    c(0, i) = a(i) * a(i);         // constant slot
    c(1 + 2 * i, i) = 2.0 * a(i);  // X_i slot
    c(2 + 2 * i, i) = 1.0;         // X_i^2 slot
  }
  return c;
}

LsqmagNormalEquations LsqmagPowerSums::At(const Eigen::Vector3d& alpha_mG) const {
  const Eigen::Matrix<double, 7, 3> c = CoefficientMatrix(alpha_mG);
  LsqmagNormalEquations eq;
  eq.N = c.transpose() * g_phi_phi_ * c;
  eq.r = c.transpose() * g_h2_phi_;
  eq.sum_h4 = sum_h4_;
  eq.n = n_;
  return eq;
}

double LsqmagPowerSums::LinearisedRms(const Eigen::Vector3d& alpha_mG,
                                      const Eigen::Vector3d& A) const {
  const Eigen::Matrix<double, 7, 3> c = CoefficientMatrix(alpha_mG);
  const Eigen::Matrix3d nw = c.transpose() * w_phi_phi_ * c;
  const Eigen::Vector3d rw = c.transpose() * w_h2_phi_;
  const double sum = w_sum_h4_ - 2.0 * A.dot(rw) + A.dot(nw * A);
  if (sum < 0.0) return sum > -1e-9 * w_sum_h4_ ? 0.0 : kNaN;
  return std::sqrt(sum / static_cast<double>(n_));
}

LsqmagNormalEquations LsqmagNormalEquationsDirect(const std::vector<double>& x,
                                                  const std::vector<double>& y,
                                                  const std::vector<double>& z,
                                                  const std::vector<double>& h,
                                                  const Eigen::Vector3d& alpha_mG) {
  CheckSeries(x, y, z, h);
  return DirectUnchecked(x, y, z, h, alpha_mG);
}

double LsqmagRms(const std::vector<double>& x, const std::vector<double>& y,
                 const std::vector<double>& z, const std::vector<double>& h,
                 const Eigen::Vector3d& alpha_mG, const Eigen::Vector3d& A) {
  return RmsUnchecked(x, y, z, h, alpha_mG, A);
}

// ---- Grid search ----

LsqmagResult LsqmagGridSearch(const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<double>& z, const std::vector<double>& h,
                              const LsqmagOptions& options) {
  options.Check();
  CheckSeries(x, y, z, h);
  const LsqmagGrid& grid = options.grid;
  const size_t n0 = grid.CountOnAxis(0), n1 = grid.CountOnAxis(1), n2 = grid.CountOnAxis(2);

  LsqmagResult result;
  result.n_samples = x.size();
  result.n_trials = n0 * n1 * n2;
  if (options.keep_trials) result.trials.reserve(result.n_trials);

  const bool fast = options.scoring == LsqmagScoring::kFast;
  std::optional<LsqmagPowerSums> sums;
  if (fast) sums.emplace(x, y, z, h);

  // kFast: the rescore_best least linearised RMS (max-heap on the score); kExact: the best.
  using Scored = std::pair<double, size_t>;  // (score, trial index)
  std::priority_queue<Scored> best_fast;
  double best_exact = kInf;
  size_t best_index = 0;
  Eigen::Vector3d best_A = Eigen::Vector3d::Constant(kNaN);

  size_t index = 0;
  for (size_t k2 = 0; k2 < n2; ++k2) {
    for (size_t k1 = 0; k1 < n1; ++k1) {
      for (size_t k0 = 0; k0 < n0; ++k0, ++index) {
        LsqmagTrial trial;
        trial.alpha_mG = Eigen::Vector3d(grid.ValueOnAxis(0, k0), grid.ValueOnAxis(1, k1),
                                         grid.ValueOnAxis(2, k2));
        const LsqmagNormalEquations eq =
            fast ? sums->At(trial.alpha_mG) : DirectUnchecked(x, y, z, h, trial.alpha_mG);
        const LsqmagSolution sol = SolveLsqmagNormalEquations(eq, options.singular_tolerance);
        trial.scaled_determinant = sol.scaled_determinant;
        trial.singular = sol.singular;
        if (sol.singular) {
          ++result.n_singular;
        } else {
          trial.A = sol.A;
          if (!(sol.A.minCoeff() > 0.0)) {
            trial.nonpositive_gain = true;
            ++result.n_nonpositive;
          } else if (fast) {
            trial.rms_linearised_mG = sums->LinearisedRms(trial.alpha_mG, sol.A);
            if (std::isfinite(trial.rms_linearised_mG)) {
              best_fast.emplace(trial.rms_linearised_mG, index);
              if (best_fast.size() > options.rescore_best) best_fast.pop();
            }
          } else {
            trial.rms_mG = RmsUnchecked(x, y, z, h, trial.alpha_mG, sol.A);
            if (trial.rms_mG < best_exact) {
              best_exact = trial.rms_mG;
              best_index = index;
              best_A = sol.A;
            }
          }
        }
        if (options.keep_trials) result.trials.push_back(trial);
      }
    }
  }

  auto alpha_of = [&](size_t i) {
    return Eigen::Vector3d(grid.ValueOnAxis(0, i % n0), grid.ValueOnAxis(1, (i / n0) % n1),
                           grid.ValueOnAxis(2, i / (n0 * n1)));
  };

  if (fast) {
    while (!best_fast.empty()) {
      const size_t i = best_fast.top().second;
      best_fast.pop();
      const Eigen::Vector3d alpha = alpha_of(i);
      const LsqmagSolution sol =
          SolveLsqmagNormalEquations(sums->At(alpha), options.singular_tolerance);
      const double rms = RmsUnchecked(x, y, z, h, alpha, sol.A);
      if (options.keep_trials) result.trials[i].rms_mG = rms;
      if (rms < best_exact || (rms == best_exact && i < best_index)) {
        best_exact = rms;
        best_index = i;
        best_A = sol.A;
      }
    }
  }

  if (!std::isfinite(best_exact)) {
    std::ostringstream msg;
    msg << "LSQMAG: no usable trial among " << result.n_trials << ": " << result.n_singular
        << " had a vanishing determinant of the normal equations (scaled det < "
        << options.singular_tolerance << ") and " << result.n_nonpositive
        << " gave some A_i <= 0. A channel that is constant (e.g. zero) makes u_i^2 constant or "
           "zero and N singular; check the channels and the alpha grid";
    throw ComputationError(msg.str());
  }

  const Eigen::Vector3d alpha = alpha_of(best_index);
  result.correction.offset_mG = alpha;
  result.correction.sqrt_gain = best_A.cwiseSqrt();
  result.A = best_A;
  result.rms_mG = best_exact;
  result.rms_h2_mG2 = RmsH2(DirectUnchecked(x, y, z, h, alpha), best_A);
  const size_t k[3] = {best_index % n0, (best_index / n0) % n1, best_index / (n0 * n1)};
  const size_t counts[3] = {n0, n1, n2};
  for (int i = 0; i < 3; ++i) {
    if (counts[i] > 1 && (k[i] == 0 || k[i] + 1 == counts[i])) result.optimum_on_grid_edge = true;
  }
  return result;
}

// ---- Refinement ----

void LsqmagRefineOptions::Check() const {
  if (!initial_step_mG.allFinite() || initial_step_mG.minCoeff() < 0.0) {
    throw InputError("LSQMAG refine: initial steps [mG] must be finite and >= 0");
  }
  if (!(alpha_tolerance_mG > 0.0)) {
    throw InputError("LSQMAG refine: alpha_tolerance_mG must be > 0");
  }
  if (max_evaluations < 10) throw InputError("LSQMAG refine: max_evaluations must be >= 10");
  if (!(singular_tolerance > 0.0 && singular_tolerance < 1.0)) {
    throw InputError("LSQMAG refine: singular_tolerance must be in (0, 1)");
  }
}

LsqmagRefineOptions RefineOptionsFromGrid(const LsqmagGrid& grid) {
  LsqmagRefineOptions o;
  for (int i = 0; i < 3; ++i) {
    o.initial_step_mG(i) =
        grid.alpha_max_mG(i) > grid.alpha_min_mG(i) ? grid.alpha_step_mG(i) : 0.0;
  }
  return o;
}

LsqmagResult LsqmagRefine(const std::vector<double>& x, const std::vector<double>& y,
                          const std::vector<double>& z, const std::vector<double>& h,
                          const Eigen::Vector3d& start, const LsqmagRefineOptions& options) {
  options.Check();
  CheckSeries(x, y, z, h);
  if (!start.allFinite()) throw InputError("LSQMAG refine: the start alpha must be finite");
  const LsqmagPowerSums sums(x, y, z, h);

  std::vector<int> free;
  for (int i = 0; i < 3; ++i) {
    if (options.initial_step_mG(i) > 0.0) free.push_back(i);
  }
  const int d = static_cast<int>(free.size());
  size_t evaluations = 0;
  auto alpha_from = [&](const Eigen::VectorXd& p) {
    Eigen::Vector3d a = start;
    for (int j = 0; j < d; ++j) a(free[j]) = p(j);
    return a;
  };
  auto objective = [&](const Eigen::VectorXd& p) {
    ++evaluations;
    const Eigen::Vector3d a = alpha_from(p);
    const LsqmagSolution sol = SolveLsqmagNormalEquations(sums.At(a), options.singular_tolerance);
    if (sol.singular || !(sol.A.minCoeff() > 0.0)) return kInf;
    const double rms = RmsUnchecked(x, y, z, h, a, sol.A);
    return std::isfinite(rms) ? rms : kInf;
  };

  // Nelder-Mead (reflection 1, expansion 2, contraction 1/2, shrink 1/2) on the free axes.
  std::vector<Eigen::VectorXd> simplex(d + 1, Eigen::VectorXd(d));
  std::vector<double> f(d + 1);
  for (int j = 0; j < d; ++j) simplex[0](j) = start(free[j]);
  f[0] = objective(simplex[0]);
  if (!std::isfinite(f[0])) {
    throw ComputationError(
        "LSQMAG refine: the RMS is not defined at the start alpha (singular normal equations or "
        "some A_i <= 0); start from the grid search's best alpha");
  }
  for (int j = 0; j < d; ++j) {
    simplex[j + 1] = simplex[0];
    simplex[j + 1](j) += options.initial_step_mG(free[j]);
    f[j + 1] = objective(simplex[j + 1]);
  }
  std::vector<int> order(d + 1);
  while (d > 0 && static_cast<int>(evaluations) < options.max_evaluations) {
    for (int j = 0; j <= d; ++j) order[j] = j;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return f[a] < f[b]; });
    const int best = order[0], worst = order[d], second = order[d - 1];
    double size = 0.0;
    for (int j = 0; j <= d; ++j) {
      size = std::max(size, (simplex[j] - simplex[best]).cwiseAbs().maxCoeff());
    }
    if (size < options.alpha_tolerance_mG) break;
    Eigen::VectorXd centroid = Eigen::VectorXd::Zero(d);
    for (int j = 0; j <= d; ++j) {
      if (j != worst) centroid += simplex[j];
    }
    centroid /= d;
    const Eigen::VectorXd reflected = centroid + (centroid - simplex[worst]);
    const double f_r = objective(reflected);
    if (f_r < f[best]) {
      const Eigen::VectorXd expanded = centroid + 2.0 * (centroid - simplex[worst]);
      const double f_e = objective(expanded);
      if (f_e < f_r) {
        simplex[worst] = expanded;
        f[worst] = f_e;
      } else {
        simplex[worst] = reflected;
        f[worst] = f_r;
      }
    } else if (f_r < f[second]) {
      simplex[worst] = reflected;
      f[worst] = f_r;
    } else {
      const bool outside = f_r < f[worst];
      const Eigen::VectorXd contracted =
          outside ? Eigen::VectorXd(centroid + 0.5 * (reflected - centroid))
                  : Eigen::VectorXd(centroid + 0.5 * (simplex[worst] - centroid));
      const double f_c = objective(contracted);
      if (f_c < (outside ? f_r : f[worst])) {
        simplex[worst] = contracted;
        f[worst] = f_c;
      } else {
        for (int j = 0; j <= d; ++j) {
          if (j == best) continue;
          simplex[j] = simplex[best] + 0.5 * (simplex[j] - simplex[best]);
          f[j] = objective(simplex[j]);
        }
      }
    }
  }
  const int best = static_cast<int>(std::min_element(f.begin(), f.end()) - f.begin());
  const Eigen::Vector3d alpha = alpha_from(simplex[best]);
  const LsqmagNormalEquations eq = sums.At(alpha);
  const LsqmagSolution sol = SolveLsqmagNormalEquations(eq, options.singular_tolerance);

  LsqmagResult result;
  result.n_samples = x.size();
  result.n_trials = evaluations;
  result.correction.offset_mG = alpha;
  result.correction.sqrt_gain = sol.A.cwiseSqrt();
  result.A = sol.A;
  result.rms_mG = f[best];
  result.rms_h2_mG2 = RmsH2(DirectUnchecked(x, y, z, h, alpha), sol.A);
  return result;
}

}  // namespace spinaxis
