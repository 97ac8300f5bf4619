// \brief The 1974 report's closed-form attitude equations (sections 1.4, 2.6, 3.1-3.4, 4.2).
#include "estimator/legacy_closed_forms.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "models/errors.h"

namespace spinaxis::legacy {
namespace {

constexpr double kSingularSin2 = 1e-10;      // sin^2 below which a two-vector solution fails
constexpr double kRadicandTolerance = 0.05;  // noise allowance on a radicand before it is an error
constexpr double kRatioTolerance = 0.05;     // noise allowance on a cosine ratio beyond +-1
constexpr double kUnitTolerance = 1e-6;

std::string Num(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}

void RequireFinite(double x, const char* what) {
  if (!std::isfinite(x)) throw InputError(std::string(what) + " is not finite (" + Num(x) + ")");
}

Eigen::Vector3d UnitOrThrow(const Eigen::Vector3d& v, const char* what) {
  if (!v.allFinite()) throw InputError(std::string(what) + " has a non-finite component");
  const double n = v.norm();
  if (!(n > 0.0)) throw InputError(std::string(what) + " is the zero vector");
  return v / n;
}

// asin with clamping of a noisy argument; sets *clamped when |x| > 1.
double ClampedAsin(double x, bool* clamped) {
  if (x > 1.0 || x < -1.0) {
    *clamped = true;
    x = std::clamp(x, -1.0, 1.0);
  }
  return std::asin(x);
}

// A radicand that noise made slightly negative: clamp to 0 and flag; beyond the tolerance throw.
double ClampedRadicand(double radicand, bool* clamped, const std::string& context) {
  if (radicand >= 0.0) return radicand;
  if (radicand < -kRadicandTolerance) {
    throw ComputationError(context + ": the radicand is " + Num(radicand) +
                           " (< -" + Num(kRadicandTolerance) +
                           "): the readings are inconsistent with any geometry");
  }
  *clamped = true;
  return 0.0;
}

// Cosine ratio of sections 3.1/4.2: M = (H.M)_2 / H_c, clamped into [-1, 1] with a tolerance.
MoonInSensorPlane MoonFromZeroChannel(const Eigen::Vector3d& field_N, const Eigen::Vector3d& moon_N,
                                      double h_c, const char* channel, bool along_axis) {
  const Eigen::Vector3d H = UnitOrThrow(field_N, "field_N");
  const Eigen::Vector3d M = UnitOrThrow(moon_N, "moon_N");
  RequireFinite(h_c, channel);
  if (std::abs(h_c) < 1e-6) {
    throw ComputationError(std::string("(H.M)_2 / ") + channel + ": " + channel + " = " + Num(h_c) +
                           " is zero; this channel must be the one that does NOT read zero");
  }
  const double hm = M(0) * H(0) + M(1) * H(1) + M(2) * H(2);  // Eq. (3.1-6)
  double ratio = hm / h_c;
  MoonInSensorPlane out;
  if (std::abs(ratio) > 1.0) {
    if (std::abs(ratio) > 1.0 + kRatioTolerance) {
      throw ComputationError(std::string("(H.M)_2 / ") + channel + " = " + Num(ratio) +
                             " is not a cosine: the other channel does not read zero at this "
                             "time, or the field/Moon directions are inconsistent");
    }
    ratio = std::clamp(ratio, -1.0, 1.0);
    out.clamped = true;
  }
  const double other = std::sin(std::acos(ratio));  // the report's sin(cos^-1(.)), >= 0
  if (along_axis) {
    out.m_x = ratio;
    out.m_u = other;
  } else {
    out.m_u = ratio;
    out.m_x = other;
  }
  return out;
}

}  // namespace

// ---- Section 2.1 / 2.6 / 3.1 helpers. ----

MoonInSensorPlane MoonFromLunarSensorAngle(double lunar_angle_rad) {
  RequireFinite(lunar_angle_rad, "lunar sensor angle");
  if (std::abs(lunar_angle_rad) > kPi / 2) {
    throw InputError("lunar sensor angle " + Num(RadToDeg(lunar_angle_rad)) +
                     " deg is beyond +-90 deg from the sensor centre line (Moon behind the sensor)");
  }
  MoonInSensorPlane out;
  out.m_x = std::sin(lunar_angle_rad);
  out.m_u = std::cos(lunar_angle_rad);
  return out;
}

MoonInSensorPlane MoonFromZeroLunarAxisChannel(const Eigen::Vector3d& field_N,
                                               const Eigen::Vector3d& moon_N, double h_x) {
  // Section 3.1 as written: M_x = (H.M)_2 / H_x, M_u = sin(cos^-1(M_x)); it follows from (3.1-7)
  // when H_u (the section-2.6 channel along the lunar sensor) reads zero, not the axial one.
  return MoonFromZeroChannel(field_N, moon_N, h_x, "H_x", /*along_axis=*/true);
}

MoonInSensorPlane MoonFromZeroAxialChannel(const Eigen::Vector3d& field_N,
                                           const Eigen::Vector3d& moon_N, double h_u) {
  // Section 4.2: (H.M)_2 = M_u H_u, M_u = (H.M)_2 / H_u, M_x = sin(cos^-1(M_u)).
  return MoonFromZeroChannel(field_N, moon_N, h_u, "H_u", /*along_axis=*/false);
}

LateralComponents LateralComponentsFromYZ(double h_y, double h_z, double chi_rad) {
  RequireFinite(h_y, "H_y");
  RequireFinite(h_z, "H_z");
  RequireFinite(chi_rad, "chi");
  LateralComponents out;
  out.h_u = h_y * std::cos(chi_rad) + h_z * std::sin(chi_rad);  // section 2.6
  out.h_w = -h_y * std::sin(chi_rad) + h_z * std::cos(chi_rad);  // W = X x U
  return out;
}

// ---- Section 3.1. ----

const ReadoutAxisRoot& ReadoutAxisSolution::ForMeasuredHw(double measured_h_w) const {
  if (!std::isfinite(measured_h_w)) throw InputError("measured H_w is not finite");
  return measured_h_w >= 0.0 ? roots[0] : roots[1];
}

ReadoutAxisSolution AxisAtLunarReadout(const Eigen::Vector3d& field_N,
                                       const Eigen::Vector3d& moon_N,
                                       const LunarReadoutReadings& r) {
  const Eigen::Vector3d H = UnitOrThrow(field_N, "field_N");
  const Eigen::Vector3d M = UnitOrThrow(moon_N, "moon_N");
  RequireFinite(r.h_x, "H_x");
  RequireFinite(r.m_x, "M_x");
  RequireFinite(r.m_u, "M_u");
  if (r.h_u) RequireFinite(*r.h_u, "H_u");
  if (std::abs(r.h_x) > 1.0 + kUnitTolerance) {
    throw InputError("H_x = " + Num(r.h_x) + " is not a normalised component (|H_x| > 1)");
  }
  if (r.m_u < 0.0) {
    throw InputError("M_u = " + Num(r.m_u) +
                     " < 0: the lunar sensor reads out only with the Moon on its side");
  }
  if (std::abs(r.m_x * r.m_x + r.m_u * r.m_u - 1.0) > kUnitTolerance) {
    throw InputError("M_x^2 + M_u^2 = " + Num(r.m_x * r.m_x + r.m_u * r.m_u) +
                     " is not 1: M lies in the X-U plane as a unit vector (Eq. 3.1-1)");
  }
  const double x_m = H(0), y_m = H(1), z_m = H(2);
  const double m1 = M(0), m2 = M(1), m3 = M(2);

  ReadoutAxisSolution out;
  const double hm = m1 * x_m + m2 * y_m + m3 * z_m;  // Eq. (3.1-6)
  out.hm_dot = hm;
  const double den = 1.0 - hm * hm;
  if (den < kSingularSin2) {
    throw ComputationError("field and Moon directions are parallel (1 - (H.M)^2 = " + Num(den) +
                           "): Eqs. (3.1-8)/(3.1-9) are singular at this readout");
  }

  // |H_w|: from the phase-shifted channel H_u, or from the geometry alone (Gram determinant).
  double hw_abs = 0.0;
  if (r.h_u) {
    out.hw_radicand = 1.0 - r.h_x * r.h_x - (*r.h_u) * (*r.h_u);
    hw_abs = std::sqrt(ClampedRadicand(out.hw_radicand, &out.radicand_clamped,
                                       "H_w = +-sqrt(1 - H_x^2 - H_u^2)"));
  } else {
    if (r.m_u < 1e-9) {
      throw ComputationError("M_u = " + Num(r.m_u) +
                             " ~ 0 (Moon on the axis): H_w = -(HM_x)/M_u is undefined; give H_u");
    }
    out.hw_radicand = den - r.h_x * r.h_x - r.m_x * r.m_x + 2.0 * hm * r.h_x * r.m_x;
    const double hmx_abs = std::sqrt(ClampedRadicand(
        out.hw_radicand, &out.radicand_clamped,
        "(HM_x) = +-sqrt(1 - (H.M)^2 - H_x^2 - M_x^2 + 2 (H.M) H_x M_x)"));
    hw_abs = hmx_abs / r.m_u;
  }

  const double a = r.h_x - hm * r.m_x;  // (H_x - (H.M) M_x)
  const double b = r.m_x - hm * r.h_x;  // (M_x - (H.M) H_x)
  for (int k = 0; k < 2; ++k) {
    ReadoutAxisRoot& root = out.roots[k];
    root.h_w = k == 0 ? hw_abs : -hw_abs;
    root.hm_x = -root.h_w * r.m_u;  // (HM_x) = -H_w M_u
    const double c = root.hm_x;
    // Eq. (3.1-8); the (.)(y_m m1 - m2 x_m) etc. are components of the physical H x M (CrossN).
    const double num_up = a * z_m + b * m3 + c * (y_m * m1 - m2 * x_m);
    // Eq. (3.1-9), numerator (east) and denominator (north); evaluated with atan2 (quadrant).
    const double num_east = a * y_m + b * m2 + c * (x_m * m3 - z_m * m1);
    const double num_north = a * x_m + b * m1 + c * (z_m * m2 - m3 * y_m);
    root.raw_norm = Eigen::Vector3d(num_north, num_east, num_up).norm() / den;
    root.axis.el_rad = ClampedAsin(num_up / den, &root.sin_el_clamped);
    root.axis.az_rad =
        (num_north == 0.0 && num_east == 0.0) ? 0.0 : WrapTwoPi(std::atan2(num_east, num_north));
    root.axis_N = UnitNFromElAz(root.axis.el_rad, root.axis.az_rad);
  }
  return out;
}

// ---- Section 3.2. ----

const PrecessionAxisRoot& PrecessionAxisSolution::ForAxialSlope(double axial_slope_per_s,
                                                                double omega0_rad_s) const {
  RequireFinite(axial_slope_per_s, "axial slope");
  RequireFinite(omega0_rad_s, "omega_0");
  const double p = axial_slope_per_s * omega0_rad_s;
  if (p == 0.0) {
    throw ComputationError(
        "the sign of (He_N e_r) is undetermined: the axial slope or omega_0 is zero (at an "
        "extremum of the axial magnetometer the two roots coincide)");
  }
  // d(H.e_N)/dt = -omega_0 (He_N e_r): positive product -> (He_N e_r) < 0 -> roots[1].
  return p > 0.0 ? roots[1] : roots[0];
}

PrecessionAxisSolution PrecessionAxis(const Eigen::Vector3d& field_N, const ElAz& axis,
                                      double alpha_rad, double beta_H_rad) {
  const Eigen::Vector3d H = UnitOrThrow(field_N, "field_N");
  RequireFinite(axis.el_rad, "axis elevation");
  RequireFinite(axis.az_rad, "axis azimuth");
  RequireFinite(alpha_rad, "alpha");
  RequireFinite(beta_H_rad, "beta_H");
  if (!(alpha_rad > 0.0 && alpha_rad < kPi)) {
    throw InputError("cone half-angle alpha = " + Num(RadToDeg(alpha_rad)) +
                     " deg is outside (0, 180) deg");
  }
  if (!(beta_H_rad >= 0.0 && beta_H_rad <= kPi)) {
    throw InputError("beta_H = " + Num(RadToDeg(beta_H_rad)) + " deg is outside [0, 180] deg");
  }
  const double x_m = H(0), y_m = H(1), z_m = H(2);
  const double st = std::sin(axis.el_rad), ct = std::cos(axis.el_rad);
  const double sp = std::sin(axis.az_rad), cp = std::cos(axis.az_rad);
  const Eigen::Vector3d e_N(ct * cp, ct * sp, st);

  PrecessionAxisSolution out;
  const double cg = H.dot(e_N);  // cos gamma_1
  out.cos_gamma1 = cg;
  const double sg2 = 1.0 - cg * cg;  // the report's "sin gamma_1^2"
  if (sg2 < kSingularSin2) {
    throw ComputationError("the rocket axis is along the field (sin^2 gamma_1 = " + Num(sg2) +
                           "): Eqs. (3.2-1)/(3.2-2) are singular");
  }
  const double ca = std::cos(alpha_rad), sa = std::sin(alpha_rad);
  const double cb = std::cos(beta_H_rad), sb = std::sin(beta_H_rad);
  out.radicand = sa * sa * sb * sb - (cg - cb * ca) * (cg - cb * ca);
  const double t_abs = std::sqrt(ClampedRadicand(
      out.radicand, &out.radicand_clamped,
      "(He_N e_r) = +-sqrt(sin^2 a sin^2 b_H - (cos g1 - cos b_H cos a)^2)"));

  // Components of the physical H x e_N (CrossN), exactly as the report writes them.
  const double he_r_c = y_m * ct * cp - x_m * ct * sp;      // (He_N e_r_c)
  const double he_phi_c = x_m * st - z_m * ct * cp;         // (He_N e_phi_c)
  const double he_theta_c = z_m * ct * sp - y_m * st;       // (He_N e_theta_c)
  const double a = cb - cg * ca;  // (cos b_H - cos g1 cos a)
  const double b = ca - cg * cb;  // (cos a - cos g1 cos b_H)
  for (int k = 0; k < 2; ++k) {
    PrecessionAxisRoot& root = out.roots[k];
    root.he_n_e_r = k == 0 ? t_abs : -t_abs;
    const double t = root.he_n_e_r;
    const double num_up = a * z_m + b * st + t * he_r_c;                  // Eq. (3.2-1)
    const double num_east = a * y_m + b * ct * sp + t * he_phi_c;         // Eq. (3.2-2) numerator
    const double num_north = a * x_m + b * ct * cp + t * he_theta_c;      // and denominator
    root.axis.el_rad = ClampedAsin(num_up / sg2, &root.sin_el_clamped);
    root.axis.az_rad =
        (num_north == 0.0 && num_east == 0.0) ? 0.0 : WrapTwoPi(std::atan2(num_east, num_north));
    root.axis_N = UnitNFromElAz(root.axis.el_rad, root.axis.az_rad);
  }
  return out;
}

// ---- Section 3.3. ----

PrecessionFrame MakePrecessionFrame(const ElAz& p) {
  RequireFinite(p.el_rad, "precession axis elevation");
  RequireFinite(p.az_rad, "precession axis azimuth");
  const double st = std::sin(p.el_rad), ct = std::cos(p.el_rad);
  const double sp = std::sin(p.az_rad), cp = std::cos(p.az_rad);
  PrecessionFrame f;
  f.e_r_N = Eigen::Vector3d(ct * cp, ct * sp, st);
  f.e_theta_N = Eigen::Vector3d(-st * cp, -st * sp, ct);
  f.e_phi_N = Eigen::Vector3d(-sp, cp, 0.0);
  return f;
}

double PhaseChiFromAxialMaximum(const Eigen::Vector3d& field_N, const ElAz& precession_axis,
                                double omega0_rad_s, double t0_s) {
  const Eigen::Vector3d H = UnitOrThrow(field_N, "field_N");
  RequireFinite(omega0_rad_s, "omega_0");
  RequireFinite(t0_s, "t0");
  const PrecessionFrame f = MakePrecessionFrame(precession_axis);
  const double h_theta = H.dot(f.e_theta_N), h_phi = H.dot(f.e_phi_N);
  if (h_theta * h_theta + h_phi * h_phi < 1e-12) {
    throw ComputationError(
        "the field is along the axis of precession: the axial magnetometer has no maximum, "
        "chi is undefined");
  }
  // Section 3.3 writes atan((H.e_theta)/(H.e_phi)); the maximum is at tan(w0 t0 + chi) =
  // h_phi / h_theta with cos(w0 t0 + chi) of the sign of h_theta (Eqs. 3.4.2-2/3): atan2 below.
  return WrapPi(std::atan2(h_phi, h_theta) - omega0_rad_s * t0_s);
}

Eigen::Vector3d GeneratedAxisN(const LegacyConeModel& m, double t_s) {
  RequireFinite(m.alpha_rad, "alpha");
  RequireFinite(m.omega0_rad_s, "omega_0");
  RequireFinite(m.chi_rad, "chi");
  RequireFinite(t_s, "t");
  const PrecessionFrame f = MakePrecessionFrame(m.precession_axis);
  const double ca = std::cos(m.alpha_rad), sa = std::sin(m.alpha_rad);
  const double psi = m.omega0_rad_s * t_s + m.chi_rad;
  const double c = std::cos(psi), s = std::sin(psi);  // (3.3-1): sin(w0 t + chi), not (sin w0 t + chi)
  // Eq. (3.3-1) writes "e_phi_c" for the third unit vector: it is e_phi (3.3-2 uses a_3j).
  // Eq. (3.3-2): a_1j = e_r, a_2j = e_theta, a_3j = e_phi components. The report's vertical line
  // omits a_33 sin a sin(w0 t + chi); a_33 = e_phi . e_r_c = 0, so nothing is lost.
  Eigen::Vector3d e;
  for (int j = 0; j < 3; ++j) {
    e(j) = f.e_r_N(j) * ca + f.e_theta_N(j) * sa * c + f.e_phi_N(j) * sa * s;
  }
  return e;
}

ElAz GeneratedAxisElAz(const LegacyConeModel& m, double t_s) {
  const Eigen::Vector3d e = GeneratedAxisN(m, t_s);  // (cos a_theta, cos a_phi, cos a_r), (3.3-3)
  ElAz out;
  out.el_rad = std::asin(std::clamp(e(2), -1.0, 1.0));  // sin theta_a = cos alpha_r
  out.az_rad = (e(0) == 0.0 && e(1) == 0.0) ? 0.0 : WrapTwoPi(std::atan2(e(1), e(0)));
  return out;
}

double SimulatedMagneticCosine(const LegacyConeModel& m, const Eigen::Vector3d& field_N,
                               double t_s) {
  const Eigen::Vector3d H = UnitOrThrow(field_N, "field_N");
  const Eigen::Vector3d e = GeneratedAxisN(m, t_s);
  return H(0) * e(0) + H(1) * e(1) + H(2) * e(2);  // Eq. (3.4-1)
}

double SimulatedLunarCosine(const LegacyConeModel& m, const Eigen::Vector3d& moon_N, double t_s) {
  const Eigen::Vector3d M = UnitOrThrow(moon_N, "moon_N");
  const Eigen::Vector3d e = GeneratedAxisN(m, t_s);
  return M(0) * e(0) + M(1) * e(1) + M(2) * e(2);  // Eq. (3.4-2)
}

// ---- Section 3.4.2. ----

std::vector<CriticalValue> CriticalValues(const LegacyConeModel& m,
                                          const Eigen::Vector3d& unit_vector_N, double t_begin_s,
                                          double t_end_s) {
  const Eigen::Vector3d V = UnitOrThrow(unit_vector_N, "unit_vector_N");
  RequireFinite(m.alpha_rad, "alpha");
  RequireFinite(m.omega0_rad_s, "omega_0");
  RequireFinite(m.chi_rad, "chi");
  RequireFinite(t_begin_s, "t_begin");
  RequireFinite(t_end_s, "t_end");
  if (m.omega0_rad_s == 0.0) throw InputError("omega_0 = 0: the generated axis does not move");
  if (t_end_s < t_begin_s) {
    throw InputError("t_end = " + Num(t_end_s) + " s is before t_begin = " + Num(t_begin_s) + " s");
  }
  const PrecessionFrame f = MakePrecessionFrame(m.precession_axis);
  const double v_r = V.dot(f.e_r_N), v_theta = V.dot(f.e_theta_N), v_phi = V.dot(f.e_phi_N);
  if (v_theta * v_theta + v_phi * v_phi < 1e-12 || std::abs(std::sin(m.alpha_rad)) < 1e-12) {
    throw ComputationError(
        "the simulated cosine is constant (vector along the axis of precession, or alpha = 0): "
        "it has no critical values");
  }
  // Critical values: d/dt = w0 sin a [-v_theta sin(w0 t + chi) + v_phi cos(w0 t + chi)] = 0
  // (the report's bracket "[h_theta - sin(..) + h_phi cos(..)]" is a typesetting error).
  const double psi_max = std::atan2(v_phi, v_theta);  // Eqs. (3.4.2-2/3)
  const double beta = std::atan2(std::hypot(v_theta, v_phi), v_r);  // angle of V from e_r
  const double value_max = std::cos(beta - m.alpha_rad);            // Eq. (3.4.2-4)
  const double value_min = std::cos(beta + m.alpha_rad);            // Eq. (3.4.2-5)
  const double psi_b = m.omega0_rad_s * t_begin_s + m.chi_rad;
  const double psi_e = m.omega0_rad_s * t_end_s + m.chi_rad;
  const double lo = std::min(psi_b, psi_e), hi = std::max(psi_b, psi_e);
  const double j_lo = std::ceil((lo - psi_max) / kPi), j_hi = std::floor((hi - psi_max) / kPi);
  if (j_hi - j_lo > 1e7) throw InputError("more than 1e7 critical values requested");
  std::vector<CriticalValue> out;
  for (double j = j_lo; j <= j_hi; j += 1.0) {
    CriticalValue cv;
    cv.t_s = (psi_max + kPi * j - m.chi_rad) / m.omega0_rad_s;
    cv.is_maximum = std::fmod(std::abs(j), 2.0) == 0.0;
    cv.value = cv.is_maximum ? value_max : value_min;
    out.push_back(cv);
  }
  if (m.omega0_rad_s < 0.0) std::reverse(out.begin(), out.end());  // time order
  return out;
}

AxialExtremes AxialExtremesFromCone(double alpha_rad, double beta_H_rad) {
  RequireFinite(alpha_rad, "alpha");
  RequireFinite(beta_H_rad, "beta_H");
  AxialExtremes out;
  out.max = std::cos(beta_H_rad - alpha_rad);  // Eq. (3.4.2-4)
  out.min = std::cos(beta_H_rad + alpha_rad);  // Eq. (3.4.2-5)
  return out;
}

ConeFromExtremes ConeFromAxialExtremes(double max_cos, double min_cos) {
  RequireFinite(max_cos, "max of the axial magnetometer");
  RequireFinite(min_cos, "min of the axial magnetometer");
  if (max_cos < min_cos) {
    throw InputError("axial maximum " + Num(max_cos) + " is below the minimum " + Num(min_cos));
  }
  ConeFromExtremes out;
  auto clamp_one = [&](double x, const char* what) {
    if (std::abs(x) <= 1.0) return x;
    if (std::abs(x) > 1.0 + kRatioTolerance) {
      throw InputError(std::string("axial ") + what + " " + Num(x) +
                       " is not a normalised cosine (|x| > 1.05): normalise by the field magnitude");
    }
    out.clamped = true;
    return std::clamp(x, -1.0, 1.0);
  };
  const double a_max = std::acos(clamp_one(max_cos, "maximum"));  // beta_H - alpha
  const double a_min = std::acos(clamp_one(min_cos, "minimum"));  // beta_H + alpha
  out.alpha_rad = 0.5 * (a_min - a_max);
  out.beta_H_rad = 0.5 * (a_min + a_max);
  return out;
}

// ---- Section 1.4. ----

double PhaseShiftDeg(double t_gen_s, double t_meas_s, double delta_t_meas_s) {
  RequireFinite(t_gen_s, "T_gen");
  RequireFinite(t_meas_s, "T_meas");
  RequireFinite(delta_t_meas_s, "Delta T_meas");
  if (!(delta_t_meas_s > 0.0)) {
    throw InputError("Delta T_meas = " + Num(delta_t_meas_s) + " s is not positive");
  }
  return (t_gen_s - t_meas_s) / delta_t_meas_s * 360.0;
}

PhaseRelation PhaseRelationFromChi(double chi_deg) {
  RequireFinite(chi_deg, "chi");
  if (chi_deg < 0.0 || chi_deg > 360.0) {
    throw InputError("phase shift chi = " + Num(chi_deg) + " deg is outside [0, 360] deg");
  }
  return chi_deg <= 180.0 ? PhaseRelation::kPredictedLagsOrCoincides : PhaseRelation::kMeasuredLags;
}

std::vector<PhaseShiftRow> PhaseShiftTable(const std::vector<ExtremumRecord>& measured,
                                           const std::vector<ExtremumRecord>& generated) {
  auto check = [](const std::vector<ExtremumRecord>& table, const char* name, bool need_dt) {
    for (std::size_t i = 0; i < table.size(); ++i) {
      RequireFinite(table[i].t_s, name);
      if (need_dt && !(table[i].delta_t_s > 0.0)) {
        throw InputError(std::string(name) + " row " + std::to_string(i) + ": Delta T = " +
                         Num(table[i].delta_t_s) + " s is not positive");
      }
      if (i > 0 && table[i].t_s < table[i - 1].t_s) {
        throw InputError(std::string(name) + " row " + std::to_string(i) + ": time " +
                         Num(table[i].t_s) + " s is before " + Num(table[i - 1].t_s) + " s");
      }
    }
  };
  check(measured, "measured extremum table", true);
  check(generated, "generated extremum table", false);
  std::vector<PhaseShiftRow> rows;
  for (const ExtremumRecord& meas : measured) {
    // In the merged time order, the generated value that follows this measured one (a tie
    // counts as following: chi = 0, coincident).
    const auto it = std::lower_bound(
        generated.begin(), generated.end(), meas.t_s,
        [](const ExtremumRecord& g, double t) { return g.t_s < t; });
    if (it == generated.end() || it->t_s > meas.t_s + meas.delta_t_s) continue;
    PhaseShiftRow row;
    row.measured = meas;
    row.generated = *it;
    // Rounding may put T_gen = T_meas + Delta T a hair above 360 deg: keep chi in [0, 360].
    row.chi_deg = std::min(PhaseShiftDeg(it->t_s, meas.t_s, meas.delta_t_s), 360.0);
    row.relation = PhaseRelationFromChi(row.chi_deg);
    row.lag_deg = row.relation == PhaseRelation::kPredictedLagsOrCoincides ? row.chi_deg
                                                                            : 360.0 - row.chi_deg;
    rows.push_back(row);
  }
  return rows;
}

}  // namespace spinaxis::legacy
