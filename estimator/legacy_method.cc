// \brief The report's method end to end (see legacy_method.h and docs/legacy.md).
#include "estimator/legacy_method.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <sstream>

#include "estimator/environment.h"
#include "estimator/extrema.h"
#include "estimator/legacy_closed_forms.h"
#include "estimator/lsqmag.h"
#include "estimator/preprocess.h"
#include "estimator/signal.h"
#include "estimator/solution_output.h"
#include "estimator/txl_search.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

using Clock = std::chrono::steady_clock;
using legacy::LegacyConeModel;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// Linear interpolation of v(t) (t increasing); nearest end outside.
double Interp(const std::vector<double>& t, const std::vector<double>& v, double x) {
  if (x <= t.front()) return v.front();
  if (x >= t.back()) return v.back();
  const size_t i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin());
  const double w = (x - t[i - 1]) / (t[i] - t[i - 1]);
  return v[i - 1] + w * (v[i] - v[i - 1]);
}

// Centred moving mean of a series over [x - width/2, x + width/2] (finite samples only): the
// "midpoint of the axial curve" of section 4.2 when width is one precession period.
class MovingMean {
 public:
  MovingMean(const std::vector<double>& t, const std::vector<double>& v) : t_(t) {
    sum_.assign(t.size() + 1, 0.0);
    cnt_.assign(t.size() + 1, 0.0);
    for (size_t i = 0; i < t.size(); ++i) {
      const bool ok = std::isfinite(v[i]);
      sum_[i + 1] = sum_[i] + (ok ? v[i] : 0.0);
      cnt_[i + 1] = cnt_[i] + (ok ? 1.0 : 0.0);
    }
  }
  double At(double x, double width) const {
    const size_t a = static_cast<size_t>(std::lower_bound(t_.begin(), t_.end(), x - width / 2) - t_.begin());
    const size_t b = static_cast<size_t>(std::upper_bound(t_.begin(), t_.end(), x + width / 2) - t_.begin());
    const double n = cnt_[b] - cnt_[a];
    return n > 0 ? (sum_[b] - sum_[a]) / n : NAN;
  }

 private:
  const std::vector<double>& t_;
  std::vector<double> sum_, cnt_;
};

// Zero-phase FIR low-pass with the ends held (the kernel has unit DC gain).
std::vector<double> Lowpass(const std::vector<double>& v, const std::vector<double>& kernel) {
  const int half = static_cast<int>(kernel.size() / 2);
  const int n = static_cast<int>(v.size());
  std::vector<double> out(v.size());
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int k = -half; k <= half; ++k) s += kernel[k + half] * v[std::clamp(i + k, 0, n - 1)];
    out[i] = s;
  }
  return out;
}

// Unit vectors p1, p2 perpendicular to the unit field h (NEU) for the azimuth of a precession
// axis about the field: p1 = the vertical's component perpendicular to h, p2 = h x p1 (physical).
void FieldBasis(const Eigen::Vector3d& h, Eigen::Vector3d* p1, Eigen::Vector3d* p2) {
  Eigen::Vector3d ref(0, 0, 1);
  if (std::abs(h.dot(ref)) > 0.99) ref = Eigen::Vector3d(1, 0, 0);
  *p1 = (ref - h.dot(ref) * h).normalized();
  *p2 = CrossN<double>(h, *p1);
}

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(CrossN<double>(a, b).norm(), a.dot(b));
}

// Phase psi of an axis e_N about the precession axis: e_N = e_r cos a + sin a (e_theta cos psi +
// e_phi sin psi) (Eq. 3.3-1).
double PhaseAbout(const ElAz& precession_axis, const Eigen::Vector3d& axis_N) {
  const legacy::PrecessionFrame f = legacy::MakePrecessionFrame(precession_axis);
  return std::atan2(axis_N.dot(f.e_phi_N), axis_N.dot(f.e_theta_N));
}

// The normalised channels of the whole series (section 2.6's sensor frame and body y/z).
struct Channels {
  std::vector<double> t, hx, hu, hw, hby, hbz, bx;  // bx: B_x(t) / |H| (axial bias, normalised)
};

// One piece of the attitude history.
struct Piece {
  std::string name;
  double t_begin_s = 0.0, t_end_s = 0.0;
  bool is_descent = false;
  LegacyConeModel model;  // constant cone (ascent, well-behaved)
  // Axial study of the piece (Appendix A).
  double alpha_rad = NAN, beta_H_rad = NAN, period_s = NAN;
  size_t n_cones = 0;
  double pitch_rms_rad = NAN;  // generated vs measured magnetic pitch over the piece
};

// Section 4.2's descent model: precession axis at azimuth zeta(t) about the field and at
// beta_H(t) = acos(midpoint(t) / cos alpha) from it; phase chi(t) interpolated between anchors.
struct DescentModel {
  double alpha_rad = 0.0, omega_rad_s = 0.0, period_s = 0.0;
  std::vector<double> zeta_t, zeta;  // anchors of the azimuth about the field [s], [rad]
  std::vector<double> chi_t, chi;    // anchors of the phase [s], [rad] (unwrapped)
  std::function<double(double)> beta_H;                 // [rad]
  std::function<Eigen::Vector3d(double)> field_unit_N;  // unit field
  Eigen::Vector3d PrecessionAxisN(double t) const {
    const Eigen::Vector3d h = field_unit_N(t);
    Eigen::Vector3d p1, p2;
    FieldBasis(h, &p1, &p2);
    const double z = Interp(zeta_t, zeta, t), b = beta_H(t);
    return (h * std::cos(b) + std::sin(b) * (std::cos(z) * p1 + std::sin(z) * p2)).normalized();
  }
  LegacyConeModel ModelAt(double t) const {
    LegacyConeModel m;
    m.precession_axis = ElAzFromN(PrecessionAxisN(t));
    m.alpha_rad = alpha_rad;
    m.omega0_rad_s = omega_rad_s;
    m.chi_rad = Interp(chi_t, chi, t);
    return m;
  }
};

// A discrete attitude point of the descent (section 4.2).
struct DescentPoint {
  std::string kind;  // "lunar angle" or "zero axial field"
  double t_s = 0.0;
  double lunar_angle_rad = NAN;
  ElAz axis;
  ElAz precession_axis;
  double zeta_rad = 0.0;
  double model_error_rad = NAN;  // angle between this axis and the final descent model's
};

JsonValue ElAzJson(const ElAz& a) {
  return JsonValue::MakeObject()
      .Set("el_deg", RadToDeg(a.el_rad))
      .Set("az_deg", RadToDeg(a.az_rad));
}

}  // namespace

void LegacyOptions::Check() const {
  auto fail = [](const std::string& what) { throw InputError("legacy options: " + what); };
  if (!(output_rate_hz > 0.0 && output_rate_hz <= 1000.0)) fail("output_rate_hz must be in (0, 1000]");
  if (t_begin_s >= 0.0 && t_end_s >= 0.0 && !(t_end_s > t_begin_s)) fail("t_end_s must be > t_begin_s");
  if (!(txl_time_half_width_s > 0.0 && txl_time_half_width_s <= 5.0))
    fail("txl_time_half_width_s must be in (0, 5] s");
  if (!(txl_angle_half_width_deg >= 0.0 && txl_angle_half_width_deg < 45.0))
    fail("txl_angle_half_width_deg must be in [0, 45) deg");
  if (!(txl_angle_step_deg > 0.0)) fail("txl_angle_step_deg must be > 0 deg");
  if (!(txl_max_phase_lag_deg > 0.0) || !(txl_lunar_tolerance_deg > 0.0))
    fail("the TxL check bounds must be > 0 deg");
  if (!(txl_min_lunar_fraction >= 0.0 && txl_min_lunar_fraction <= 1.0))
    fail("txl_min_lunar_fraction must be in [0, 1]");
  if (!(lowpass_cutoff_hz > 0.0)) fail("lowpass_cutoff_hz must be > 0 Hz");
  if (lowpass_half_taps < 0 || lowpass_half_taps > 10000) fail("lowpass_half_taps must be in [1, 10000], or 0 (auto)");
  if (!(lsqmag_half_range_mG >= 0.0 && lsqmag_step_mG > 0.0)) fail("LSQMAG grid: range >= 0, step > 0");
  if (lsqmag_half_range_mG / lsqmag_step_mG > 100.0) fail("LSQMAG grid: more than 201 values per axis");
  if (!(zero_axial_tolerance > 0.0 && zero_axial_tolerance < 0.5)) fail("zero_axial_tolerance must be in (0, 0.5)");
}

double RollFromLateralField(double axis_el_rad, double axis_az_rad, const Eigen::Vector3d& field_N,
                            double field_y_B, double field_z_B) {
  const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(axis_el_rad, axis_az_rad, 0.0);
  const Eigen::Vector3d h0 = BodyFromNeu(R0, field_N);
  const double perp0 = std::hypot(h0(1), h0(2));
  const double perp = std::hypot(field_y_B, field_z_B);
  if (!(perp0 > 1e-6 * field_N.norm()) || !(perp > 0.0)) {
    throw ComputationError("roll: the field is along the rocket axis, its lateral projection has "
                           "no direction");
  }
  return WrapTwoPi(std::atan2(h0(2), h0(1)) - std::atan2(field_z_B, field_y_B));
}

LegacySolution SolveLegacy(const FlightBundle& bundle, const LegacyOptions& o) {
  const auto t_start = Clock::now();
  o.Check();
  const FlightConfig& config = bundle.config;
  const MagnetometerSamples& mag = bundle.magnetometer;
  if (mag.size() < 1000) throw InputError("legacy method: fewer than 1000 magnetometer samples");
  if (!bundle.lunar_angles || bundle.lunar_angles->size() == 0) {
    throw InputError("legacy method: the TxL search (section 3.5) needs photometer lunar angles "
                     "(lunar_angles.csv) and the bundle has none");
  }
  std::shared_ptr<const Trajectory> trajectory = BundleTrajectory(bundle);
  const Environment env(config, trajectory);

  LegacySolution sol;
  double t0 = o.t_begin_s >= 0.0 ? o.t_begin_s : config.segments.window.start_s;
  double t1 = o.t_end_s >= 0.0 ? o.t_end_s : config.segments.window.end_s;
  t0 = std::max({t0, mag.t_s.front(), trajectory->StartTime()});
  t1 = std::min({t1, mag.t_s.back(), trajectory->EndTime()});
  if (!(t1 - t0 > 20.0)) {
    throw InputError("legacy method: the window [" + std::to_string(t0) + ", " + std::to_string(t1) +
                     "] s holds less than 20 s of magnetometer data (the cone needs a few "
                     "precession periods)");
  }
  sol.t_begin_s = t0;
  sol.t_end_s = t1;
  std::ostringstream rep;
  char buf[512];
  JsonValue summary = JsonValue::MakeObject();

  // ---- Segments: the longest one is the well-behaved portion (section 3); the ones before it
  // are the ascent sub-intervals (section 4.1), everything after it the descent (section 4.2). ----
  std::vector<double> edges = {t0};
  for (double b : config.segments.boundaries_s)
    if (b > t0 + 1.0 && b < t1 - 1.0) edges.push_back(b);
  edges.push_back(t1);
  size_t wb = 0;
  for (size_t i = 0; i + 1 < edges.size(); ++i)
    if (edges[i + 1] - edges[i] > edges[wb + 1] - edges[wb]) wb = i;
  const double wb0 = edges[wb], wb1 = edges[wb + 1];
  if (wb1 - wb0 < 20.0) throw InputError("legacy method: the well-behaved segment is shorter than 20 s");

  // ---- Section 2: low-pass (motor line), vendor curve, LSQMAG, B(t), H_u. ----
  std::vector<double> dts;
  for (size_t i = 1; i < mag.size(); i += 97) dts.push_back(mag.t_s[i] - mag.t_s[i - 1]);
  const double dt = Median(dts);
  if (o.lowpass_cutoff_hz >= 0.5 / dt) throw InputError("legacy options: lowpass_cutoff_hz is above the Nyquist rate");
  const int half = o.lowpass_half_taps > 0 ? o.lowpass_half_taps : SamplesAtRate(60, 1.0 / dt, 10000);
  const std::vector<double> kernel = LowpassKernel(o.lowpass_cutoff_hz, 1.0 / dt, half);
  MagnetometerSamples lp;
  lp.t_s = mag.t_s;
  lp.x_v = Lowpass(mag.x_v, kernel);
  lp.y_v = Lowpass(mag.y_v, kernel);
  lp.z_v = Lowpass(mag.z_v, kernel);

  PreprocessOptions po = DefaultPreprocessOptions(config);
  {  // Bias windows clipped to the data (the report's [305, 425) runs past a 400 s record).
    std::vector<TimeInterval> kept;
    for (TimeInterval w : po.bias.windows) {
      w.start_s = std::max(w.start_s, mag.t_s.front());
      w.end_s = std::min(w.end_s, mag.t_s.back());
      if (w.end_s - w.start_s > 10.0) kept.push_back(w);
    }
    if (kept.empty()) throw InputError("legacy method: no bias window (segments.bias_windows_s) overlaps the magnetometer data by 10 s");
    po.bias.windows = kept;
  }
  const EnvironmentTable table(env, std::max(mag.t_s.front(), trajectory->StartTime()),
                               std::min(mag.t_s.back(), trajectory->EndTime()), 0.1);
  const PreprocessedMagnetometer pre0 = PreprocessMagnetometer(lp, config, po);
  LsqmagResult lsq;
  {
    std::vector<double> x, y, z, h;
    for (size_t i = 0; i < mag.size(); i += 5) {
      const double t = mag.t_s[i];
      if (t < wb0 || t > wb1 || pre0.calibrated.any_out_of_range[i]) continue;
      x.push_back(pre0.calibrated.x.field_mG[i]);
      y.push_back(pre0.calibrated.y.field_mG[i]);
      z.push_back(pre0.calibrated.z.field_mG[i]);
      h.push_back(table.FieldN(t).norm());
    }
    LsqmagOptions lo;
    lo.grid.alpha_min_mG = Eigen::Vector3d::Constant(-o.lsqmag_half_range_mG);
    lo.grid.alpha_max_mG = Eigen::Vector3d::Constant(o.lsqmag_half_range_mG);
    lo.grid.alpha_step_mG = Eigen::Vector3d::Constant(o.lsqmag_step_mG);
    const LsqmagResult grid = LsqmagGridSearch(x, y, z, h, lo);
    lsq = grid;
    try {
      const LsqmagResult refined =
          LsqmagRefine(x, y, z, h, grid.correction.offset_mG, RefineOptionsFromGrid(lo.grid));
      if (refined.rms_mG < grid.rms_mG) {
        lsq = refined;
        lsq.n_trials = grid.n_trials;
        lsq.n_singular = grid.n_singular;
        lsq.optimum_on_grid_edge = grid.optimum_on_grid_edge;
      }
    } catch (const ComputationError&) {
      // keep the grid's optimum
    }
    std::snprintf(buf, sizeof buf,
                  "LSQMAG (section 2.5) over %.1f-%.1f s, %zu samples, %zu trials (%zu singular): "
                  "sqrt(A) = %.4f %.4f %.4f, alpha = %.2f %.2f %.2f mG, RMS %.3f mG%s\n",
                  wb0, wb1, lsq.n_samples, lsq.n_trials, lsq.n_singular, lsq.correction.sqrt_gain(0),
                  lsq.correction.sqrt_gain(1), lsq.correction.sqrt_gain(2), lsq.correction.offset_mG(0),
                  lsq.correction.offset_mG(1), lsq.correction.offset_mG(2), lsq.rms_mG,
                  lsq.optimum_on_grid_edge ? " (optimum on the grid edge!)" : "");
    rep << buf;
  }
  po.correction = lsq.correction;
  const PreprocessedMagnetometer pre = PreprocessMagnetometer(lp, config, po);

  // Normalised channels; lateral ones with B(t) removed, body y/z from the Y/Z mountings.
  Channels ch;
  {
    const Eigen::Vector3d Y = config.instruments.magnetometer_y.AxisB();
    const Eigen::Vector3d Z = config.instruments.magnetometer_z.AxisB();
    Eigen::Matrix2d A;
    A << Y(1), Y(2), Z(1), Z(2);
    if (std::abs(A.determinant()) < 1e-6)
      throw InputError("legacy method: the Y and Z magnetometers do not span the lateral plane");
    const Eigen::Matrix2d Ainv = A.inverse();
    const Eigen::Vector3d U = pre.phase_shift.u_axis_B;
    const Eigen::Vector3d W = Eigen::Vector3d::UnitX().cross(U);  // body frame is right-handed
    const size_t n = mag.size();
    ch.t = mag.t_s;
    ch.hx.resize(n);
    ch.hu.resize(n);
    ch.hw.resize(n);
    ch.hby.resize(n);
    ch.hbz.resize(n);
    ch.bx.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const double t = mag.t_s[i];
      const double hn = table.FieldN(t).norm();
      const bool bad = pre.calibrated.any_out_of_range[i] != 0;
      const double hx = pre.x_mG[i] / hn;
      const double hy = (pre.y_mG[i] - pre.bias_y(t)) / hn;
      const double hz = (pre.z_mG[i] - pre.bias_z(t)) / hn;
      const Eigen::Vector2d yz = Ainv * Eigen::Vector2d(hy - hx * Y(0), hz - hx * Z(0));
      const Eigen::Vector3d hB(hx, yz(0), yz(1));
      ch.hx[i] = bad ? NAN : hx;
      ch.hby[i] = bad ? NAN : yz(0);
      ch.hbz[i] = bad ? NAN : yz(1);
      ch.hu[i] = bad ? NAN : (pre.u_mG[i] - pre.bias_u(t)) / hn;
      ch.hw[i] = bad ? NAN : hB.dot(W);
      ch.bx[i] = pre.bias_x(t) / hn;
    }
  }
  auto at = [&](const std::vector<double>& v, double t) { return Interp(ch.t, v, t); };
  auto field_unit = [&](double t) -> Eigen::Vector3d { return table.FieldN(t).normalized(); };
  // Indices of the samples in [a, b] with a stride.
  auto range = [&](double a, double b, size_t stride) {
    std::vector<size_t> idx;
    const size_t first = static_cast<size_t>(std::lower_bound(ch.t.begin(), ch.t.end(), a) - ch.t.begin());
    for (size_t i = first; i < ch.t.size() && ch.t[i] <= b; i += stride) idx.push_back(i);
    return idx;
  };

  // ---- Appendix A, lateral channel: spin sense and the rotation rate. ----
  double spin_rate_field = 0.0;  // d(psi_B)/dt of the field's projection [rad/s]
  double rotation_period_s = NAN;
  {
    const std::vector<size_t> idx = range(wb0, wb1, 1);
    double prev = NAN, unwrapped = 0.0, st = 0, sp = 0, stt = 0, stp = 0, n = 0;
    std::vector<double> tt, hy, zero;
    for (size_t i : idx) {
      if (!std::isfinite(ch.hby[i])) continue;
      const double psi = std::atan2(ch.hbz[i], ch.hby[i]);
      unwrapped = std::isfinite(prev) ? unwrapped + WrapPi(psi - prev) : psi;
      prev = psi;
      const double t = ch.t[i] - wb0;
      st += t; sp += unwrapped; stt += t * t; stp += t * unwrapped; n += 1;
      tt.push_back(ch.t[i]);
      hy.push_back(ch.hby[i]);
      zero.push_back(0.0);
    }
    spin_rate_field = (n * stp - st * sp) / (n * stt - st * st);
    ExtremaOptions eo;
    eo.kind = ExtremumKind::kMaximum;
    eo.choose_k = true;
    eo.assumed_period_s = 2 * kPi / std::abs(spin_rate_field);
    const ExtremaResult lat = FindExtrema(tt, hy, zero, eo);
    rotation_period_s = lat.mean_delta_t_s;
    std::snprintf(buf, sizeof buf,
                  "rotation (Appendix A, lateral channel): mean Delta T_M %.5f s over %zu extrema "
                  "(%zu flagged); field turns at %.2f deg/s in the body, so the spin is %s\n",
                  rotation_period_s, lat.extrema.size(), lat.n_delta_flagged,
                  RadToDeg(spin_rate_field), spin_rate_field < 0 ? "right-handed about +x" : "left-handed about +x");
    rep << buf;
  }
  // The axial channel keeps a ripple at the spin rate (the induced fields b1..b9 couple the
  // spinning lateral field into it): a moving mean over one rotation removes it, which gives the
  // smooth axial curve that Appendix A's parabolas and the pitch comparison need.
  {
    const double w = std::isfinite(rotation_period_s) ? rotation_period_s : 2 * kPi / std::abs(spin_rate_field);
    const MovingMean mm(ch.t, ch.hx);
    std::vector<double> smooth(ch.hx.size());
    for (size_t i = 0; i < ch.hx.size(); ++i) smooth[i] = std::isfinite(ch.hx[i]) ? mm.At(ch.t[i], w) : NAN;
    ch.hx = std::move(smooth);
  }
  // A prolate spinning body cones about L in the sense of its spin (L . x > 0): omega_0 > 0 when
  // the spin is right-handed about +x, i.e. when the field turns negatively in the body.
  const double omega_sign = spin_rate_field < 0 ? 1.0 : -1.0;

  // Appendix A on the axial channel over [a, b] with bias `bias` (per sample, normalised).
  auto axial_study = [&](double a, double b, const std::function<double(size_t)>& bias, double period_guess) {
    const std::vector<size_t> idx = range(a, b, 3);
    std::vector<double> tt, v, bb;
    for (size_t i : idx) {
      tt.push_back(ch.t[i]);
      v.push_back(ch.hx[i]);
      bb.push_back(bias(i));
    }
    ExtremaOptions eo;
    eo.choose_k = true;
    eo.min_region_points = 5;
    if (period_guess > 0) {
      eo.assumed_period_s = period_guess;
      eo.period_tolerance_fraction = 0.3;
    }
    return AnalyzeAxialChannel(tt, v, bb, eo);
  };
  auto proper_maxima = [](const AxialAnalysis& a) {
    std::vector<double> tm;
    for (const Extremum& e : a.maxima.extrema)
      if (e.proper) tm.push_back(e.t_s);
    return tm;
  };

  // ---- Section 3: the well-behaved segment. ----
  // Pass 1 with the bias-window B_x(t) gives the precession period (median Delta T_M); pass 2
  // uses the midpoint of the axial curve (moving mean over one period) as the crossing level:
  // the quadratic B_x(t) through 120 s means follows the midpoint too loosely near the segment's
  // ends (the descent's drifting cone enters the last window), and then the crossings fail.
  MovingMean hx_mean(ch.t, ch.hx);
  double period_guess = NAN;
  {
    const AxialAnalysis pass1 = axial_study(wb0, wb1, [&](size_t i) { return ch.bx[i]; }, 0.0);
    std::vector<double> d;
    for (const Extremum& e : pass1.maxima.extrema)
      if (std::isfinite(e.delta_t_s)) d.push_back(e.delta_t_s);
    for (const Extremum& e : pass1.minima.extrema)
      if (std::isfinite(e.delta_t_s)) d.push_back(e.delta_t_s);
    period_guess = Median(d);
    if (!std::isfinite(period_guess)) {
      throw ComputationError("legacy method: Appendix A found fewer than two like extrema of the "
                             "axial magnetometer in the well-behaved segment (no precession period)");
    }
  }
  const AxialAnalysis axial = axial_study(
      wb0, wb1, [&](size_t i) { return hx_mean.At(ch.t[i], period_guess); }, period_guess);
  if (axial.cones.empty() || !std::isfinite(axial.precession_period_s)) {
    throw ComputationError("legacy method: Appendix A found no maximum/minimum pair of the axial "
                           "magnetometer in the well-behaved segment (no cone angle)");
  }
  const double alpha = axial.mean_alpha_rad, beta_H = axial.mean_beta_h_rad;
  const double period = axial.precession_period_s;
  const double omega0 = omega_sign * 2 * kPi / period;
  const std::vector<double> maxima = proper_maxima(axial);
  std::snprintf(buf, sizeof buf,
                "axial channel (Appendix A, Eqs. 3.4.2-4/5) over %.1f-%.1f s: %zu cones, alpha "
                "%.2f deg, beta_H %.2f deg, precession period %.4f s (omega_0 %.3f deg/s), k %.4f\n",
                wb0, wb1, axial.cones.size(), RadToDeg(alpha), RadToDeg(beta_H), period,
                RadToDeg(omega0), axial.maxima.k_used);
  rep << buf;

  TxlProblem txp;
  txp.field_N = [&](double t) { return table.FieldN(t); };
  txp.moon_N = [&](double t) { return table.MoonN(t); };
  for (double t : bundle.lunar_sensor.t_s) {
    if (t < wb0 || t > wb1) continue;
    TxlReadout r;
    r.t_s = t;
    r.h_x = at(ch.hx, t);
    r.h_u = at(ch.hu, t);
    r.h_w = at(ch.hw, t);
    r.axial_slope_per_s = (at(ch.hx, t + 0.05) - at(ch.hx, t - 0.05)) / 0.1;
    if (std::isfinite(r.h_x) && std::isfinite(r.h_u) && std::isfinite(r.h_w)) txp.readouts.push_back(r);
  }
  const LunarAngles& la = *bundle.lunar_angles;
  for (size_t k = 0; k < la.size(); ++k)
    if (la.t_s[k] >= wb0 && la.t_s[k] <= wb1) txp.lunar_angles.push_back({la.t_s[k], la.angle_rad[k]});
  for (double t = wb0; t <= wb1; t += 0.2) {
    const double hx = at(ch.hx, t);
    if (!std::isfinite(hx)) continue;
    txp.pitch_t_s.push_back(t);
    txp.measured_pitch_rad.push_back(std::acos(std::clamp(hx, -1.0, 1.0)));
  }
  txp.alpha_rad = alpha;
  txp.beta_H_rad = beta_H;
  txp.omega0_rad_s = omega0;
  txp.axial_maxima_t_s = maxima;
  TxlOptions txo;
  txo.time_half_width_s = o.txl_time_half_width_s;
  txo.angle_half_width_rad = DegToRad(o.txl_angle_half_width_deg);
  txo.angle_step_rad = DegToRad(o.txl_angle_step_deg);
  txo.max_phase_lag_rad = DegToRad(o.txl_max_phase_lag_deg);
  txo.lunar_tolerance_rad = DegToRad(o.txl_lunar_tolerance_deg);
  txo.min_lunar_fraction = o.txl_min_lunar_fraction;
  const auto t_txl = Clock::now();
  const TxlResult txl = TxlSearch(txp, txo);
  const double seconds_txl = Seconds(t_txl, Clock::now());
  const TxlCandidate& best = txl.chosen();
  sol.txl_table = TxlTable(txl, o.txl_table_rows);

  std::vector<Piece> pieces(edges.size() - 1);
  for (size_t i = 0; i + 1 < edges.size(); ++i) {
    pieces[i].t_begin_s = edges[i];
    pieces[i].t_end_s = edges[i + 1];
  }
  pieces[wb].name = "well-behaved (section 3)";
  pieces[wb].model = best.model;
  pieces[wb].alpha_rad = alpha;
  pieces[wb].beta_H_rad = beta_H;
  pieces[wb].period_s = period;
  pieces[wb].n_cones = axial.cones.size();

  // ---- Section 4.1: ascent sub-intervals, backwards from the well-behaved segment. ----
  JsonValue ascent_json = JsonValue::MakeArray();
  for (size_t k = wb; k-- > 0;) {
    Piece& p = pieces[k];
    p.name = "ascent (section 4.1)";
    const Piece& next = pieces[k + 1];
    const double tr = p.t_end_s;
    const Eigen::Vector3d eN = legacy::GeneratedAxisN(next.model, tr);
    const AxialAnalysis aa = axial_study(
        p.t_begin_s, p.t_end_s, [&](size_t i) { return hx_mean.At(ch.t[i], next.period_s); }, next.period_s);
    p.alpha_rad = aa.cones.empty() ? next.alpha_rad : aa.mean_alpha_rad;
    p.beta_H_rad = aa.cones.empty() ? next.beta_H_rad : aa.mean_beta_h_rad;
    p.period_s = std::isfinite(aa.precession_period_s) ? aa.precession_period_s : next.period_s;
    p.n_cones = aa.cones.size();
    const Eigen::Vector3d H = field_unit(tr);
    // e_N must lie on the cone: |gamma_1 - alpha| <= beta_H <= gamma_1 + alpha.
    const double gamma1 = AngleBetween(H, eN);
    const double beta = std::clamp(p.beta_H_rad, std::abs(gamma1 - p.alpha_rad) + 1e-6,
                                   std::min(gamma1 + p.alpha_rad, 2 * kPi - gamma1 - p.alpha_rad) - 1e-6);
    const legacy::PrecessionAxisSolution ps = legacy::PrecessionAxis(H, ElAzFromN(eN), p.alpha_rad, beta);
    double slope = (at(ch.hx, tr) - at(ch.hx, tr - 0.1)) / 0.1;
    if (slope == 0.0 || !std::isfinite(slope)) slope = 1e-12;
    const ElAz sign_rule_root = ps.ForAxialSlope(slope, omega_sign).axis;
    // The report only says the result "satisfied the data requirements of the axial
    // magnetometer": of the two roots of Eqs. 3.2 and the two phases (continuity with the
    // reference orientation at tr, or chi from the sub-interval's axial maximum nearest tr as in
    // section 3.3), the combination with the least magnetic pitch RMS over the sub-interval is
    // kept. The sign rule's root wins ties.
    const std::vector<double> sub_maxima = proper_maxima(aa);
    double best_rms = INFINITY;
    for (int root = 0; root < 2; ++root) {
      for (int phase = 0; phase < 2; ++phase) {
        LegacyConeModel m;
        m.precession_axis = root == 0 ? sign_rule_root
                                      : (ps.roots[0].axis.az_rad == sign_rule_root.az_rad &&
                                                 ps.roots[0].axis.el_rad == sign_rule_root.el_rad
                                             ? ps.roots[1].axis
                                             : ps.roots[0].axis);
        m.alpha_rad = p.alpha_rad;
        m.omega0_rad_s = omega_sign * 2 * kPi / p.period_s;
        if (phase == 0) {
          m.chi_rad = PhaseAbout(m.precession_axis, eN) - m.omega0_rad_s * tr;
        } else {
          if (sub_maxima.empty()) continue;
          const double tm = sub_maxima.back();
          m.chi_rad = legacy::PhaseChiFromAxialMaximum(table.FieldN(tm), m.precession_axis, m.omega0_rad_s, tm);
        }
        double s2 = 0;
        size_t n = 0;
        for (double t = p.t_begin_s; t < p.t_end_s; t += 0.2) {
          const double hx = at(ch.hx, t);
          if (!std::isfinite(hx)) continue;
          s2 += std::pow(std::acos(std::clamp(legacy::SimulatedMagneticCosine(m, field_unit(t), t), -1.0, 1.0)) -
                             std::acos(std::clamp(hx, -1.0, 1.0)), 2);
          ++n;
        }
        const double rms = std::sqrt(s2 / std::max<size_t>(n, 1));
        if (rms < best_rms - 1e-9) {
          best_rms = rms;
          p.model = m;
        }
      }
    }
    p.beta_H_rad = beta;
    ascent_json.Push(JsonValue::MakeObject()
                         .Set("interval_s", JsonValue::NumberArray({p.t_begin_s, p.t_end_s}))
                         .Set("reference_time_s", tr)
                         .Set("reference_axis", ElAzJson(ElAzFromN(eN)))
                         .Set("alpha_deg", RadToDeg(p.alpha_rad))
                         .Set("beta_H_deg", RadToDeg(beta))
                         .Set("apparent_period_s", p.period_s)
                         .Set("cones_found", static_cast<long long>(p.n_cones))
                         .Set("precession_axis", ElAzJson(p.model.precession_axis)));
  }

  // ---- Section 4.2: the descent. ----
  DescentModel dm;
  std::vector<DescentPoint> dpoints;
  const bool has_descent = wb + 1 < pieces.size();
  const double dc = wb1;
  if (has_descent) {
    const Piece& w = pieces[wb];
    const AxialAnalysis da = axial_study(dc - w.period_s, t1, [&](size_t i) { return hx_mean.At(ch.t[i], w.period_s); }, w.period_s);
    dm.alpha_rad = da.cones.empty() ? w.alpha_rad : da.mean_alpha_rad;
    dm.period_s = std::isfinite(da.precession_period_s) ? da.precession_period_s : w.period_s;
    dm.omega_rad_s = omega_sign * 2 * kPi / dm.period_s;
    dm.field_unit_N = field_unit;
    const double ca = std::cos(dm.alpha_rad), P = dm.period_s;
    dm.beta_H = [&hx_mean, ca, P](double t) {
      return std::acos(std::clamp(hx_mean.At(t, P) / ca, -1.0, 1.0));
    };
    auto zeta_of = [&](const Eigen::Vector3d& e_r, double t) {
      Eigen::Vector3d p1, p2;
      FieldBasis(field_unit(t), &p1, &p2);
      return std::atan2(e_r.dot(p2), e_r.dot(p1));
    };
    const Eigen::Vector3d er_wb = UnitNFromElAz(w.model.precession_axis.el_rad, w.model.precession_axis.az_rad);
    dm.zeta_t.push_back(dc);
    dm.zeta.push_back(zeta_of(er_wb, dc));
    // Discrete points: direct lunar angles and zero axial field readouts.
    auto add_point = [&](const std::string& kind, double t, const legacy::MoonInSensorPlane& mp, double angle) {
      const Eigen::Vector3d H = table.FieldN(t), M = table.MoonN(t);
      legacy::LunarReadoutReadings rd;
      rd.h_x = std::clamp(at(ch.hx, t), -1.0, 1.0);
      rd.m_x = mp.m_x;
      rd.m_u = mp.m_u;
      rd.h_u = at(ch.hu, t);
      DescentPoint dp;
      dp.kind = kind;
      dp.t_s = t;
      dp.lunar_angle_rad = angle;
      const legacy::ReadoutAxisSolution as = legacy::AxisAtLunarReadout(H, M, rd);
      dp.axis = as.ForMeasuredHw(at(ch.hw, t)).axis;
      const Eigen::Vector3d eN = UnitNFromElAz(dp.axis.el_rad, dp.axis.az_rad);
      const double gamma1 = AngleBetween(H.normalized(), eN);
      const double beta = std::clamp(dm.beta_H(t), std::abs(gamma1 - dm.alpha_rad) + 1e-6,
                                     std::min(gamma1 + dm.alpha_rad, 2 * kPi - gamma1 - dm.alpha_rad) - 1e-6);
      const legacy::PrecessionAxisSolution ps = legacy::PrecessionAxis(H, dp.axis, dm.alpha_rad, beta);
      double slope = (at(ch.hx, t + 0.05) - at(ch.hx, t - 0.05)) / 0.1;
      if (slope == 0.0 || !std::isfinite(slope)) slope = 1e-12;
      dp.precession_axis = ps.ForAxialSlope(slope, omega_sign).axis;
      dp.zeta_rad = zeta_of(UnitNFromElAz(dp.precession_axis.el_rad, dp.precession_axis.az_rad), t);
      dpoints.push_back(dp);
    };
    std::vector<double> readout_t;
    for (double t : bundle.lunar_sensor.t_s)
      if (t >= dc && t <= t1) readout_t.push_back(t);
    for (size_t k = 0; k < bundle.lunar_sensor.size(); ++k) {
      const double t = bundle.lunar_sensor.t_s[k];
      const double a = bundle.lunar_sensor.angle_rad[k];
      if (t < dc || t > t1 || !std::isfinite(a)) continue;
      try {
        add_point("lunar angle", t, legacy::MoonFromLunarSensorAngle(a), a);
      } catch (const std::exception&) {
        // inconsistent readings at this readout: skip it
      }
    }
    // Zero crossings of the axial channel, and the readout nearest each.
    const std::vector<size_t> idx = range(dc, t1, 3);
    for (size_t j = 1; j < idx.size(); ++j) {
      const double a = ch.hx[idx[j - 1]], b = ch.hx[idx[j]];
      if (!(std::isfinite(a) && std::isfinite(b)) || (a < 0) == (b < 0)) continue;
      const double tz = ch.t[idx[j - 1]] + (ch.t[idx[j]] - ch.t[idx[j - 1]]) * a / (a - b);
      auto it = std::lower_bound(readout_t.begin(), readout_t.end(), tz);
      double tr = NAN;
      if (it != readout_t.end()) tr = *it;
      if (it != readout_t.begin() && (!std::isfinite(tr) || tz - *(it - 1) < tr - tz)) tr = *(it - 1);
      if (!std::isfinite(tr) || std::abs(at(ch.hx, tr)) > o.zero_axial_tolerance) continue;
      try {
        const legacy::MoonInSensorPlane mp =
            legacy::MoonFromZeroAxialChannel(table.FieldN(tr), table.MoonN(tr), at(ch.hu, tr));
        add_point("zero axial field", tr, mp, NAN);
      } catch (const std::exception&) {
        // |H_u| too small or (H.M)/H_u out of range: not usable
      }
    }
    std::sort(dpoints.begin(), dpoints.end(),
              [](const DescentPoint& a, const DescentPoint& b) { return a.t_s < b.t_s; });
    // Anchors of zeta: points within 2 s of each other are averaged (circular mean).
    for (size_t i = 0; i < dpoints.size();) {
      size_t j = i;
      double s = 0, c = 0, tm = 0;
      while (j < dpoints.size() && dpoints[j].t_s - dpoints[i].t_s <= 2.0) {
        s += std::sin(dpoints[j].zeta_rad);
        c += std::cos(dpoints[j].zeta_rad);
        tm += dpoints[j].t_s;
        ++j;
      }
      tm /= static_cast<double>(j - i);
      const double z = std::atan2(s, c);
      if (tm > dm.zeta_t.back() + 1e-3) {
        dm.zeta_t.push_back(tm);
        dm.zeta.push_back(dm.zeta.back() + WrapPi(z - dm.zeta.back()));
      }
      i = j;
    }
    // Phase anchors: continuity with the well-behaved axis at dc, then every axial maximum.
    {
      const Eigen::Vector3d e_wb = legacy::GeneratedAxisN(w.model, dc);
      dm.chi_t.push_back(dc);
      dm.chi.push_back(PhaseAbout(ElAzFromN(dm.PrecessionAxisN(dc)), e_wb) - dm.omega_rad_s * dc);
      for (double tm : proper_maxima(da)) {
        if (tm <= dc + 0.5) continue;
        const Eigen::Vector3d H = field_unit(tm);
        const ElAz er = ElAzFromN(dm.PrecessionAxisN(tm));
        const legacy::PrecessionFrame f = legacy::MakePrecessionFrame(er);
        const double chi = std::atan2(H.dot(f.e_phi_N), H.dot(f.e_theta_N)) - dm.omega_rad_s * tm;
        dm.chi_t.push_back(tm);
        dm.chi.push_back(dm.chi.back() + WrapPi(chi - dm.chi.back()));
      }
    }
    for (size_t i = wb + 1; i < pieces.size(); ++i) {
      pieces[i].name = "descent (section 4.2)";
      pieces[i].is_descent = true;
      pieces[i].alpha_rad = dm.alpha_rad;
      pieces[i].period_s = dm.period_s;
      pieces[i].n_cones = da.cones.size();
    }
  }

  // ---- The attitude history. ----
  auto piece_of = [&](double t) {
    size_t k = 0;
    while (k + 1 < pieces.size() && t >= pieces[k].t_end_s) ++k;
    return k;
  };
  auto axis_at = [&](double t) -> Eigen::Vector3d {
    const Piece& p = pieces[piece_of(t)];
    return p.is_descent ? legacy::GeneratedAxisN(dm.ModelAt(t), t) : legacy::GeneratedAxisN(p.model, t);
  };
  for (DescentPoint& dp : dpoints)
    dp.model_error_rad = AngleBetween(axis_at(dp.t_s), UnitNFromElAz(dp.axis.el_rad, dp.axis.az_rad));
  // Generated vs measured magnetic pitch per piece.
  for (Piece& p : pieces) {
    double s2 = 0;
    size_t n = 0;
    for (double t = p.t_begin_s; t < p.t_end_s; t += 0.2) {
      const double hx = at(ch.hx, t);
      if (!std::isfinite(hx)) continue;
      const double g = AngleBetween(axis_at(t), field_unit(t));
      s2 += std::pow(g - std::acos(std::clamp(hx, -1.0, 1.0)), 2);
      ++n;
    }
    p.pitch_rms_rad = n ? std::sqrt(s2 / n) : NAN;
  }
  const double step = 1.0 / o.output_rate_hz;
  sol.attitude.extra_names = {"legacy_piece", "measured_magnetic_pitch_deg", "generated_magnetic_pitch_deg"};
  sol.attitude.extra_values.assign(3, {});
  double last_roll = 0.0;
  const long n_rows = static_cast<long>(std::floor((t1 - t0) / step + 1e-9)) + 1;
  for (long k = 0; k < n_rows; ++k) {
    const double t = t0 + k * step;
    const Eigen::Vector3d e = axis_at(t);
    const ElAz ea = ElAzFromN(e);
    const Eigen::Vector3d H = table.FieldN(t);
    double roll = last_roll;
    try {
      const double by = at(ch.hby, t), bz = at(ch.hbz, t);
      if (std::isfinite(by) && std::isfinite(bz)) roll = RollFromLateralField(ea.el_rad, ea.az_rad, H, by, bz);
    } catch (const ComputationError&) {
      // field along the axis: keep the last roll
    }
    last_roll = roll;
    SolutionAttitudeRow row;
    row.attitude = AttitudeSampleFromRotation(t, RotationNedFromAxisRoll(ea.el_rad, ea.az_rad, roll));
    row.sigma_axis_rad = row.cov_ee_rad2 = row.cov_ea_rad2 = row.cov_aa_rad2 = NAN;
    sol.attitude.rows.push_back(row);
    sol.attitude.extra_values[0].push_back(static_cast<double>(piece_of(t)));
    const double hx = at(ch.hx, t);
    sol.attitude.extra_values[1].push_back(std::isfinite(hx) ? RadToDeg(std::acos(std::clamp(hx, -1.0, 1.0))) : NAN);
    sol.attitude.extra_values[2].push_back(RadToDeg(AngleBetween(e, H.normalized())));
  }

  // ---- Report and summary. ----
  rep << sol.txl_table;
  std::snprintf(buf, sizeof buf,
                "chosen pair: photometer %.3f s (L_pk %.1f deg), readout %.3f s, L %.1f deg -> axis "
                "el %.2f az %.2f deg, precession axis el %.2f az %.2f deg, pitch RMS %.3f deg%s\n",
                best.t_photometer_s, RadToDeg(best.l_pk_rad), best.t_readout_s,
                RadToDeg(best.lunar_angle_rad), RadToDeg(best.axis.el_rad), RadToDeg(best.axis.az_rad),
                RadToDeg(best.model.precession_axis.el_rad), RadToDeg(best.model.precession_axis.az_rad),
                RadToDeg(best.pitch_rms_rad), txl.all_checks_passed ? "" : " (failed a behavioural check)");
  rep << buf;
  JsonValue pieces_json = JsonValue::MakeArray();
  for (size_t i = 0; i < pieces.size(); ++i) {
    const Piece& p = pieces[i];
    JsonValue pj = JsonValue::MakeObject()
                       .Set("name", p.name)
                       .Set("interval_s", JsonValue::NumberArray({p.t_begin_s, p.t_end_s}))
                       .Set("alpha_deg", JsonValue::NumberOrNull(RadToDeg(p.alpha_rad)))
                       .Set("beta_H_deg", JsonValue::NumberOrNull(RadToDeg(p.beta_H_rad)))
                       .Set("precession_period_s", JsonValue::NumberOrNull(p.period_s))
                       .Set("cones_found", static_cast<long long>(p.n_cones))
                       .Set("magnetic_pitch_rms_deg", JsonValue::NumberOrNull(RadToDeg(p.pitch_rms_rad)));
    if (!p.is_descent) {
      pj.Set("precession_axis", ElAzJson(p.model.precession_axis))
          .Set("omega0_deg_s", RadToDeg(p.model.omega0_rad_s))
          .Set("chi_deg", RadToDeg(p.model.chi_rad));
    }
    double jump = NAN;
    if (i > 0) jump = RadToDeg(AngleBetween(axis_at(p.t_begin_s - 1e-6), axis_at(p.t_begin_s)));
    pj.Set("axis_jump_at_start_deg", JsonValue::NumberOrNull(jump));
    pieces_json.Push(std::move(pj));
    std::snprintf(buf, sizeof buf,
                  "  %-24s %7.1f-%7.1f s: alpha %6.2f deg, period %7.3f s, pitch RMS %6.3f deg, jump "
                  "at start %s deg\n",
                  p.name.c_str(), p.t_begin_s, p.t_end_s, RadToDeg(p.alpha_rad), p.period_s,
                  RadToDeg(p.pitch_rms_rad), std::isfinite(jump) ? std::to_string(jump).substr(0, 5).c_str() : "-");
    rep << buf;
  }
  JsonValue dpj = JsonValue::MakeArray();
  for (const DescentPoint& dp : dpoints) {
    dpj.Push(JsonValue::MakeObject()
                 .Set("kind", dp.kind)
                 .Set("t_s", dp.t_s)
                 .Set("lunar_angle_deg", JsonValue::NumberOrNull(RadToDeg(dp.lunar_angle_rad)))
                 .Set("axis", ElAzJson(dp.axis))
                 .Set("precession_axis", ElAzJson(dp.precession_axis))
                 .Set("axis_minus_model_deg", RadToDeg(dp.model_error_rad)));
  }
  if (has_descent) {
    size_t n_lunar = 0, n_zero = 0;
    for (const DescentPoint& dp : dpoints) (dp.kind == "lunar angle" ? n_lunar : n_zero)++;
    std::snprintf(buf, sizeof buf,
                  "descent (section 4.2): %zu direct lunar angle points, %zu zero axial field "
                  "points, %zu azimuth anchors, %zu phase anchors\n",
                  n_lunar, n_zero, dm.zeta_t.size(), dm.chi_t.size());
    rep << buf;
  }
  auto bias_json = [](const BiasQuadratic& b) {
    return JsonValue::NumberArray({b.a, b.b, b.c});
  };
  summary.Set("stated_accuracy_deg", 4.0)
      .Set("accuracy_note", "the report's method gives no covariance: the sigma columns of "
                            "attitude.csv are empty; its stated accuracy is +-4 deg (sections 3.5, 4)")
      .Set("lsqmag", JsonValue::MakeObject()
                         .Set("sqrt_gain", JsonValue::NumberArray({lsq.correction.sqrt_gain(0), lsq.correction.sqrt_gain(1), lsq.correction.sqrt_gain(2)}))
                         .Set("alpha_mG", JsonValue::NumberArray({lsq.correction.offset_mG(0), lsq.correction.offset_mG(1), lsq.correction.offset_mG(2)}))
                         .Set("rms_mG", lsq.rms_mG)
                         .Set("samples", static_cast<long long>(lsq.n_samples))
                         .Set("trials", static_cast<long long>(lsq.n_trials))
                         .Set("singular_trials", static_cast<long long>(lsq.n_singular))
                         .Set("optimum_on_grid_edge", lsq.optimum_on_grid_edge))
      .Set("bias_quadratics_mG", JsonValue::MakeObject()
                                     .Set("note", "B(t) = a t^2 + b t + c, [a, b, c] in mG/s^2, mG/s, mG")
                                     .Set("x", bias_json(pre.bias_x))
                                     .Set("y", bias_json(pre.bias_y))
                                     .Set("z", bias_json(pre.bias_z))
                                     .Set("u", bias_json(pre.bias_u)))
      .Set("rotation", JsonValue::MakeObject()
                           .Set("lateral_mean_delta_t_s", JsonValue::NumberOrNull(rotation_period_s))
                           .Set("field_rate_in_body_deg_s", RadToDeg(spin_rate_field))
                           .Set("omega0_sign", omega_sign))
      .Set("cone", JsonValue::MakeObject()
                       .Set("alpha_deg", RadToDeg(alpha))
                       .Set("beta_H_deg", RadToDeg(beta_H))
                       .Set("precession_period_s", period)
                       .Set("omega0_deg_s", RadToDeg(omega0))
                       .Set("cones", static_cast<long long>(axial.cones.size()))
                       .Set("axial_maxima", static_cast<long long>(maxima.size()))
                       .Set("k_used", axial.maxima.k_used))
      .Set("txl", JsonValue::MakeObject()
                      .Set("pairs", static_cast<long long>(txl.candidates.size()))
                      .Set("passing", static_cast<long long>(txl.n_passing))
                      .Set("geometry_failures", static_cast<long long>(txl.n_geometry_failures))
                      .Set("photometer_times", static_cast<long long>(txl.n_photometer_times))
                      .Set("all_checks_passed", txl.all_checks_passed)
                      .Set("chosen", JsonValue::MakeObject()
                                         .Set("t_photometer_s", best.t_photometer_s)
                                         .Set("l_pk_deg", RadToDeg(best.l_pk_rad))
                                         .Set("t_readout_s", best.t_readout_s)
                                         .Set("lunar_angle_deg", RadToDeg(best.lunar_angle_rad))
                                         .Set("axis", ElAzJson(best.axis))
                                         .Set("precession_axis", ElAzJson(best.model.precession_axis))
                                         .Set("chi_deg", RadToDeg(best.model.chi_rad))
                                         .Set("pitch_rms_deg", RadToDeg(best.pitch_rms_rad))
                                         .Set("mean_abs_lag_deg", RadToDeg(best.mean_abs_lag_rad))
                                         .Set("lunar_fraction", best.lunar_fraction)
                                         .Set("lunar_rms_deg", RadToDeg(best.lunar_rms_rad))))
      .Set("ascent", std::move(ascent_json))
      .Set("descent_points", std::move(dpj))
      .Set("pieces", std::move(pieces_json));
  sol.seconds_total = Seconds(t_start, Clock::now());
  summary.Set("timing_s", JsonValue::MakeObject().Set("total", sol.seconds_total).Set("txl_search", seconds_txl));
  sol.summary = std::move(summary);
  sol.report = rep.str();
  std::snprintf(buf, sizeof buf,
                "legacy solution over %.1f-%.1f s: TxL pair (readout %.3f s, L %.1f deg) of %zu, "
                "well-behaved pitch RMS %.3f deg%s; %.2f s\n",
                t0, t1, best.t_readout_s, RadToDeg(best.lunar_angle_rad), txl.candidates.size(),
                RadToDeg(pieces[wb].pitch_rms_rad),
                txl.all_checks_passed ? "" : " (no pair passed every check)", sol.seconds_total);
  sol.headline = buf;
  return sol;
}

void WriteLegacySolution(const FlightBundle& bundle, const LegacySolution& sol, const LegacyOptions& o,
                         std::uint64_t seed, const std::string& out_dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir + ": cannot create the solution folder: " + ec.message());
  WriteAttitudeCsv((fs::path(out_dir) / kAttitudeCsvName).string(), sol.attitude);
  WriteSolutionAngles(bundle, sol.attitude, (fs::path(out_dir) / kAnglesCsvName).string());
  JsonValue summary = SummaryProvenance(bundle.config, seed);
  summary.Set("method", "legacy")
      .Set("model", "the 1974 report's stepwise method: LSQMAG + B(t), Appendix A extrema, TxL "
                    "search (section 3.5) for a constant cone (Eqs. 3.3) on the well-behaved "
                    "segment, section 4 on ascent and descent (docs/legacy.md)")
      .Set("window_s", JsonValue::NumberArray({sol.t_begin_s, sol.t_end_s}));
  for (const char* key : {"stated_accuracy_deg", "accuracy_note", "lsqmag", "bias_quadratics_mG",
                          "rotation", "cone", "txl", "ascent", "descent_points", "pieces", "timing_s"}) {
    if (const JsonValue* v = sol.summary.Find(key)) summary.Set(key, *v);
  }
  summary.Set("options", JsonValue::MakeObject()
                             .Set("output_rate_hz", o.output_rate_hz)
                             .Set("txl_time_half_width_s", o.txl_time_half_width_s)
                             .Set("txl_angle_half_width_deg", o.txl_angle_half_width_deg)
                             .Set("txl_angle_step_deg", o.txl_angle_step_deg)
                             .Set("txl_max_phase_lag_deg", o.txl_max_phase_lag_deg)
                             .Set("txl_lunar_tolerance_deg", o.txl_lunar_tolerance_deg)
                             .Set("txl_min_lunar_fraction", o.txl_min_lunar_fraction)
                             .Set("lowpass_cutoff_hz", o.lowpass_cutoff_hz)
                             .Set("lsqmag_half_range_mG", o.lsqmag_half_range_mG)
                             .Set("lsqmag_step_mG", o.lsqmag_step_mG)
                             .Set("zero_axial_tolerance", o.zero_axial_tolerance));
  WriteSummaryJson((fs::path(out_dir) / "summary.json").string(), summary);
}

std::string LegacySolutionText(const LegacySolution& s) {
  std::ostringstream out;
  out << s.headline << s.report;
  return out.str();
}

}  // namespace spinaxis
