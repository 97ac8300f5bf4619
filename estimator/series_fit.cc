// \brief Refinement fits of the 1974 report (1.3.2-1.3.3): Fourier form, polynomials, line.
#include "estimator/series_fit.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>

#include <Eigen/Dense>

namespace spinaxis {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::string Short(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

void CheckSeries(const std::vector<double>& t, const std::vector<double>& y, size_t min_points,
                 const char* what) {
  if (t.size() != y.size()) {
    throw InputError(std::string(what) + ": t has " + std::to_string(t.size()) +
                     " values but y has " + std::to_string(y.size()));
  }
  if (t.size() < min_points) {
    throw InputError(std::string(what) + ": needs at least " + std::to_string(min_points) +
                     " points, got " + std::to_string(t.size()) +
                     " (widen the time window or check the input)");
  }
  for (size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]) || !std::isfinite(y[i])) {
      throw InputError(std::string(what) + ": value " + std::to_string(i) +
                       " is not finite (t or y is NaN or infinite)");
    }
    if (i > 0 && !(t[i] > t[i - 1])) {
      throw InputError(std::string(what) + ": t is not strictly increasing at value " +
                       std::to_string(i) + " (t = " + std::to_string(t[i]) + " s)");
    }
  }
}

/// Eq. 1.3-3: standard deviation (divisor N) of the residual about its mean.
double RmsEq133(const Eigen::VectorXd& residual) {
  const double mean = residual.mean();
  return std::sqrt((residual.array() - mean).square().mean());
}

Eigen::Map<const Eigen::VectorXd> AsVector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

/// Standard errors s * sqrt(diag((J^T J)^-1)), columns scaled to unit norm for conditioning.
Eigen::VectorXd StandardErrors(const Eigen::MatrixXd& J, double s2, const char* what) {
  const Eigen::VectorXd norms = J.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < norms.size(); ++j) {
    if (!(norms[j] > 0)) throw ComputationError(std::string(what) + ": a parameter has no effect on the fit (zero Jacobian column); standard errors undefined");
  }
  const Eigen::MatrixXd Js = J * norms.cwiseInverse().asDiagonal();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(Js);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(J.cols()).triangularView<Eigen::Upper>();
  const double rmax = R.diagonal().cwiseAbs().maxCoeff();
  if (!(R.diagonal().cwiseAbs().minCoeff() > 1e-13 * rmax)) {
    throw ComputationError(std::string(what) +
                           ": the normal equations are singular (parameters not separable "
                           "with these samples); standard errors undefined");
  }
  const Eigen::MatrixXd Rinv = R.triangularView<Eigen::Upper>().solve(
      Eigen::MatrixXd::Identity(J.cols(), J.cols()));
  const Eigen::VectorXd var = (Rinv * Rinv.transpose()).diagonal() * s2;
  return var.cwiseSqrt().cwiseQuotient(norms);
}

/// Fourier design matrix at w: [1, t, sin wt, cos wt].
Eigen::MatrixXd FourierDesign(const Eigen::VectorXd& t, double w) {
  Eigen::MatrixXd X(t.size(), 4);
  X.col(0).setOnes();
  X.col(1) = t;
  X.col(2) = (w * t.array()).sin().matrix();
  X.col(3) = (w * t.array()).cos().matrix();
  return X;
}

struct LinearSolve {
  Eigen::Vector4d beta;
  double rss = std::numeric_limits<double>::infinity();
};

LinearSolve SolveAt(const Eigen::VectorXd& t, const Eigen::VectorXd& y, double w) {
  const Eigen::MatrixXd X = FourierDesign(t, w);
  const Eigen::VectorXd norms = X.colwise().norm().transpose();
  const Eigen::MatrixXd Xs = X * norms.cwiseInverse().asDiagonal();
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Xs);
  LinearSolve out;
  if (qr.rank() < 4) return out;  // rss infinite: w aliased to a constant column
  out.beta = qr.solve(y).cwiseQuotient(norms);
  out.rss = (y - X * out.beta).squaredNorm();
  return out;
}

/// Brent's minimisation of f on [a, b] (golden section with parabolic steps).
template <typename F>
double BrentMinimize(F&& f, double a, double b, double tol) {
  constexpr double kGold = 0.3819660112501051;
  double x = a + kGold * (b - a), w = x, v = x;
  double fx = f(x), fw = fx, fv = fx;
  double d = 0, e = 0;
  for (int iter = 0; iter < 200; ++iter) {
    const double m = 0.5 * (a + b);
    const double tol1 = tol * std::abs(x) + 1e-15, tol2 = 2 * tol1;
    if (std::abs(x - m) <= tol2 - 0.5 * (b - a)) break;
    bool golden = true;
    if (std::abs(e) > tol1) {
      const double r = (x - w) * (fx - fv);
      double q = (x - v) * (fx - fw);
      double p = (x - v) * q - (x - w) * r;
      q = 2 * (q - r);
      if (q > 0) p = -p;
      q = std::abs(q);
      if (std::abs(p) < std::abs(0.5 * q * e) && p > q * (a - x) && p < q * (b - x)) {
        e = d;
        d = p / q;
        const double u = x + d;
        if (u - a < tol2 || b - u < tol2) d = (m > x) ? tol1 : -tol1;
        golden = false;
      }
    }
    if (golden) {
      e = (x >= m) ? a - x : b - x;
      d = kGold * e;
    }
    const double u = (std::abs(d) >= tol1) ? x + d : x + (d > 0 ? tol1 : -tol1);
    const double fu = f(u);
    if (fu <= fx) {
      if (u >= x) a = x; else b = x;
      v = w; fv = fw; w = x; fw = fx; x = u; fx = fu;
    } else {
      if (u < x) a = u; else b = u;
      if (fu <= fw || w == x) {
        v = w; fv = fw; w = u; fw = fu;
      } else if (fu <= fv || v == x || v == w) {
        v = u; fv = fu;
      }
    }
  }
  return x;
}

/// Highest periodogram peak of the linearly detrended series [rad/s].
double SpectralOmega(const std::vector<double>& t_s, const std::vector<double>& y) {
  const LinearFit line = FitLinear(t_s, y);
  const size_t n = t_s.size();
  std::vector<double> steps(n - 1);
  for (size_t i = 0; i + 1 < n; ++i) steps[i] = t_s[i + 1] - t_s[i];
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  const double dt = steps[steps.size() / 2];
  const double span = t_s.back() - t_s.front();
  const double w_min = kTwoPi / span, w_max = std::numbers::pi / dt;
  double dw = kTwoPi / (4.0 * span);
  constexpr size_t kMaxFrequencies = 20000;
  size_t nf = static_cast<size_t>(std::floor((w_max - w_min) / dw)) + 1;
  if (nf > kMaxFrequencies) {
    nf = kMaxFrequencies;
    dw = (w_max - w_min) / static_cast<double>(nf - 1);
  }
  if (nf < 2) {
    throw ComputationError(
        "FitFourier: the series is too short for a spectral estimate of w (span " +
        std::to_string(span) + " s, step " + std::to_string(dt) + " s); give --omega");
  }
  std::vector<std::complex<double>> acc(nf, {0.0, 0.0});
  const double t0 = t_s.front();
  for (size_t i = 0; i < n; ++i) {
    const double r = y[i] - line.fitted[i];
    const double ti = t_s[i] - t0;  // a time shift only changes the phase, not the power
    std::complex<double> z = std::polar(1.0, -w_min * ti);
    const std::complex<double> step = std::polar(1.0, -dw * ti);
    for (size_t k = 0; k < nf; ++k) {
      acc[k] += r * z;
      z *= step;
    }
  }
  size_t best = 0;
  for (size_t k = 1; k < nf; ++k) {
    if (std::norm(acc[k]) > std::norm(acc[best])) best = k;
  }
  return w_min + dw * static_cast<double>(best);
}

}  // namespace

FourierFit FitFourier(const std::vector<double>& t_s, const std::vector<double>& y,
                      double omega0_rad_s, bool refine_omega) {
  CheckSeries(t_s, y, 8, "FitFourier");
  if (!std::isfinite(omega0_rad_s)) {
    throw InputError("FitFourier: the starting w is not finite; give a positive w [rad/s] or "
                     "0 for a spectral estimate");
  }
  const Eigen::VectorXd t = AsVector(t_s), yv = AsVector(y);
  const size_t n = t_s.size();
  FourierFit fit;
  fit.omega_from_spectrum = !(omega0_rad_s > 0);
  fit.omega_start_rad_s = fit.omega_from_spectrum ? SpectralOmega(t_s, y) : omega0_rad_s;
  double w = fit.omega_start_rad_s;
  if (refine_omega) {
    const double span = t_s.back() - t_s.front();
    const double lobe = kTwoPi / span;
    const double lo = std::max(w - 3.0 * lobe, 0.25 * lobe);
    const double hi = std::max(w + 3.0 * lobe, lo + lobe);
    const int steps = static_cast<int>(std::ceil((hi - lo) / (lobe / 16.0)));
    const double h = (hi - lo) / steps;
    int best = -1;
    double best_rss = std::numeric_limits<double>::infinity();
    for (int j = 0; j <= steps; ++j) {
      const double rss = SolveAt(t, yv, lo + h * j).rss;
      if (rss < best_rss) {
        best_rss = rss;
        best = j;
      }
    }
    if (best < 0) {
      throw ComputationError("FitFourier: the linear system is singular for every w near " +
                             std::to_string(w) + " rad/s (check the time column)");
    }
    const double a = lo + h * std::max(best - 1, 0), b = lo + h * std::min(best + 1, steps);
    w = BrentMinimize([&](double ww) { return SolveAt(t, yv, ww).rss; }, a, b, 1e-10);
    fit.omega_refined = true;
  }
  const LinearSolve sol = SolveAt(t, yv, w);
  if (!std::isfinite(sol.rss)) {
    throw ComputationError("FitFourier: the linear system is singular at w = " +
                           std::to_string(w) + " rad/s (w t aliased to a constant?)");
  }
  fit.omega_rad_s = w;
  fit.A = sol.beta[0];
  fit.B = sol.beta[1];
  fit.C = sol.beta[2];
  fit.D = sol.beta[3];
  const Eigen::MatrixXd X = FourierDesign(t, w);
  const Eigen::VectorXd model = X * sol.beta;
  const Eigen::VectorXd residual = yv - model;
  const int p = refine_omega ? 5 : 4;
  if (n <= static_cast<size_t>(p)) throw InputError("FitFourier: too few points for the errors");
  const double s2 = sol.rss / static_cast<double>(n - p);
  Eigen::MatrixXd J(n, p);
  J.leftCols(4) = X;
  if (refine_omega) {
    // d/dw [C sin wt + D cos wt] = C t cos wt - D t sin wt
    J.col(4) = (fit.C * t.array() * X.col(3).array() - fit.D * t.array() * X.col(2).array())
                   .matrix();
  }
  const Eigen::VectorXd se = StandardErrors(J, s2, "FitFourier");
  fit.se_A = se[0];
  fit.se_B = se[1];
  fit.se_C = se[2];
  fit.se_D = se[3];
  fit.se_omega_rad_s = refine_omega ? se[4] : 0.0;
  fit.rms = RmsEq133(residual);
  fit.residual_sigma = std::sqrt(s2);
  fit.fitted.assign(model.data(), model.data() + model.size());
  return fit;
}

double PolynomialFit::Evaluate(int degree, double t_s) const {
  if (degree < 0 || degree >= static_cast<int>(degrees.size())) {
    throw InputError("PolynomialFit: degree " + std::to_string(degree) + " was not fitted");
  }
  const double x = (2.0 * t_s - t_min_s - t_max_s) / (t_max_s - t_min_s);
  const std::vector<double>& c = degrees[degree].coefficients;
  double p_prev = 1.0, p = x, sum = c[0];
  if (degree >= 1) sum += c[1] * x;
  for (int k = 1; k < degree; ++k) {
    const double p_next = ((2.0 * k + 1.0) * x * p - k * p_prev) / (k + 1.0);
    p_prev = p;
    p = p_next;
    sum += c[k + 1] * p;
  }
  return sum;
}

PolynomialFit FitPolynomial(const std::vector<double>& t_s, const std::vector<double>& y,
                            int max_degree) {
  if (max_degree < 0 || max_degree > 20) {
    throw InputError("FitPolynomial: the maximum degree must be 0..20 (the report's limit), got " +
                     std::to_string(max_degree));
  }
  CheckSeries(t_s, y, static_cast<size_t>(max_degree) + 2, "FitPolynomial");
  const Eigen::Index n = static_cast<Eigen::Index>(t_s.size());
  PolynomialFit fit;
  fit.t_min_s = t_s.front();
  fit.t_max_s = t_s.back();
  const Eigen::VectorXd yv = AsVector(y);
  Eigen::MatrixXd P(n, max_degree + 1);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double x = (2.0 * t_s[i] - fit.t_min_s - fit.t_max_s) / (fit.t_max_s - fit.t_min_s);
    P(i, 0) = 1.0;
    if (max_degree >= 1) P(i, 1) = x;
    for (int k = 1; k < max_degree; ++k) {
      P(i, k + 1) = ((2.0 * k + 1.0) * x * P(i, k) - k * P(i, k - 1)) / (k + 1.0);
    }
  }
  const double nd = static_cast<double>(n);
  for (int d = 0; d <= max_degree; ++d) {
    const Eigen::MatrixXd X = P.leftCols(d + 1);
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(X);
    const Eigen::VectorXd c = qr.solve(yv);
    const Eigen::VectorXd residual = yv - X * c;
    PolynomialDegreeFit deg;
    deg.degree = d;
    deg.rss = residual.squaredNorm();
    deg.rms = RmsEq133(residual);
    deg.bic = nd * std::log(std::max(deg.rss / nd, 1e-300)) + (d + 1) * std::log(nd);
    const double s2 = deg.rss / (nd - (d + 1));
    const Eigen::VectorXd se = StandardErrors(X, s2, "FitPolynomial");
    deg.coefficients.assign(c.data(), c.data() + c.size());
    deg.stderr_coefficients.assign(se.data(), se.data() + se.size());
    if (!c.allFinite()) {
      throw ComputationError("FitPolynomial: degree " + std::to_string(d) +
                             " gave non-finite coefficients");
    }
    fit.degrees.push_back(std::move(deg));
  }
  for (int d = 1; d <= max_degree; ++d) {
    if (fit.degrees[d].rms < fit.degrees[fit.min_rms_degree].rms) fit.min_rms_degree = d;
    if (fit.degrees[d].bic < fit.degrees[fit.bic_degree].bic) fit.bic_degree = d;
  }
  return fit;
}

double CorrelationCoefficient(const std::vector<double>& t_s, const std::vector<double>& y) {
  if (t_s.size() != y.size() || t_s.size() < 2) {
    throw InputError("CorrelationCoefficient: needs two series of equal length >= 2");
  }
  const Eigen::VectorXd t = AsVector(t_s), yv = AsVector(y);
  const Eigen::VectorXd tc = t.array() - t.mean(), yc = yv.array() - yv.mean();
  const double stt = tc.squaredNorm(), syy = yc.squaredNorm();
  if (!(stt > 0) || !(syy > 0)) return 0.0;
  return std::clamp(tc.dot(yc) / std::sqrt(stt * syy), -1.0, 1.0);
}

LinearFit FitLinear(const std::vector<double>& t_s, const std::vector<double>& y) {
  CheckSeries(t_s, y, 3, "FitLinear");
  const Eigen::VectorXd t = AsVector(t_s), yv = AsVector(y);
  const double nd = static_cast<double>(t.size());
  const double tm = t.mean(), ym = yv.mean();
  const Eigen::VectorXd tc = t.array() - tm, yc = yv.array() - ym;
  const double stt = tc.squaredNorm();
  LinearFit fit;
  fit.B = tc.dot(yc) / stt;
  fit.A = ym - fit.B * tm;
  const Eigen::VectorXd model = (fit.A + fit.B * t.array()).matrix();
  const Eigen::VectorXd residual = yv - model;
  const double s2 = residual.squaredNorm() / (nd - 2.0);
  fit.se_B = std::sqrt(s2 / stt);
  fit.se_A = std::sqrt(s2 * (1.0 / nd + tm * tm / stt));
  fit.rms = RmsEq133(residual);
  fit.rho = CorrelationCoefficient(t_s, y);
  fit.fitted.assign(model.data(), model.data() + model.size());
  return fit;
}

LinearDecision DecideLinear(const LinearFit& linear, const FourierFit& fourier, size_t n,
                            double k, double min_abs_rho) {
  LinearDecision out;
  const double r = std::abs(linear.rho);
  const double t_rho =
      (n > 2 && r < 1.0) ? r * std::sqrt(static_cast<double>(n - 2)) / std::sqrt(1.0 - r * r)
                         : std::numeric_limits<double>::infinity();
  out.strong_correlation = r >= min_abs_rho || t_rho >= k;
  out.sinusoid_negligible =
      std::abs(fourier.C) <= k * fourier.se_C && std::abs(fourier.D) <= k * fourier.se_D;
  out.prefer_linear = out.strong_correlation && out.sinusoid_negligible;
  const std::string rho_text = "rho = " + Short(linear.rho) +
                               " (t statistic " + Short(t_rho) + ")";
  if (out.prefer_linear) {
    out.reason = "linear fit preferred: C and D are within " + Short(k) +
                 " standard errors of 0 and the correlation is strong, " + rho_text;
  } else if (!out.sinusoid_negligible) {
    out.reason = "Fourier fit preferred: the sinusoid (C, D) is significant beyond " +
                 Short(k) + " standard errors; " + rho_text;
  } else {
    out.reason = "neither clearly: C and D are negligible but the correlation is weak, " +
                 rho_text + "; the data look constant";
  }
  return out;
}

}  // namespace spinaxis
