// \brief Gyroscopic attitude platforms (section 1): implementation of models/gyro_platform.h.
#include "models/gyro_platform.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool Finite(double x) { return std::isfinite(x); }

void RequireFinite(double x, const std::string& what) {
  if (!Finite(x)) throw InputError(what + " must be finite (got " + std::to_string(x) + ")");
}

// Component of "up" perpendicular to the unit axis X (NEU), "north" when X is vertical.
Eigen::Vector3d UpPerpendicularN(const Eigen::Vector3d& x_N) {
  Eigen::Vector3d up(0.0, 0.0, 1.0);
  Eigen::Vector3d p = up - up.dot(x_N) * x_N;
  if (p.norm() < 1e-9) {
    const Eigen::Vector3d north(1.0, 0.0, 0.0);
    p = north - north.dot(x_N) * x_N;
  }
  return p.normalized();
}

// Least-squares line through (t, u) points, evaluated at t_eval (a constant for one point).
struct Line {
  double t0 = 0.0, u0 = 0.0, slope = 0.0;
  double At(double t) const { return u0 + slope * (t - t0); }
};

Line FitLine(const std::vector<double>& t, const std::vector<double>& u) {
  Line line;
  const std::size_t n = t.size();
  if (n == 0) return line;
  double tm = 0.0, um = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    tm += t[i];
    um += u[i];
  }
  tm /= static_cast<double>(n);
  um /= static_cast<double>(n);
  double stt = 0.0, stu = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    stt += (t[i] - tm) * (t[i] - tm);
    stu += (t[i] - tm) * (u[i] - um);
  }
  line.t0 = tm;
  line.u0 = um;
  line.slope = stt > 0.0 ? stu / stt : 0.0;
  return line;
}

// Unwrap value v to the cycle nearest `target`: returns the cycle count.
int NearestCycle(double v, double target, double period) {
  return static_cast<int>(std::lround((target - v) / period));
}

// Do the in-range samples idx[a .. a+len) unwrap (nearest consecutive differences) onto a line
// within tol? On success u_out holds the unwrapped values with the first at cycle `first_cycle`.
bool WindowIsStraight(const std::vector<double>& t, const std::vector<double>& v,
                      const std::vector<std::size_t>& idx, std::size_t a, std::size_t len,
                      double period, double tol, int first_cycle, std::vector<double>* u_out,
                      std::vector<int>* cycles_out) {
  std::vector<double> tw, uw;
  std::vector<int> cw;
  int c = first_cycle;
  double prev = v[idx[a]] + c * period;
  tw.push_back(t[idx[a]]);
  uw.push_back(prev);
  cw.push_back(c);
  for (std::size_t j = a + 1; j < a + len; ++j) {
    const double vj = v[idx[j]];
    c = NearestCycle(vj, prev, period);
    prev = vj + c * period;
    tw.push_back(t[idx[j]]);
    uw.push_back(prev);
    cw.push_back(c);
  }
  // Leave-one-out: each sample against the line through the others (a plain fit would absorb an
  // outlier at the end of the window into its slope).
  for (std::size_t j = 0; j < tw.size() && tw.size() > 2; ++j) {
    std::vector<double> to, uo;
    for (std::size_t i = 0; i < tw.size(); ++i) {
      if (i != j) {
        to.push_back(tw[i]);
        uo.push_back(uw[i]);
      }
    }
    if (std::abs(uw[j] - FitLine(to, uo).At(tw[j])) > tol) return false;
  }
  if (u_out) *u_out = uw;
  if (cycles_out) *cycles_out = cw;
  return true;
}

void CheckSeries(const std::vector<double>& t_s, std::size_t n_values, const std::string& what) {
  if (t_s.empty()) throw InputError(what + ": no samples");
  if (n_values != t_s.size()) {
    throw InputError(what + ": " + std::to_string(n_values) + " values for " +
                     std::to_string(t_s.size()) + " times");
  }
  for (std::size_t k = 0; k < t_s.size(); ++k) {
    if (!Finite(t_s[k])) throw InputError(what + ": time of sample " + std::to_string(k) + " is not finite");
    if (k > 0 && !(t_s[k] > t_s[k - 1])) {
      std::ostringstream os;
      os << what << ": time " << t_s[k] << " s of sample " << k << " is not after " << t_s[k - 1] << " s";
      throw InputError(os.str());
    }
  }
}

// Pick the integer offset (in periods) that puts the first accepted angle nearest the hint.
// angle = sense * (u + offset * period - zero_value) * rad_per_period / period.
int OffsetForHint(double u_first, double zero_value, double period, double rad_per_period, int sense,
                  double hint_rad) {
  const double u_target = zero_value + sense * hint_rad / rad_per_period * period;
  return static_cast<int>(std::lround((u_target - u_first) / period));
}

GyroChannelSeries ChannelFromUnwrap(const UnwrapResult& r, double zero_value, double period,
                                    double rad_per_period, int sense, double hint_rad) {
  GyroChannelSeries out;
  const int offset = OffsetForHint(r.unwrapped[r.first_accepted], zero_value, period, rad_per_period,
                                   sense, hint_rad);
  const std::size_t n = r.unwrapped.size();
  out.angle_rad.resize(n);
  out.span_count.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double u = r.unwrapped[k] + offset * period;
    out.angle_rad[k] = sense * (u - zero_value) * rad_per_period / period;
    out.span_count[k] = r.cycles[k] + offset;
  }
  out.status = r.status;
  out.swaps = r.swaps;
  return out;
}

}  // namespace

// ======================================== Geometry ===============================================

void GyroReference::Check() const {
  RequireFinite(launch_el_rad, "GyroReference.launch_el_rad");
  RequireFinite(launch_az_rad, "GyroReference.launch_az_rad");
  RequireFinite(notch_angle_rad, "GyroReference.notch_angle_rad");
  RequireFinite(rail_angle_rad, "GyroReference.rail_angle_rad");
  RequireFinite(tdc_from_rail_rad, "GyroReference.tdc_from_rail_rad");
  if (std::abs(launch_el_rad) > kPi / 2 + 1e-12) {
    throw InputError("GyroReference.launch_el_rad must be within [-90, 90] deg (got " +
                     std::to_string(RadToDeg(launch_el_rad)) + " deg)");
  }
}

Eigen::Vector3d LaunchPerpendicularN(const GyroReference& ref, double angle_rad) {
  ref.Check();
  RequireFinite(angle_rad, "LaunchPerpendicularN angle");
  const Eigen::Vector3d x_N = UnitNFromElAz(ref.launch_el_rad, ref.launch_az_rad);
  const Eigen::Vector3d u_N = UpPerpendicularN(x_N);
  // Right-handed rotation of u about X by angle: u cos a + (X x u) sin a (physical cross product).
  return (u_N * std::cos(angle_rad) + CrossN<double>(x_N, u_N) * std::sin(angle_rad)).normalized();
}

Eigen::Matrix3d GyroAxesN(const GyroReference& ref) {
  ref.Check();
  const Eigen::Vector3d x_N = UnitNFromElAz(ref.launch_el_rad, ref.launch_az_rad);
  const Eigen::Vector3d z_N = LaunchPerpendicularN(ref, ref.notch_angle_rad);
  const Eigen::Vector3d y_N = CrossN<double>(z_N, x_N);  // pitch = yaw x roll (section 1.1)
  Eigen::Matrix3d a_N;
  a_N.row(0) = x_N.transpose();
  a_N.row(1) = y_N.transpose();
  a_N.row(2) = z_N.transpose();
  return a_N;
}

Eigen::Vector3d RocketAxisN(const Eigen::Matrix3d& a_N, double yaw_rad, double pitch_rad) {
  const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  const double cp = std::cos(pitch_rad), sp = std::sin(pitch_rad);
  return a_N.row(0).transpose() * (cy * cp) + a_N.row(1).transpose() * sy +
         a_N.row(2).transpose() * (cy * sp);
}

namespace {
// Roll offset q - r so that e_1 points at the TDC at zero angles (file comment).
double RollOffsetRad(const GyroReference& ref) {
  return ref.TdcAngleRad() - (ref.notch_angle_rad - kPi / 2);
}

// Y'' and Z'' (platform components X, Y, Z) for yaw and pitch.
void PitchedYawedAxes(double yaw_rad, double pitch_rad, Eigen::Vector3d* y2_P, Eigen::Vector3d* z2_P) {
  const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  const double cp = std::cos(pitch_rad), sp = std::sin(pitch_rad);
  *y2_P = Eigen::Vector3d(-cp * sy, cy, -sp * sy);
  *z2_P = Eigen::Vector3d(-sp, 0.0, cp);
}
}  // namespace

ProbeFrameN ProbeFrameFromGyro(const GyroReference& ref, const GyroAngles& angles) {
  const Eigen::Matrix3d a_N = GyroAxesN(ref);
  const double cy = std::cos(angles.yaw_rad), sy = std::sin(angles.yaw_rad);
  const double cp = std::cos(angles.pitch_rad), sp = std::sin(angles.pitch_rad);
  const Eigen::Vector3d er_P(cp * cy, sy, sp * cy);
  Eigen::Vector3d y2_P, z2_P;
  PitchedYawedAxes(angles.yaw_rad, angles.pitch_rad, &y2_P, &z2_P);
  const double q = angles.roll_rad + RollOffsetRad(ref);
  const Eigen::Vector3d e1_P = y2_P * std::cos(q) + z2_P * std::sin(q);
  const Eigen::Vector3d e2_P = z2_P * std::cos(q) - y2_P * std::sin(q);
  // Platform components c -> NEU: c_x X + c_y Y + c_z Z = a^T c.
  ProbeFrameN f;
  f.e_r_N = a_N.transpose() * er_P;
  f.e_1_N = a_N.transpose() * e1_P;
  f.e_2_N = a_N.transpose() * e2_P;
  return f;
}

Eigen::Matrix3d AttitudeNedFromGyro(const GyroReference& ref, const GyroAngles& angles) {
  const ProbeFrameN f = ProbeFrameFromGyro(ref, angles);
  Eigen::Matrix3d R_NED_B;
  R_NED_B.col(0) = NedFromNeu<double>(f.e_r_N);
  R_NED_B.col(1) = NedFromNeu<double>(f.e_1_N);
  R_NED_B.col(2) = NedFromNeu<double>(f.e_2_N);
  return R_NED_B;
}

GyroAngles GyroAnglesFromAttitude(const GyroReference& ref, const Eigen::Matrix3d& R_NED_B) {
  const Eigen::Matrix3d a_N = GyroAxesN(ref);
  // a_N has orthonormal rows, so NEU -> platform components is a_N itself.
  const Eigen::Vector3d er_P = a_N * NeuFromNed<double>(Eigen::Vector3d(R_NED_B.col(0)));
  const Eigen::Vector3d e1_P = a_N * NeuFromNed<double>(Eigen::Vector3d(R_NED_B.col(1)));
  GyroAngles out;
  out.yaw_rad = std::atan2(er_P(1), std::hypot(er_P(0), er_P(2)));
  out.pitch_rad = std::atan2(er_P(2), er_P(0));
  Eigen::Vector3d y2_P, z2_P;
  PitchedYawedAxes(out.yaw_rad, out.pitch_rad, &y2_P, &z2_P);
  const double q = std::atan2(e1_P.dot(z2_P), e1_P.dot(y2_P));
  out.roll_rad = WrapPi(q - RollOffsetRad(ref));
  return out;
}

Eigen::Vector3d ProbeDirectionN(const ProbeFrameN& frame, double lambda_rad, double mu_rad) {
  return frame.e_r_N * std::cos(lambda_rad) +
         frame.e_1_N * (std::cos(mu_rad) * std::sin(lambda_rad)) +
         frame.e_2_N * (std::sin(mu_rad) * std::sin(lambda_rad));
}

double AngleOfAttackRad(const Eigen::Vector3d& probe_N, const Eigen::Vector3d& velocity_N) {
  if (!probe_N.allFinite() || !velocity_N.allFinite()) {
    throw InputError("AngleOfAttackRad: probe and velocity vectors must be finite");
  }
  const double np = probe_N.norm(), nv = velocity_N.norm();
  if (np == 0.0 || nv == 0.0) {
    throw InputError("AngleOfAttackRad: the probe direction and the velocity must be nonzero "
                     "(a zero velocity has no angle of attack)");
  }
  const Eigen::Vector3d p = probe_N / np, v = velocity_N / nv;
  return std::atan2(CrossN<double>(p, v).norm(), p.dot(v));
}

// =============================== Series and robust unwrapping ====================================

void UnwrapOptions::Check() const {
  if (!(Finite(residual_tolerance) && residual_tolerance > 0.0)) {
    throw InputError("unwrap.residual_tolerance must be > 0 (got " + std::to_string(residual_tolerance) + ")");
  }
  if (!(Finite(range_margin) && range_margin >= 0.0)) {
    throw InputError("unwrap.range_margin must be >= 0 (got " + std::to_string(range_margin) + ")");
  }
  if (fit_window < 2) throw InputError("unwrap.fit_window must be >= 2 (got " + std::to_string(fit_window) + ")");
  if (!(Finite(despike_sigmas) && despike_sigmas >= 0.0)) {
    throw InputError("unwrap.despike_sigmas must be >= 0 (0 disables; got " + std::to_string(despike_sigmas) + ")");
  }
  if (!(Finite(despike_floor) && despike_floor >= 0.0)) {
    throw InputError("unwrap.despike_floor must be >= 0 (got " + std::to_string(despike_floor) + ")");
  }
  if (confirm_samples < 1) {
    throw InputError("unwrap.confirm_samples must be >= 1 (got " + std::to_string(confirm_samples) + ")");
  }
}

UnwrapResult UnwrapPeriodic(const std::vector<double>& t_s, const std::vector<double>& values,
                            double min_value, double period, const UnwrapOptions& options) {
  CheckSeries(t_s, values.size(), "UnwrapPeriodic");
  options.Check();
  if (!(Finite(period) && period > 0.0)) throw InputError("UnwrapPeriodic: period must be > 0");
  RequireFinite(min_value, "UnwrapPeriodic min_value");
  const double tol = options.residual_tolerance;
  const double lo = min_value - options.range_margin;
  const double hi = min_value + period + options.range_margin;
  const std::size_t n = values.size();

  UnwrapResult r;
  r.unwrapped.assign(n, kNaN);
  r.cycles.assign(n, 0);
  r.status.assign(n, GyroSampleStatus::kSpike);
  std::vector<char> accepted(n, 0);

  // Step 0: in-range samples.
  std::vector<std::size_t> idx;
  for (std::size_t k = 0; k < n; ++k) {
    if (Finite(values[k]) && values[k] >= lo && values[k] <= hi) {
      idx.push_back(k);
    } else {
      r.status[k] = GyroSampleStatus::kOutOfRange;
    }
  }
  const std::size_t m = idx.size();
  const std::size_t confirm = static_cast<std::size_t>(options.confirm_samples);
  const std::size_t window = std::min<std::size_t>(confirm + 1, m);

  // Step 1: the first straight window.
  std::size_t start = m;
  std::vector<double> u_start;
  std::vector<int> c_start;
  for (std::size_t a = 0; window > 0 && a + window <= m; ++a) {
    if (WindowIsStraight(t_s, values, idx, a, window, period, tol, 0, &u_start, &c_start)) {
      start = a;
      break;
    }
  }
  if (start == m) {
    throw ComputationError("UnwrapPeriodic: no run of " + std::to_string(window == 0 ? confirm + 1 : window) +
                           " consistent in-range samples among " + std::to_string(n) +
                           " (check the channel's range, residual_tolerance and sample rate)");
  }

  // History of the current continuous piece: (t, u) of the last accepted samples (the oldest in
  // the direction of the pass is dropped first).
  const std::size_t fit_window = static_cast<std::size_t>(options.fit_window);
  std::vector<double> hist_t, hist_u;
  auto push_history = [&](double t, double u) {
    hist_t.push_back(t);
    hist_u.push_back(u);
    if (hist_t.size() > fit_window) {
      hist_t.erase(hist_t.begin());
      hist_u.erase(hist_u.begin());
    }
  };
  auto accept = [&](std::size_t k, double u, int c, GyroSampleStatus s) {
    r.unwrapped[k] = u;
    r.cycles[k] = c;
    r.status[k] = s;
    accepted[k] = 1;
  };
  // The start sample only: the rest of its window goes through the normal test (it will pass).
  accept(idx[start], u_start[0], c_start[0], GyroSampleStatus::kGood);

  const long m_l = static_cast<long>(m);
  const long confirm_l = static_cast<long>(confirm);
  auto pos_ok = [&](long q) { return q >= 0 && q < m_l; };
  // Steps 2-4 from position `from` in direction dir (+1: forward in time; -1: backward, for the
  // samples before the start). The look-ahead runs in the same direction.
  auto run_pass = [&](long from, int dir, int last_cycle, std::size_t last_k) {
    auto count_fitting = [&](long p, const Line& line, std::size_t* available) {
      std::size_t fit = 0, avail = 0;
      for (long j = 1; j <= confirm_l && pos_ok(p + dir * j); ++j) {
        const std::size_t kj = idx[static_cast<std::size_t>(p + dir * j)];
        ++avail;
        const double pred = line.At(t_s[kj]);
        const double uj = values[kj] + NearestCycle(values[kj], pred, period) * period;
        if (std::abs(uj - pred) <= tol) ++fit;
      }
      *available = avail;
      return fit;
    };
    for (long p = from; pos_ok(p); p += dir) {
      const std::size_t k = idx[static_cast<std::size_t>(p)];
      const Line line = FitLine(hist_t, hist_u);
      const double pred = line.At(t_s[k]);
      const int c = NearestCycle(values[k], pred, period);
      const double u = values[k] + c * period;
      if (std::abs(u - pred) <= tol) {
        bool ok = c == last_cycle;
        if (!ok) {
          // Swap candidate: continuity on the far side, on the line continued through u_k.
          std::vector<double> ht = hist_t, hu = hist_u;
          ht.push_back(t_s[k]);
          hu.push_back(u);
          if (ht.size() > fit_window) {
            ht.erase(ht.begin());
            hu.erase(hu.begin());
          }
          std::size_t avail = 0;
          const std::size_t fit = count_fitting(p, FitLine(ht, hu), &avail);
          ok = avail == 0 || 2 * fit >= avail;
        }
        if (ok) {
          accept(k, u, c, GyroSampleStatus::kGood);
          push_history(t_s[k], u);
          last_cycle = c;
          last_k = k;
        }  // else: a spike (status already kSpike)
        continue;
      }
      // Off the prediction: spike, or a genuine step?
      std::size_t avail = 0;
      const std::size_t fit = count_fitting(p, line, &avail);
      if (avail == 0 || 2 * fit > avail) continue;  // spike
      if (!pos_ok(p + dir * confirm_l)) continue;   // too near the end to confirm a step: spike
      const std::size_t a = static_cast<std::size_t>(dir > 0 ? p : p - confirm_l);
      if (!WindowIsStraight(t_s, values, idx, a, confirm + 1, period, tol, 0, nullptr, nullptr)) continue;
      // A step: the new piece starts at k (forward) or at last_k (backward), in time order.
      accept(k, u, c, dir > 0 ? GyroSampleStatus::kDiscontinuity : GyroSampleStatus::kGood);
      if (dir < 0) r.status[last_k] = GyroSampleStatus::kDiscontinuity;
      hist_t.clear();
      hist_u.clear();
      push_history(t_s[k], u);
      last_cycle = c;
      last_k = k;
    }
  };
  push_history(t_s[idx[start]], u_start[0]);
  run_pass(static_cast<long>(start) + 1, +1, c_start[0], idx[start]);
  if (start > 0) {
    // Backward over the samples before the start, from the first accepted ones (latest first, so
    // that the latest are dropped first).
    std::vector<std::size_t> first;
    for (std::size_t k = 0; k < n && first.size() < fit_window; ++k) {
      if (accepted[k]) first.push_back(k);
    }
    hist_t.clear();
    hist_u.clear();
    for (auto it = first.rbegin(); it != first.rend(); ++it) push_history(t_s[*it], r.unwrapped[*it]);
    run_pass(static_cast<long>(start) - 1, -1, c_start[0], idx[start]);
  }

  r.first_accepted = idx[start];
  for (std::size_t k = 0; k < n; ++k) {
    if (accepted[k]) {
      r.first_accepted = k;
      break;
    }
  }

  // Step 5: despike below residual_tolerance. Residual of each accepted sample against the line
  // through up to 2 accepted neighbours on each side in the same continuous piece; robust sigma
  // from the median absolute residual; a local maximum above the threshold is a spike. Repeated
  // while something is removed (at most 5 passes).
  if (options.despike_sigmas > 0.0) {
    std::vector<int> piece(n, -1);
    int current = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (!accepted[k]) continue;
      if (r.status[k] == GyroSampleStatus::kDiscontinuity) ++current;
      piece[k] = current;
    }
    for (int pass = 0; pass < 5; ++pass) {
      std::vector<std::size_t> acc;
      for (std::size_t k = 0; k < n; ++k) {
        if (accepted[k]) acc.push_back(k);
      }
      std::vector<double> e(acc.size(), kNaN);
      for (std::size_t i = 0; i < acc.size(); ++i) {
        std::vector<double> tn, un;
        for (std::size_t j = (i >= 2 ? i - 2 : 0); j <= i + 2 && j < acc.size(); ++j) {
          if (j == i || piece[acc[j]] != piece[acc[i]]) continue;
          tn.push_back(t_s[acc[j]]);
          un.push_back(r.unwrapped[acc[j]]);
        }
        if (tn.size() >= 3) e[i] = r.unwrapped[acc[i]] - FitLine(tn, un).At(t_s[acc[i]]);
      }
      std::vector<double> abs_e;
      for (double x : e) {
        if (Finite(x)) abs_e.push_back(std::abs(x));
      }
      if (abs_e.size() < 5) break;
      std::nth_element(abs_e.begin(), abs_e.begin() + abs_e.size() / 2, abs_e.end());
      const double sigma = 1.4826 * abs_e[abs_e.size() / 2];
      const double threshold = std::max(options.despike_sigmas * sigma, options.despike_floor);
      bool removed = false;
      for (std::size_t i = 0; i < acc.size(); ++i) {
        if (!Finite(e[i]) || std::abs(e[i]) <= threshold) continue;
        if (r.status[acc[i]] == GyroSampleStatus::kDiscontinuity) continue;
        const bool local_max = (i == 0 || !Finite(e[i - 1]) || std::abs(e[i]) >= std::abs(e[i - 1])) &&
                               (i + 1 == acc.size() || !Finite(e[i + 1]) || std::abs(e[i]) >= std::abs(e[i + 1]));
        if (!local_max) continue;
        accepted[acc[i]] = 0;
        r.status[acc[i]] = GyroSampleStatus::kSpike;
        removed = true;
      }
      if (!removed) break;
    }
    if (!accepted[r.first_accepted]) {
      for (std::size_t k = 0; k < n; ++k) {
        if (accepted[k]) {
          r.first_accepted = k;
          break;
        }
      }
    }
  }

  // Swaps: cycle changes between consecutive accepted samples of a piece.
  std::size_t prev = n;
  for (std::size_t k = 0; k < n; ++k) {
    if (!accepted[k]) continue;
    if (prev < n && r.status[k] != GyroSampleStatus::kDiscontinuity && r.cycles[k] != r.cycles[prev]) {
      r.swaps.push_back(GyroSwap{k, t_s[k], r.cycles[k] > r.cycles[prev] ? +1 : -1});
    }
    prev = k;
  }

  // Step 6: fill the rejected samples.
  std::vector<std::size_t> acc;
  for (std::size_t k = 0; k < n; ++k) {
    if (accepted[k]) acc.push_back(k);
  }
  auto end_line = [&](bool at_start) {
    std::vector<double> lt, lu;
    const std::size_t w = std::min<std::size_t>(acc.size(), static_cast<std::size_t>(options.fit_window));
    for (std::size_t i = 0; i < w; ++i) {
      const std::size_t k = at_start ? acc[i] : acc[acc.size() - w + i];
      lt.push_back(t_s[k]);
      lu.push_back(r.unwrapped[k]);
    }
    return FitLine(lt, lu);
  };
  const Line head = end_line(true), tail = end_line(false);
  std::size_t next = 0;  // position in acc of the first accepted index > k
  for (std::size_t k = 0; k < n; ++k) {
    while (next < acc.size() && acc[next] <= k) ++next;
    if (accepted[k]) continue;
    double u;
    int c_ref;
    if (next == 0) {
      u = head.At(t_s[k]);
      c_ref = r.cycles[acc.front()];
    } else if (next == acc.size()) {
      u = tail.At(t_s[k]);
      c_ref = r.cycles[acc.back()];
    } else {
      const std::size_t a = acc[next - 1], b = acc[next];
      const double w = (t_s[k] - t_s[a]) / (t_s[b] - t_s[a]);
      u = r.unwrapped[a] + w * (r.unwrapped[b] - r.unwrapped[a]);
      c_ref = r.cycles[a];
    }
    r.unwrapped[k] = u;
    // The cycle count of a filled sample is that of its filled value (nearest), else the neighbour's.
    r.cycles[k] = Finite(values[k]) ? NearestCycle(values[k], u, period) : c_ref;
  }
  return r;
}

GyroAngles GyroSeries::At(std::size_t k) const {
  if (k >= t_s.size() || k >= roll.angle_rad.size() || k >= pitch.angle_rad.size() ||
      k >= yaw.angle_rad.size()) {
    throw InputError("GyroSeries::At: sample " + std::to_string(k) + " out of range (" +
                     std::to_string(t_s.size()) + " samples)");
  }
  return GyroAngles{roll.angle_rad[k], pitch.angle_rad[k], yaw.angle_rad[k]};
}

// ============================================ MARS ===============================================

void MarsChannelParams::Check() const {
  for (const auto& [x, name] : {std::pair{min_V, "min_V"}, std::pair{max_V, "max_V"},
                                std::pair{rad_per_span, "rad_per_span"}, std::pair{bias_V, "bias_V"},
                                std::pair{initial_angle_rad, "initial_angle_rad"},
                                std::pair{noise_sigma_V, "noise_sigma_V"}}) {
    RequireFinite(x, std::string("MARS ") + name);
  }
  if (!(min_V < max_V)) throw InputError("MARS span: min_V must be < max_V");
  if (!(rad_per_span > 0.0)) throw InputError("MARS rad_per_span must be > 0");
  if (!(bias_V >= min_V && bias_V < max_V)) {
    throw InputError("MARS bias_V " + std::to_string(bias_V) + " V must lie in [min_V, max_V)");
  }
  if (sense != 1 && sense != -1) throw InputError("MARS sense must be +1 or -1");
  if (noise_sigma_V < 0.0) throw InputError("MARS noise_sigma_V must be >= 0");
  unwrap.Check();
}

void MarsParams::Check() const {
  for (const auto& [ch, name] : {std::pair{&roll, "roll"}, std::pair{&pitch, "pitch"}, std::pair{&yaw, "yaw"}}) {
    try {
      ch->Check();
    } catch (const InputError& e) {
      throw InputError(std::string("MARS ") + name + " channel: " + e.what());
    }
  }
}

double MarsVoltsFromAngle(const MarsChannelParams& params, double angle_rad) {
  params.Check();
  RequireFinite(angle_rad, "MarsVoltsFromAngle angle");
  const double span = params.max_V - params.min_V;
  const double x = params.bias_V - params.min_V + params.sense * angle_rad / params.rad_per_span * span;
  double wrapped = x - span * std::floor(x / span);
  if (wrapped >= span) wrapped -= span;
  if (wrapped < 0.0) wrapped = 0.0;
  return params.min_V + wrapped;
}

std::vector<double> SimulateMarsVolts(const MarsChannelParams& params,
                                      const std::vector<double>& angle_rad, std::mt19937_64& rng) {
  params.Check();
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> out;
  out.reserve(angle_rad.size());
  for (double a : angle_rad) {
    double v = MarsVoltsFromAngle(params, a);
    if (params.noise_sigma_V > 0.0) v += params.noise_sigma_V * noise(rng);
    out.push_back(v);
  }
  return out;
}

GyroChannelSeries ConvertMarsChannel(const MarsChannelParams& params, const std::vector<double>& t_s,
                                     const std::vector<double>& volts_V) {
  params.Check();
  const double span = params.max_V - params.min_V;
  const UnwrapResult r = UnwrapPeriodic(t_s, volts_V, params.min_V, span, params.unwrap);
  return ChannelFromUnwrap(r, params.bias_V, span, params.rad_per_span, params.sense,
                           params.initial_angle_rad);
}

GyroSeries ConvertMars(const MarsParams& params, const std::vector<double>& t_s,
                       const std::vector<double>& roll_V, const std::vector<double>& pitch_V,
                       const std::vector<double>& yaw_V) {
  params.Check();
  GyroSeries out;
  out.t_s = t_s;
  out.roll = ConvertMarsChannel(params.roll, t_s, roll_V);
  out.pitch = ConvertMarsChannel(params.pitch, t_s, pitch_V);
  out.yaw = ConvertMarsChannel(params.yaw, t_s, yaw_V);
  return out;
}

// ============================================ MIDAS ==============================================

void MidasChannelParams::Check() const {
  if (sense != 1 && sense != -1) throw InputError("MIDAS sense must be +1 or -1");
  RequireFinite(initial_angle_rad, "MIDAS initial_angle_rad");
  unwrap.Check();
}

void MidasParams::Check() const {
  for (const auto& [ch, name] : {std::pair{&roll, "roll"}, std::pair{&pitch, "pitch"}, std::pair{&yaw, "yaw"}}) {
    try {
      ch->Check();
    } catch (const InputError& e) {
      throw InputError(std::string("MIDAS ") + name + " channel: " + e.what());
    }
  }
}

int MidasCountFromAngle(const MidasChannelParams& params, double angle_rad) {
  params.Check();
  RequireFinite(angle_rad, "MidasCountFromAngle angle");
  const double x = params.sense * angle_rad / (2.0 * kPi) * kMidasCountsPerTurn;
  const double turns = std::floor(x / kMidasCountsPerTurn);
  long long c = std::llround(x - turns * kMidasCountsPerTurn);  // 0 .. 1024
  c %= kMidasCountsPerTurn;
  if (c < 0) c += kMidasCountsPerTurn;
  return static_cast<int>(c);
}

GyroChannelSeries ConvertMidasChannel(const MidasChannelParams& params, const std::vector<double>& t_s,
                                      const std::vector<double>& counts) {
  params.Check();
  // Counts that are not integers in [0, 1023] are telemetry errors: out of range.
  std::vector<double> c = counts;
  for (double& x : c) {
    if (!(Finite(x) && x >= 0.0 && x <= kMidasCountsPerTurn - 1 && std::abs(x - std::round(x)) < 1e-6)) {
      x = kNaN;
    }
  }
  const UnwrapResult r = UnwrapPeriodic(t_s, c, 0.0, kMidasCountsPerTurn, params.unwrap);
  return ChannelFromUnwrap(r, 0.0, kMidasCountsPerTurn, 2.0 * kPi, params.sense, params.initial_angle_rad);
}

GyroSeries ConvertMidas(const MidasParams& params, const std::vector<double>& t_s,
                        const std::vector<double>& roll_counts, const std::vector<double>& pitch_counts,
                        const std::vector<double>& yaw_counts) {
  params.Check();
  GyroSeries out;
  out.t_s = t_s;
  out.roll = ConvertMidasChannel(params.roll, t_s, roll_counts);
  out.pitch = ConvertMidasChannel(params.pitch, t_s, pitch_counts);
  out.yaw = ConvertMidasChannel(params.yaw, t_s, yaw_counts);
  return out;
}

// ============================================= ACS ===============================================

AcsModel AcsModelFromString(const std::string& name) {
  const auto b = name.find_first_not_of(" \t");
  const auto e = name.find_last_not_of(" \t");
  const std::string s = b == std::string::npos ? std::string() : name.substr(b, e - b + 1);
  if (s == "10370") return AcsModel::k10370;
  if (s == "10380") return AcsModel::k10380;
  if (s == "10390") return AcsModel::k10390;
  throw InputError("unknown ACS model '" + name + "': expected 10370, 10380 or 10390 (report section 1.2.2)");
}

std::string AcsModelName(AcsModel model) {
  switch (model) {
    case AcsModel::k10370: return "10370";
    case AcsModel::k10380: return "10380";
    case AcsModel::k10390: return "10390";
  }
  throw InputError("unknown ACS model value " + std::to_string(static_cast<int>(model)));
}

void CalibrationTable::Check(const std::string& name) const {
  if (angle_rad.size() < 2 || angle_rad.size() != volts_V.size()) {
    throw InputError("calibration table " + name + ": needs >= 2 rows of (angle, volts), got " +
                     std::to_string(angle_rad.size()) + " angles and " + std::to_string(volts_V.size()) +
                     " voltages");
  }
  for (std::size_t i = 0; i < angle_rad.size(); ++i) {
    if (!Finite(angle_rad[i]) || !Finite(volts_V[i])) {
      throw InputError("calibration table " + name + ": row " + std::to_string(i) + " is not finite");
    }
  }
  const bool inc = volts_V[1] > volts_V[0];
  for (std::size_t i = 1; i < angle_rad.size(); ++i) {
    if (!(angle_rad[i] > angle_rad[i - 1])) {
      throw InputError("calibration table " + name + ": angles must be strictly increasing (row " +
                       std::to_string(i) + ")");
    }
    const double dv = volts_V[i] - volts_V[i - 1];
    if (!(inc ? dv > 0.0 : dv < 0.0)) {
      throw InputError("calibration table " + name + ": volts must be strictly monotone (row " +
                       std::to_string(i) + " breaks the trend of the first rows)");
    }
  }
}

CalibrationTable CalibrationTable::Linear(double angle0_rad, double volts0_V, double angle1_rad,
                                          double volts1_V) {
  CalibrationTable t;
  t.angle_rad = {angle0_rad, angle1_rad};
  t.volts_V = {volts0_V, volts1_V};
  return t;
}

double CalibrationTable::VoltsFromAngle(double a, bool* clipped) const {
  if (clipped) *clipped = false;
  if (std::isnan(a)) return kNaN;
  if (a <= angle_rad.front()) {
    if (clipped) *clipped = a < angle_rad.front();
    return volts_V.front();
  }
  if (a >= angle_rad.back()) {
    if (clipped) *clipped = a > angle_rad.back();
    return volts_V.back();
  }
  const std::size_t k =
      static_cast<std::size_t>(std::upper_bound(angle_rad.begin(), angle_rad.end(), a) - angle_rad.begin()) - 1;
  const double w = (a - angle_rad[k]) / (angle_rad[k + 1] - angle_rad[k]);
  return volts_V[k] + w * (volts_V[k + 1] - volts_V[k]);
}

double CalibrationTable::AngleFromVolts(double v, bool* out_of_range) const {
  if (out_of_range) *out_of_range = false;
  if (std::isnan(v)) {
    if (out_of_range) *out_of_range = true;
    return kNaN;
  }
  const bool inc = Increasing();
  // Work on s = +-v so that s increases along the table.
  const double s = inc ? v : -v;
  const double s_first = inc ? volts_V.front() : -volts_V.front();
  const double s_last = inc ? volts_V.back() : -volts_V.back();
  if (s < s_first) {
    if (out_of_range) *out_of_range = true;
    return angle_rad.front();
  }
  if (s > s_last) {
    if (out_of_range) *out_of_range = true;
    return angle_rad.back();
  }
  std::size_t k = 0;
  while (k + 2 < volts_V.size() && (inc ? volts_V[k + 1] : -volts_V[k + 1]) < s) ++k;
  const double w = (v - volts_V[k]) / (volts_V[k + 1] - volts_V[k]);
  return angle_rad[k] + w * (angle_rad[k + 1] - angle_rad[k]);
}

namespace {
void CheckSlope(const CalibrationTable& t, const std::string& name, bool want_increasing,
                const std::string& table2) {
  if (t.Increasing() != want_increasing) {
    throw InputError("ACS " + name + " calibration: volts must " +
                     std::string(want_increasing ? "increase" : "decrease") +
                     " with the angle (Table 2: " + table2 + "; angles are + for roll CW, pitch down, yaw right)");
  }
}
}  // namespace

void AcsParams::Check() const {
  const std::string m = AcsModelName(model);
  roll.Check("ACS " + m + " roll");
  pitch_coarse.Check("ACS " + m + " pitch_coarse");
  yaw_coarse.Check("ACS " + m + " yaw_coarse");
  const bool has_fine = model != AcsModel::k10390;
  if (has_fine) {
    if (!pitch_fine || !yaw_fine) {
      throw InputError("ACS " + m + ": pitch_fine and yaw_fine calibration tables are required");
    }
    pitch_fine->Check("ACS " + m + " pitch_fine");
    yaw_fine->Check("ACS " + m + " yaw_fine");
  } else if (pitch_fine || yaw_fine) {
    throw InputError("ACS 10390 has no fine channels (section 1.2.2): remove pitch_fine / yaw_fine");
  }
  // Table 2.
  CheckSlope(pitch_coarse, m + " pitch_coarse", false, "pitch coarse decreasing for pitch down");
  CheckSlope(yaw_coarse, m + " yaw_coarse", true, "yaw coarse increasing for yaw right");
  if (has_fine) {
    CheckSlope(roll, m + " roll", true, "roll increasing for roll CW");
    CheckSlope(*pitch_fine, m + " pitch_fine", true, "pitch fine increasing for pitch down");
    CheckSlope(*yaw_fine, m + " yaw_fine", false, "yaw fine decreasing for yaw right");
  } else {
    CheckSlope(roll, m + " roll", false, "model 10390 roll decreasing for roll CW");
  }
  if (!(Finite(coarse_accuracy_rad) && coarse_accuracy_rad > 0.0)) {
    throw InputError("ACS coarse_accuracy_rad must be > 0");
  }
  if (!(Finite(fine_edge_margin_V) && fine_edge_margin_V >= 0.0)) {
    throw InputError("ACS fine_edge_margin_V must be >= 0");
  }
  if (!(Finite(noise_sigma_V) && noise_sigma_V >= 0.0)) throw InputError("ACS noise_sigma_V must be >= 0");
}

AcsParams AcsParams::Default(AcsModel model) {
  const double d = kDegToRad;
  // (low V, high V) of Table 1 placed on (-range, +range) with Table 2's slope.
  auto inc = [&](double lo_V, double hi_V, double range_deg) {
    return CalibrationTable::Linear(-range_deg * d, lo_V, range_deg * d, hi_V);
  };
  auto dec = [&](double lo_V, double hi_V, double range_deg) {
    return CalibrationTable::Linear(-range_deg * d, hi_V, range_deg * d, lo_V);
  };
  AcsParams p;
  p.model = model;
  switch (model) {
    case AcsModel::k10370:
      p.pitch_coarse = dec(0.54, 4.36, 80.0);
      p.yaw_coarse = inc(1.37, 3.56, 45.0);
      p.roll = inc(0.0, 4.63, 170.0);
      p.pitch_fine = inc(-0.54, 4.63, 8.0);
      p.yaw_fine = dec(-0.52, 4.94, 7.0);
      break;
    case AcsModel::k10380:
      p.pitch_coarse = dec(0.53, 4.33, 80.0);
      p.yaw_coarse = inc(1.37, 3.56, 45.0);
      p.roll = inc(0.0, 4.62, 170.0);
      p.pitch_fine = inc(-0.53, 4.78, 7.0);
      p.yaw_fine = dec(-0.51, 4.85, 7.0);
      break;
    case AcsModel::k10390:
      p.pitch_coarse = dec(-0.05, 4.64, 80.0);
      p.yaw_coarse = inc(0.95, 4.14, 50.0);
      p.roll = dec(0.0, 5.0, 45.0);
      break;
  }
  return p;
}

AcsTelemetry SimulateAcs(const AcsParams& params, const std::vector<GyroAngles>& angles,
                         std::mt19937_64& rng) {
  params.Check();
  std::normal_distribution<double> noise(0.0, 1.0);
  auto noisy = [&](double v) { return params.noise_sigma_V > 0.0 ? v + params.noise_sigma_V * noise(rng) : v; };
  const bool fine = params.model != AcsModel::k10390;
  AcsTelemetry out;
  for (const GyroAngles& a : angles) {
    out.roll_V.push_back(noisy(params.roll.VoltsFromAngle(a.roll_rad)));
    out.pitch_coarse_V.push_back(noisy(params.pitch_coarse.VoltsFromAngle(a.pitch_rad)));
    out.yaw_coarse_V.push_back(noisy(params.yaw_coarse.VoltsFromAngle(a.yaw_rad)));
    if (fine) {
      out.pitch_fine_V.push_back(noisy(params.pitch_fine->VoltsFromAngle(a.pitch_rad)));
      out.yaw_fine_V.push_back(noisy(params.yaw_fine->VoltsFromAngle(a.yaw_rad)));
    }
  }
  return out;
}

namespace {
GyroChannelSeries ConvertAcsSingle(const CalibrationTable& table, const std::vector<double>& volts) {
  GyroChannelSeries out;
  for (double v : volts) {
    bool oor = false;
    out.angle_rad.push_back(table.AngleFromVolts(v, &oor));
    out.status.push_back(oor ? GyroSampleStatus::kOutOfRange : GyroSampleStatus::kGood);
  }
  return out;
}

GyroChannelSeries ConvertAcsCoarseFine(const CalibrationTable& coarse, const CalibrationTable* fine,
                                       const std::vector<double>& coarse_V,
                                       const std::vector<double>* fine_V, const AcsParams& p) {
  GyroChannelSeries out = ConvertAcsSingle(coarse, coarse_V);
  if (!fine) return out;
  const double f_lo = std::min(fine->volts_V.front(), fine->volts_V.back()) + p.fine_edge_margin_V;
  const double f_hi = std::max(fine->volts_V.front(), fine->volts_V.back()) - p.fine_edge_margin_V;
  out.fine_used.assign(coarse_V.size(), 0);
  out.fine_minus_coarse_rad.assign(coarse_V.size(), kNaN);
  for (std::size_t k = 0; k < coarse_V.size(); ++k) {
    const double fv = (*fine_V)[k];
    if (!(Finite(fv) && fv >= f_lo && fv <= f_hi)) continue;  // clipped or missing: coarse
    const double fine_angle = fine->AngleFromVolts(fv);
    const double diff = fine_angle - out.angle_rad[k];
    out.fine_minus_coarse_rad[k] = diff;
    // A saturated or missing coarse reading cannot confirm the fine one.
    if (out.status[k] != GyroSampleStatus::kGood) continue;
    if (std::abs(diff) <= p.coarse_accuracy_rad) {
      out.angle_rad[k] = fine_angle;
      out.fine_used[k] = 1;
    }
  }
  return out;
}
}  // namespace

GyroSeries ConvertAcs(const AcsParams& params, const std::vector<double>& t_s, const AcsTelemetry& tm) {
  params.Check();
  const std::string m = "ConvertAcs (model " + AcsModelName(params.model) + ")";
  CheckSeries(t_s, tm.roll_V.size(), m + " roll_V");
  CheckSeries(t_s, tm.pitch_coarse_V.size(), m + " pitch_coarse_V");
  CheckSeries(t_s, tm.yaw_coarse_V.size(), m + " yaw_coarse_V");
  const bool fine = params.model != AcsModel::k10390;
  if (fine) {
    CheckSeries(t_s, tm.pitch_fine_V.size(), m + " pitch_fine_V");
    CheckSeries(t_s, tm.yaw_fine_V.size(), m + " yaw_fine_V");
  }
  GyroSeries out;
  out.t_s = t_s;
  out.roll = ConvertAcsSingle(params.roll, tm.roll_V);
  out.pitch = ConvertAcsCoarseFine(params.pitch_coarse, fine ? &*params.pitch_fine : nullptr,
                                   tm.pitch_coarse_V, fine ? &tm.pitch_fine_V : nullptr, params);
  out.yaw = ConvertAcsCoarseFine(params.yaw_coarse, fine ? &*params.yaw_fine : nullptr, tm.yaw_coarse_V,
                                 fine ? &tm.yaw_fine_V : nullptr, params);
  return out;
}

}  // namespace spinaxis
