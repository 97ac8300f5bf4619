// \brief Initialisation of the joint estimator from the data alone (see joint_init.h).
#include "estimator/joint_init.h"

#include "estimator/signal.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Dense>

#include "models/coning.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/lunar_sensor.h"
#include "models/vendor_curve.h"

namespace spinaxis {
namespace {

std::string Num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

/// x filtered by the symmetric kernel h at the indices where keep[i] (the others are left 0), by
/// sample index; near the ends the kernel is truncated and renormalised.
std::vector<double> ApplyKernel(const std::vector<double>& x, const std::vector<double>& h,
                                const std::vector<char>& keep) {
  const int n = static_cast<int>(x.size()), half = static_cast<int>(h.size() / 2);
  std::vector<double> y(x.size(), 0.0);
  for (int i = 0; i < n; ++i) {
    if (!keep[static_cast<size_t>(i)]) continue;
    double acc = 0.0, wsum = 0.0;
    const int k0 = std::max(-half, -i), k1 = std::min(half, n - 1 - i);
    for (int k = k0; k <= k1; ++k) {
      acc += h[k + half] * x[i + k];
      wsum += h[k + half];
    }
    y[i] = acc / wsum;
  }
  return y;
}

/// Plain unwrap by consecutive differences.
std::vector<double> UnwrapSimple(const std::vector<double>& wrapped) {
  std::vector<double> out(wrapped.size());
  if (wrapped.empty()) return out;
  out[0] = wrapped[0];
  for (size_t i = 1; i < wrapped.size(); ++i)
    out[i] = out[i - 1] + WrapPi(wrapped[i] - wrapped[i - 1]);
  return out;
}

/// Least-squares line y = a + b (t - t_ref): returns (a, b, rms).
Eigen::Vector3d FitLine(const std::vector<double>& t, const std::vector<double>& y, double t_ref) {
  double s0 = 0, s1 = 0, s2 = 0, sy = 0, sty = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    const double x = t[i] - t_ref;
    s0 += 1;
    s1 += x;
    s2 += x * x;
    sy += y[i];
    sty += x * y[i];
  }
  const double det = s0 * s2 - s1 * s1;
  const double b = (s0 * sty - s1 * sy) / det;
  const double a = (sy - b * s1) / s0;
  double ss = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    const double r = y[i] - a - b * (t[i] - t_ref);
    ss += r * r;
  }
  return Eigen::Vector3d(a, b, std::sqrt(ss / s0));
}

/// Sum of squared residuals and coefficients (c, A, B) of u ~ c + A cos(w x) + B sin(w x).
double SinusoidResidual(const std::vector<double>& x, const std::vector<double>& u, double w,
                        Eigen::Vector3d* coeff) {
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  double uu = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    const Eigen::Vector3d phi(1.0, std::cos(w * x[i]), std::sin(w * x[i]));
    N += phi * phi.transpose();
    r += phi * u[i];
    uu += u[i] * u[i];
  }
  const Eigen::Vector3d c = N.ldlt().solve(r);
  if (coeff) *coeff = c;
  return std::max(0.0, uu - c.dot(r));
}

/// The frequency of the grid w_lo, w_lo + step, ... (to w_hi + step / 2) whose sinusoid fit
/// (SinusoidResidual) leaves the smallest residual. The same sums as SinusoidResidual, with each
/// sample's cos / sin (w x) carried from one frequency to the next by a rotation through step x
/// instead of evaluated: the grid over a 240-s anchor (~1900 frequencies x 3800 samples) took
/// 230 ms with sin and cos at every point. The carried values are evaluated afresh every
/// kFreshEvery frequencies, so that rounding cannot accumulate.
double SinusoidGridMinimum(const std::vector<double>& x, const std::vector<double>& u, double w_lo, double w_hi,
                           double step) {
  constexpr int kFreshEvery = 128;
  const size_t n = x.size();
  std::vector<double> c(n), s(n), cd(n), sd(n);
  double sum_u = 0.0, uu = 0.0;
  for (size_t i = 0; i < n; ++i) {
    cd[i] = std::cos(step * x[i]);
    sd[i] = std::sin(step * x[i]);
    sum_u += u[i];
    uu += u[i] * u[i];
  }
  double best_w = w_lo, best_ss = std::numeric_limits<double>::infinity();
  int k = 0;
  for (double w = w_lo; w <= w_hi + 0.5 * step; w = w_lo + (++k) * step) {
    if (k % kFreshEvery == 0)
      for (size_t i = 0; i < n; ++i) {
        c[i] = std::cos(w * x[i]);
        s[i] = std::sin(w * x[i]);
      }
    double sc = 0.0, ss_ = 0.0, scc = 0.0, scs = 0.0, sss = 0.0, suc = 0.0, sus = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const double ci = c[i], si = s[i];
      sc += ci;
      ss_ += si;
      scc += ci * ci;
      scs += ci * si;
      sss += si * si;
      suc += u[i] * ci;
      sus += u[i] * si;
      c[i] = ci * cd[i] - si * sd[i];
      s[i] = si * cd[i] + ci * sd[i];
    }
    Eigen::Matrix3d N;
    N << static_cast<double>(n), sc, ss_, sc, scc, scs, ss_, scs, sss;
    const Eigen::Vector3d r(sum_u, suc, sus);
    const double res = std::max(0.0, uu - N.ldlt().solve(r).dot(r));
    if (res < best_ss) {
      best_ss = res;
      best_w = w;
    }
  }
  return best_w;
}

/// One (alpha, beta_H) branch with its spin fit.
struct Branch {
  double alpha = 0.0, beta = 0.0;
  double w_r = 0.0, psi0 = 0.0, line_rms = 0.0;
  bool outside = false;
};

/// The closed form of a candidate (step 5) for azimuth eta of L about h.
ConingParams<double> CandidateParams(const Branch& br, const AxialFit& ax, double t_ref,
                                     const Eigen::Vector3d& h_NED, const Eigen::Vector3d& e1,
                                     const Eigen::Vector3d& e2, double eta) {
  ConingParams<double> p;
  p.L_NED = (std::cos(br.beta) * h_NED +
             std::sin(br.beta) * (std::cos(eta) * e1 + std::sin(eta) * e2))
                .normalized();
  const Eigen::Matrix3d C = ConingReferenceFrame<double>(p.L_NED);
  const Eigen::Vector3d h_L = C.transpose() * h_NED;
  const double theta = std::atan2(h_L(2), h_L(1));
  const double g_ref = -ax.precession_rate_rad_s * (t_ref - ax.t_max_s);
  p.half_cone_rad = br.alpha;
  p.precession_rate_rad_s = ax.precession_rate_rad_s;
  p.relative_spin_rate_rad_s = br.w_r;
  p.precession_phase_rad = WrapPi(theta - g_ref);
  p.spin_phase_rad = br.psi0;
  p.t_ref_s = t_ref;
  return p;
}

}  // namespace

void JointInitOptions::Check() const {
  auto bad = [](const std::string& what, double v, const std::string& rule) {
    throw InputError("joint init options: " + what + " = " + Num(v) + " " + rule);
  };
  if (!(lowpass_cutoff_hz > 0.0 && std::isfinite(lowpass_cutoff_hz)))
    bad("lowpass_cutoff_hz", lowpass_cutoff_hz, "must be > 0 [Hz]");
  if (lowpass_half_taps < 0 || lowpass_half_taps > 10000)
    bad("lowpass_half_taps", lowpass_half_taps, "must be in [0, 10000]");
  if (lateral_poly_degree < 1 || lateral_poly_degree > 5)
    bad("lateral_poly_degree", lateral_poly_degree, "must be in [1, 5]");
  if (!(min_precession_period_s > 0.0)) bad("min_precession_period_s", min_precession_period_s, "must be > 0 [s]");
  if (!(max_precession_period_s == 0.0 || max_precession_period_s > min_precession_period_s))
    bad("max_precession_period_s", max_precession_period_s, "must be 0 or > min_precession_period_s [s]");
  if (axial_decimation < 1) bad("axial_decimation", axial_decimation, "must be >= 1");
  if (score_decimation < 1) bad("score_decimation", score_decimation, "must be >= 1");
  if (!(eta_grid_step_rad > 0.0 && eta_grid_step_rad <= 0.5))
    bad("eta_grid_step_rad", eta_grid_step_rad, "must be in (0, 0.5] [rad]");
  if (!(environment_step_s > 0.0)) bad("environment_step_s", environment_step_s, "must be > 0 [s]");
  if (!(magnetometer_sigma_mG > 0.0)) bad("magnetometer_sigma_mG", magnetometer_sigma_mG, "must be > 0 [mG]");
  if (!(lunar_phase_sigma_rad > 0.0)) bad("lunar_phase_sigma_rad", lunar_phase_sigma_rad, "must be > 0 [rad]");
  if (!(distinct_axis_rad >= 0.0)) bad("distinct_axis_rad", distinct_axis_rad, "must be >= 0 [rad]");
  if (max_hypotheses < 1) bad("max_hypotheses", 0, "must be >= 1");
  if (!std::isfinite(t_ref_s)) bad("t_ref_s", t_ref_s, "must be finite [s]");
}

double MeanLateralPhaseRate(double half_cone_rad, double beta_H_rad, double precession_rate_rad_s,
                            double relative_spin_rate_rad_s) {
  const double ca = std::cos(half_cone_rad), sa = std::sin(half_cone_rad);
  const double cb = std::cos(beta_H_rad), sb = std::sin(beta_H_rad);
  const bool outside = std::abs(ca) * sb > std::abs(sa * cb);
  const double sign_ca = ca >= 0.0 ? 1.0 : -1.0;
  return -relative_spin_rate_rad_s - (outside ? sign_ca * precession_rate_rad_s : 0.0);
}

std::vector<double> UnwrapPhasePredicted(const std::vector<double>& t_s,
                                         const std::vector<double>& wrapped_rad) {
  if (t_s.size() != wrapped_rad.size())
    throw InputError("UnwrapPhasePredicted: " + std::to_string(t_s.size()) + " times but " +
                     std::to_string(wrapped_rad.size()) + " phases");
  if (t_s.size() < 3) throw InputError("UnwrapPhasePredicted: need at least 3 samples");
  std::vector<double> rates;
  rates.reserve(t_s.size() - 1);
  for (size_t i = 1; i < t_s.size(); ++i) {
    const double dt = t_s[i] - t_s[i - 1];
    if (!(dt > 0.0)) throw InputError("UnwrapPhasePredicted: times not strictly increasing at " + Num(t_s[i]) + " s");
    rates.push_back(WrapPi(wrapped_rad[i] - wrapped_rad[i - 1]) / dt);
  }
  std::nth_element(rates.begin(), rates.begin() + rates.size() / 2, rates.end());
  const double rate = rates[rates.size() / 2];
  std::vector<double> out(t_s.size());
  out[0] = wrapped_rad[0];
  for (size_t i = 1; i < t_s.size(); ++i) {
    const double predicted = rate * (t_s[i] - t_s[i - 1]);
    out[i] = out[i - 1] + predicted + WrapPi(wrapped_rad[i] - wrapped_rad[i - 1] - predicted);
  }
  return out;
}

LateralPhaseFit FitPhasePolynomial(const std::vector<double>& t_s,
                                   const std::vector<double>& phase_rad, double t_ref_s,
                                   int degree) {
  if (degree < 1 || degree > 5) throw InputError("FitPhasePolynomial: degree " + std::to_string(degree) + " not in [1, 5]");
  if (t_s.size() != phase_rad.size() || t_s.size() < static_cast<size_t>(degree + 2))
    throw InputError("FitPhasePolynomial: need equal sizes and at least degree + 2 samples");
  double scale = 0.0;
  for (double t : t_s) scale = std::max(scale, std::abs(t - t_ref_s));
  if (!(scale > 0.0)) throw InputError("FitPhasePolynomial: all samples at t_ref");
  const int n = static_cast<int>(t_s.size());
  Eigen::MatrixXd A(n, degree + 1);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    const double x = (t_s[i] - t_ref_s) / scale;
    double p = 1.0;
    for (int k = 0; k <= degree; ++k, p *= x) A(i, k) = p;
    y(i) = phase_rad[i];
  }
  const Eigen::VectorXd a = A.colPivHouseholderQr().solve(y);
  LateralPhaseFit out;
  out.t_ref_s = t_ref_s;
  out.coefficients.resize(degree + 1);
  for (int k = 0; k <= degree; ++k) out.coefficients[k] = a(k) / std::pow(scale, k);
  out.rate_rad_s = out.coefficients[1];
  out.rms_rad = std::sqrt((A * a - y).squaredNorm() / n);
  return out;
}

AxialFit FitAxialSinusoid(const std::vector<double>& t_s, const std::vector<double>& u,
                          double min_period_s, double max_period_s, double t_ref_s) {
  if (!(min_period_s > 0.0 && max_period_s > min_period_s))
    throw InputError("FitAxialSinusoid: periods [" + Num(min_period_s) + ", " + Num(max_period_s) +
                     "] s must satisfy 0 < min < max");
  if (t_s.size() != u.size() || t_s.size() < 8) throw InputError("FitAxialSinusoid: need at least 8 samples of equal size");
  std::vector<double> x(t_s.size());
  for (size_t i = 0; i < t_s.size(); ++i) x[i] = t_s[i] - t_ref_s;
  const double span = t_s.back() - t_s.front();
  const double w_lo = 2.0 * kPi / max_period_s, w_hi = 2.0 * kPi / min_period_s;
  const double step = 2.0 * kPi / (8.0 * std::max(span, min_period_s));
  // Grid on a thinned copy (spacing >= min_period / 16: the grid only has to locate the peak),
  // refinement on all samples.
  std::vector<double> xg, ug;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!xg.empty() && x[i] - xg.back() < min_period_s / 16.0) continue;
    xg.push_back(x[i]);
    ug.push_back(u[i]);
  }
  if (xg.size() < 8) {
    xg = x;
    ug = u;
  }
  const double best_w = SinusoidGridMinimum(xg, ug, w_lo, w_hi, step);
  // Golden section on [best - step, best + step].
  double a = std::max(w_lo * 0.5, best_w - step), b = best_w + step;
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - gr * (b - a), d = a + gr * (b - a);
  double fc = SinusoidResidual(x, u, c, nullptr), fd = SinusoidResidual(x, u, d, nullptr);
  for (int it = 0; it < 60; ++it) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - gr * (b - a);
      fc = SinusoidResidual(x, u, c, nullptr);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + gr * (b - a);
      fd = SinusoidResidual(x, u, d, nullptr);
    }
  }
  const double w = 0.5 * (a + b);
  Eigen::Vector3d coeff;
  const double ss = SinusoidResidual(x, u, w, &coeff);
  AxialFit out;
  out.precession_rate_rad_s = w;
  out.mean = coeff(0);
  out.amplitude = std::hypot(coeff(1), coeff(2));
  out.t_max_s = t_ref_s + std::atan2(coeff(2), coeff(1)) / w;  // A cos + B sin = amp cos(w x - ph)
  out.rms = std::sqrt(ss / static_cast<double>(x.size()));
  return out;
}

JointInitResult InitialiseSegment(const FlightBundle& bundle, const Environment& environment,
                                  double t0_s, double t1_s, const JointInitOptions& options) {
  const auto clock0 = std::chrono::steady_clock::now();
  options.Check();
  if (!(std::isfinite(t0_s) && std::isfinite(t1_s) && t1_s > t0_s))
    throw InputError("InitialiseSegment: window [" + Num(t0_s) + ", " + Num(t1_s) + "] s must be finite with t0 < t1");
  const double t_ref = options.t_ref_s >= 0.0 ? options.t_ref_s : 0.5 * (t0_s + t1_s);
  const FlightConfig& cfg = bundle.config;
  const MagnetometerSamples& mag = bundle.magnetometer;
  JointInitResult result;
  JointInitDiagnostics& diag = result.diagnostics;
  diag.t0_s = t0_s;
  diag.t1_s = t1_s;
  diag.t_ref_s = t_ref;

  // ---- 1. Volts -> mG, low-pass, body components. ----
  const VendorCurve curve(cfg.magnetometer.vendor_calibration.field_mG,
                          cfg.magnetometer.vendor_calibration.volts);
  int half = options.lowpass_half_taps;
  size_t i_begin = std::lower_bound(mag.t_s.begin(), mag.t_s.end(), t0_s) - mag.t_s.begin();
  size_t i_end = std::upper_bound(mag.t_s.begin(), mag.t_s.end(), t1_s) - mag.t_s.begin();
  const size_t e_begin = i_begin >= static_cast<size_t>(half) ? i_begin - half : 0;
  const size_t e_end = std::min(mag.size(), i_end + half);
  std::vector<double> t_ext;
  std::array<std::vector<double>, 3> m_ext;
  VendorCurveInverseMemo memo(curve);  // the telemetry's quantised volts
  for (size_t i = e_begin; i < e_end; ++i) {
    bool out = false;
    std::array<double, 3> v{};
    const double* volts[3] = {&mag.x_v[i], &mag.y_v[i], &mag.z_v[i]};
    for (int c = 0; c < 3; ++c) {
      bool o = false;
      v[c] = memo.FieldFromVolts(*volts[c], &o);
      out = out || o;
    }
    if (out) {
      if (mag.t_s[i] >= t0_s && mag.t_s[i] <= t1_s) ++diag.n_dropped;
      continue;
    }
    t_ext.push_back(mag.t_s[i]);
    for (int c = 0; c < 3; ++c) m_ext[c].push_back(v[c]);
  }
  if (t_ext.size() < 3) throw InputError("InitialiseSegment: no usable magnetometer samples in [" + Num(t0_s) + ", " + Num(t1_s) + "] s");
  const double sample_rate = static_cast<double>(t_ext.size() - 1) / (t_ext.back() - t_ext.front());
  // The kernel at least as long as its cutoff needs: a Blackman-windowed sinc of 2 half + 1 taps
  // has a transition band ~5.5 fs / (2 half + 1) wide, so from 4.5 fs / cutoff taps on the motor
  // line (~50 Hz) stays in the stopband of the 20 Hz cutoff. The option's 40 at 333/s; 112 at
  // 1000/s, where 40 had let the line through and the lateral phase failed (the wrong branch,
  // tests/estimator/joint_init_test.cc).
  if (half > 0 && options.lowpass_cutoff_hz > 0.0)  // (at most the option's bound, 10000)
    half = std::max(half, static_cast<int>(std::min(10000.0, std::ceil(0.5 * (4.5 * sample_rate / options.lowpass_cutoff_hz - 1.0)))));
  // The samples in the window, every `decimation`-th of them once low-passed: at least 5 per
  // period of the cutoff (333/s with 20 Hz: every 3rd, 111/s, ~20 per spin turn), the filter
  // evaluated at those only (seed 1's initialisation of a 240 s anchor: ~1/3 of its time was the
  // raw-rate filter, phases and fits).
  const bool filter = half > 0 && options.lowpass_cutoff_hz < 0.5 * sample_rate;
  const int decimation = filter ? std::max(1, static_cast<int>(std::floor(sample_rate / (5.0 * options.lowpass_cutoff_hz)))) : 1;
  // A step the options count in telemetry samples, in the kept ones (about; at least 1).
  const auto kept_step = [decimation](int telemetry_step) {
    return static_cast<size_t>(std::max(1L, std::lround(static_cast<double>(telemetry_step) / decimation)));
  };
  std::vector<char> keep(t_ext.size(), 0);
  {
    size_t k = 0;
    for (size_t i = 0; i < t_ext.size(); ++i)
      if (t_ext[i] >= t0_s && t_ext[i] <= t1_s && k++ % static_cast<size_t>(decimation) == 0) keep[i] = 1;
  }
  if (filter) {
    const std::vector<double> h = LowpassKernel(options.lowpass_cutoff_hz, sample_rate, half);
    for (int c = 0; c < 3; ++c) m_ext[c] = ApplyKernel(m_ext[c], h, keep);
  }
  std::vector<double> t;
  std::vector<Eigen::Vector3d> m;  // sensor-axis readings [mG]
  for (size_t i = 0; i < t_ext.size(); ++i) {
    if (!keep[i]) continue;
    t.push_back(t_ext[i]);
    m.emplace_back(m_ext[0][i], m_ext[1][i], m_ext[2][i]);
  }
  const size_t n = t.size();
  diag.n_samples = n;
  if (n < 100)
    throw InputError("InitialiseSegment: only " + std::to_string(n) + " usable magnetometer samples in [" +
                     Num(t0_s) + ", " + Num(t1_s) + "] s (need >= 100)");

  Eigen::Matrix3d axes;  // row i = sensor axis i, body components
  axes.row(0) = cfg.instruments.magnetometer_x.AxisB().transpose();
  axes.row(1) = cfg.instruments.magnetometer_y.AxisB().transpose();
  axes.row(2) = cfg.instruments.magnetometer_z.AxisB().transpose();
  const Eigen::FullPivLU<Eigen::Matrix3d> axes_lu(axes);
  if (!axes_lu.isInvertible() || std::abs(axes.determinant()) < 1e-3)
    throw InputError("InitialiseSegment: the magnetometer mountings are (nearly) coplanar");
  const Eigen::Matrix3d axes_inv = axes_lu.inverse();

  const EnvironmentTable env(environment, t0_s, t1_s, options.environment_step_s);
  std::vector<double> field_mag(n);
  double field_sum = 0.0;
  for (size_t i = 0; i < n; ++i) {
    field_mag[i] = env.FieldN(t[i]).norm();
    field_sum += field_mag[i];
  }
  diag.mean_field_mG = field_sum / n;
  if (!(diag.mean_field_mG > 0.0)) throw ComputationError("InitialiseSegment: the IGRF field is zero in the window");

  // Initial c0: remove the lateral BODY mean (h_By, h_Bz average to ~0 over many spins), keep
  // the axial one (it is signal; its offset comes from the |H| match below).
  Eigen::Vector3d c0 = Eigen::Vector3d::Zero();
  {
    Eigen::Vector3d mean_m = Eigen::Vector3d::Zero();
    for (const auto& v : m) mean_m += v;
    mean_m /= static_cast<double>(n);
    Eigen::Vector3d d = axes_inv * mean_m;
    d(0) = 0.0;
    c0 = axes * d;
  }
  std::vector<Eigen::Vector3d> hB(n);
  auto update_body = [&]() {
    for (size_t i = 0; i < n; ++i) hB[i] = axes_inv * (m[i] - c0);
  };
  update_body();

  // ---- 2. Lateral phase; lateral bias over whole cycles; axial bias by |H| matching. ----
  std::vector<double> psi_lat;
  auto lateral_phase = [&]() {
    std::vector<double> wrapped(n);
    for (size_t i = 0; i < n; ++i) wrapped[i] = std::atan2(hB[i](2), hB[i](1));
    psi_lat = UnwrapPhasePredicted(t, wrapped);
  };
  lateral_phase();
  for (int pass = 0; pass < 2; ++pass) {
    const double total = psi_lat.back() - psi_lat.front();
    const double cycles = std::floor(std::abs(total) / (2.0 * kPi));
    if (cycles < 1.0) break;
    size_t last = n - 1;
    while (last > 0 && std::abs(psi_lat[last] - psi_lat[0]) > cycles * 2.0 * kPi) --last;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (size_t i = 0; i <= last; ++i) d += hB[i];
    d /= static_cast<double>(last + 1);
    d(0) = 0.0;
    c0 += axes * d;
    update_body();
    lateral_phase();
  }
  {
    double dx = 0.0;
    for (int it = 0; it < 20; ++it) {
      double jtj = 0.0, jtr = 0.0;
      for (size_t i = 0; i < n; ++i) {
        const double hx = hB[i](0) - dx, lat2 = hB[i](1) * hB[i](1) + hB[i](2) * hB[i](2);
        const double norm = std::sqrt(hx * hx + lat2);
        if (!(norm > 0.0)) continue;
        const double r = norm - field_mag[i], J = -hx / norm;
        jtj += J * J;
        jtr += J * r;
      }
      if (!(jtj > 0.0)) break;
      const double step = -jtr / jtj;
      dx += step;
      if (std::abs(step) < 1e-6) break;
    }
    c0 += axes * Eigen::Vector3d(dx, 0.0, 0.0);
    update_body();
  }
  diag.bias_c0_mG = c0;
  diag.lateral = FitPhasePolynomial(t, psi_lat, t_ref, options.lateral_poly_degree);

  // ---- 3. Axial sinusoid: w_p, t_max, (alpha, beta_H) branches. ----
  {
    std::vector<double> ta, ua;
    const size_t axial_step = kept_step(options.axial_decimation);
    for (size_t i = 0; i < n; i += axial_step) {
      ta.push_back(t[i]);
      ua.push_back(hB[i](0) / field_mag[i]);
    }
    const double max_period = options.max_precession_period_s > 0.0 ? options.max_precession_period_s
                                                                     : 2.0 * (t1_s - t0_s);
    diag.axial = FitAxialSinusoid(ta, ua, options.min_precession_period_s,
                                  std::max(max_period, 1.01 * options.min_precession_period_s), t_ref);
  }
  const AxialFit& ax = diag.axial;
  const double u_max = std::clamp(ax.mean + ax.amplitude, -1.0, 1.0);
  const double u_min = std::clamp(ax.mean - ax.amplitude, -1.0, 1.0);
  const double dd = std::acos(u_max), ss = std::acos(u_min);
  std::vector<Branch> branches;
  {
    const double cand[4][2] = {{(ss + dd) / 2, (ss - dd) / 2},
                               {(ss - dd) / 2, (ss + dd) / 2},
                               {(2 * kPi - ss + dd) / 2, (2 * kPi - ss - dd) / 2},
                               {(2 * kPi - ss - dd) / 2, (2 * kPi - ss + dd) / 2}};
    for (const auto& c : cand) {
      const double beta = c[0], alpha = c[1];
      const double tol = 1e-9;
      if (alpha < -tol || alpha > kPi + tol || beta < -tol || beta > kPi + tol) continue;
      bool dup = false;
      for (const Branch& b : branches)
        if (std::abs(b.alpha - alpha) < 1e-6 && std::abs(b.beta - beta) < 1e-6) dup = true;
      if (dup) continue;
      Branch b;
      b.alpha = std::clamp(alpha, 0.0, kPi);
      b.beta = std::clamp(beta, 0.0, kPi);
      b.outside = std::abs(std::cos(b.alpha)) * std::sin(b.beta) > std::abs(std::sin(b.alpha) * std::cos(b.beta));
      branches.push_back(b);
    }
  }
  // ---- 4. Per branch: chi(t), psi = chi - psi_lat, line fit. ----
  for (Branch& b : branches) {
    const double ca = std::cos(b.alpha), sa = std::sin(b.alpha);
    const double cb = std::cos(b.beta), sb = std::sin(b.beta);
    std::vector<double> chi(n);
    for (size_t i = 0; i < n; ++i) {
      const double g = -ax.precession_rate_rad_s * (t[i] - ax.t_max_s);
      chi[i] = std::atan2(sb * std::sin(g), ca * sb * std::cos(g) - sa * cb);
    }
    chi = UnwrapSimple(chi);
    std::vector<double> psi(n);
    for (size_t i = 0; i < n; ++i) psi[i] = chi[i] - psi_lat[i];
    const Eigen::Vector3d line = FitLine(t, psi, t_ref);
    b.psi0 = WrapPi(line(0));
    b.w_r = line(1);
    b.line_rms = line(2);
  }
  diag.n_branches = branches.size();
  if (branches.empty())
    throw ComputationError("InitialiseSegment: the axial channel's max/min (" + Num(u_max) + ", " + Num(u_min) +
                           ") give no (alpha, beta_H) pair");

  // ---- 5. Azimuth of L about H, scored by the lunar readouts. ----
  std::vector<double> t_read;
  for (double tk : bundle.lunar_sensor.t_s)
    if (tk >= t0_s && tk <= t1_s) t_read.push_back(tk);
  diag.n_readouts = t_read.size();
  std::vector<Eigen::Vector3d> moon_read_NED;
  for (double tk : t_read) moon_read_NED.push_back(NedFromNeu<double>(env.MoonN(tk)));
  const double lunar_lambda = cfg.instruments.lunar_sensor.lambda_rad;
  const double lunar_mu = cfg.instruments.lunar_sensor.mu_rad;
  auto readout_errors = [&](const ConingParams<double>& p) {
    std::vector<double> e(t_read.size());
    for (size_t k = 0; k < t_read.size(); ++k) {
      const Eigen::Vector3d moon_B = RotationNedFromBody(p, t_read[k]).transpose() * moon_read_NED[k];
      const LunarGeometryT<double> g = LunarSensorGeometry(lunar_lambda, lunar_mu, moon_B);
      e[k] = std::atan2(g.plane_residual, g.side);
    }
    return e;
  };
  // Fast form of mean(2 (1 - cos e_k)) for the eta search: only C_L and phi0 depend on eta, so
  // moon_B = Rot_x(-psi_k) Rot_z(-alpha) Rot_x(-phi0 - w_p dt_k) C_L^T moon_NED with the
  // per-readout cos/sin precomputed (no trigonometry per candidate and readout).
  struct ReadoutTerms {
    Eigen::Vector3d moon_NED;
    double c_wp, s_wp, c_psi, s_psi;
  };
  auto lunar_cost_fast = [&](const Branch& br, const ConingParams<double>& p,
                             const std::vector<ReadoutTerms>& terms) {
    if (terms.empty()) return 0.0;
    const Eigen::Matrix3d Ct = ConingReferenceFrame<double>(p.L_NED).transpose();
    const double cp0 = std::cos(p.precession_phase_rad), sp0 = std::sin(p.precession_phase_rad);
    const double ca = std::cos(br.alpha), sa = std::sin(br.alpha);
    const double cm = std::cos(lunar_mu), sm = std::sin(lunar_mu);
    double acc = 0.0;
    for (const ReadoutTerms& r : terms) {
      const Eigen::Vector3d v = Ct * r.moon_NED;
      const double c = cp0 * r.c_wp - sp0 * r.s_wp, s = sp0 * r.c_wp + cp0 * r.s_wp;
      const double w0 = v(0), w1 = c * v(1) + s * v(2), w2 = -s * v(1) + c * v(2);
      const double y1 = -sa * w0 + ca * w1, y2 = w2;  // Rot_z(-alpha), lateral part
      const double b1 = r.c_psi * y1 + r.s_psi * y2, b2 = -r.s_psi * y1 + r.c_psi * y2;
      const double up = cm * b1 + sm * b2, nn = -sm * b1 + cm * b2;
      const double hyp = std::sqrt(up * up + nn * nn);
      acc += hyp > 0.0 ? 2.0 * (1.0 - up / hyp) : 2.0;
    }
    return acc / static_cast<double>(terms.size());
  };
  const Eigen::Vector3d h_NED = NedFromNeu<double>(env.FieldN(t_ref)).normalized();
  Eigen::Vector3d e1 = h_NED.unitOrthogonal();
  const Eigen::Vector3d e2 = h_NED.cross(e1);

  struct Candidate {
    size_t branch;
    double eta;
  };
  std::vector<Candidate> candidates;
  const int n_eta = std::max(8, static_cast<int>(std::ceil(2.0 * kPi / options.eta_grid_step_rad)));
  const double eta_step = 2.0 * kPi / n_eta;
  for (size_t bi = 0; bi < branches.size(); ++bi) {
    if (t_read.empty()) {
      const int k_max = static_cast<int>(std::min<std::size_t>(options.max_hypotheses, 8));
      for (int k = 0; k < k_max; ++k) candidates.push_back({bi, 2.0 * kPi * k / k_max});
      continue;
    }
    const Branch& br = branches[bi];
    std::vector<ReadoutTerms> terms(t_read.size());
    for (size_t k = 0; k < t_read.size(); ++k) {
      const double dt = t_read[k] - t_ref, psi = br.w_r * dt + br.psi0;
      terms[k] = {moon_read_NED[k], std::cos(ax.precession_rate_rad_s * dt),
                  std::sin(ax.precession_rate_rad_s * dt), std::cos(psi), std::sin(psi)};
    }
    auto f = [&](double eta) {
      return lunar_cost_fast(br, CandidateParams(br, ax, t_ref, h_NED, e1, e2, eta), terms);
    };
    // The grid on at most kGridReadouts of the readouts, evenly spread (a 240 s anchor has ~1400:
    // the grid on all of them had been a tenth of the initialisation's time); the minima refined
    // on all.
    constexpr size_t kGridReadouts = 256;
    std::vector<ReadoutTerms> grid_terms;
    const size_t every = (terms.size() + kGridReadouts - 1) / kGridReadouts;
    for (size_t k = 0; k < terms.size(); k += every) grid_terms.push_back(terms[k]);
    std::vector<double> cost(n_eta);
    for (int k = 0; k < n_eta; ++k)
      cost[k] = lunar_cost_fast(br, CandidateParams(br, ax, t_ref, h_NED, e1, e2, k * eta_step), grid_terms);
    std::vector<std::pair<double, int>> minima;
    for (int k = 0; k < n_eta; ++k) {
      const double l = cost[(k + n_eta - 1) % n_eta], r = cost[(k + 1) % n_eta];
      if (cost[k] <= l && cost[k] < r) minima.emplace_back(cost[k], k);
    }
    std::sort(minima.begin(), minima.end());
    if (minima.size() > options.max_hypotheses) minima.resize(options.max_hypotheses);
    for (const auto& [c, k] : minima) {
      double a = (k - 1) * eta_step, b = (k + 1) * eta_step;
      const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
      double x1 = b - gr * (b - a), x2 = a + gr * (b - a), f1 = f(x1), f2 = f(x2);
      for (int it = 0; it < 40; ++it) {
        if (f1 < f2) {
          b = x2;
          x2 = x1;
          f2 = f1;
          x1 = b - gr * (b - a);
          f1 = f(x1);
        } else {
          a = x1;
          x1 = x2;
          f1 = f2;
          x2 = a + gr * (b - a);
          f2 = f(x2);
        }
      }
      candidates.push_back({bi, WrapTwoPi(0.5 * (a + b))});
    }
  }

  // ---- 6. Score, deduplicate, sort. ----
  CalibrationBlocks calib;
  calib.bias_t_ref_s = t_ref;
  calib.motor_t_ref_s = t_ref;
  for (int c = 0; c < 3; ++c) calib.bias[c] = c0(c);
  if (cfg.magnetometer.motor_interference) {
    for (int c = 0; c < 3; ++c) calib.motor[c] = cfg.magnetometer.motor_interference->amplitude_mG(c);
    calib.motor[6] = cfg.magnetometer.motor_interference->frequency_hz;
  }
  calib.clock[0] = 0.0;
  calib.lunar_mu[0] = lunar_mu;

  std::vector<InitHypothesis> all;
  const size_t score_step = kept_step(options.score_decimation);
  for (const Candidate& cand : candidates) {
    const Branch& br = branches[cand.branch];
    const ConingParams<double> p = CandidateParams(br, ax, t_ref, h_NED, e1, e2, cand.eta);
    double mag_ss = 0.0;
    size_t mag_n = 0;
    for (size_t i = 0; i < n; i += score_step) {
      const Eigen::Vector3d pred =
          RotationNedFromBody(p, t[i]).transpose() * NedFromNeu<double>(env.FieldN(t[i]));
      mag_ss += (pred - hB[i]).squaredNorm();
      ++mag_n;
    }
    InitHypothesis hyp;
    hyp.segment.t_begin_s = t0_s;
    hyp.segment.t_end_s = t1_s;
    hyp.segment.t_ref_s = t_ref;
    for (int c = 0; c < 3; ++c) hyp.segment.L_NED[c] = p.L_NED(c);
    hyp.segment.motion = {p.half_cone_rad, p.precession_rate_rad_s, p.relative_spin_rate_rad_s,
                          p.precession_phase_rad, p.spin_phase_rad};
    hyp.calibration = calib;
    hyp.magnetometer_rms_mG = std::sqrt(mag_ss / (3.0 * mag_n));
    double lunar_ms = 0.0, lunar_cos = 0.0;
    if (!t_read.empty()) {
      for (double e : readout_errors(p)) {
        lunar_ms += e * e;
        lunar_cos += 2.0 * (1.0 - std::cos(e));
      }
      lunar_ms /= t_read.size();
      lunar_cos /= t_read.size();
    }
    hyp.lunar_phase_rms_rad = std::sqrt(lunar_ms);
    hyp.n_readouts = t_read.size();
    hyp.beta_H_rad = br.beta;
    hyp.eta_rad = cand.eta;
    hyp.field_outside_cone = br.outside;
    hyp.line_fit_rms_rad = br.line_rms;
    hyp.score = mag_ss / (3.0 * mag_n) / (options.magnetometer_sigma_mG * options.magnetometer_sigma_mG) +
                lunar_cos / (options.lunar_phase_sigma_rad * options.lunar_phase_sigma_rad);
    std::ostringstream label;
    label.precision(4);
    label << "branch " << cand.branch << " (alpha " << RadToDeg(br.alpha) << " deg, beta_H "
          << RadToDeg(br.beta) << " deg), eta " << RadToDeg(cand.eta) << " deg";
    hyp.label = label.str();
    all.push_back(std::move(hyp));
  }
  std::sort(all.begin(), all.end(), [](const InitHypothesis& a, const InitHypothesis& b) { return a.score < b.score; });
  constexpr int kAxisChecks = 21;
  auto max_axis_angle = [&](const InitHypothesis& a, const InitHypothesis& b) {
    const ConingParams<double> pa = ConingFromBlocks(a.segment.L_NED.data(), a.segment.motion.data(), t_ref);
    const ConingParams<double> pb = ConingFromBlocks(b.segment.L_NED.data(), b.segment.motion.data(), t_ref);
    double worst = 0.0;
    for (int k = 0; k < kAxisChecks; ++k) {
      const double tk = t0_s + (t1_s - t0_s) * k / (kAxisChecks - 1);
      const Eigen::Vector3d xa = AxisNed(pa, tk), xb = AxisNed(pb, tk);
      worst = std::max(worst, std::atan2(xa.cross(xb).norm(), xa.dot(xb)));
    }
    return worst;
  };
  for (InitHypothesis& h : all) {
    if (result.hypotheses.size() >= options.max_hypotheses) break;
    bool dup = false;
    for (const InitHypothesis& kept : result.hypotheses)
      if (max_axis_angle(h, kept) < options.distinct_axis_rad) dup = true;
    if (!dup) result.hypotheses.push_back(std::move(h));
  }
  diag.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock0).count();
  return result;
}

}  // namespace spinaxis
