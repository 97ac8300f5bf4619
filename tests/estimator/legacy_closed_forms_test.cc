// \brief Tests of the report's closed forms (sections 1.4, 2.6, 3.1-3.4, 4.2) against brute force:
// TRIAD in the right-handed NED frame, Rodrigues rotations, dense sampling and constructed tables.
#include "estimator/legacy_closed_forms.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis::legacy {
namespace {

using Eigen::Vector3d;

Vector3d RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vector3d v;
  do {
    v = Vector3d(n(rng), n(rng), n(rng));
  } while (v.norm() < 1e-3);
  return v.normalized();
}

double Uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

std::string Sci(double x) {
  std::ostringstream s;
  s << std::scientific << std::setprecision(2) << x;
  return s.str();
}

double AngleBetween(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Physical cross product of two NEU vectors computed in the right-handed NED frame, independent
// of CrossN: the brute force must not share the convention it checks.
Vector3d PhysicalCrossN(const Vector3d& a_N, const Vector3d& b_N) {
  return NeuFromNed<double>(NedFromNeu<double>(a_N).cross(NedFromNeu<double>(b_N)));
}

// Physical rotation of a NEU vector by angle [rad] right-handed about a NEU unit axis (done in NED).
Vector3d RotateN(const Vector3d& axis_N, double angle_rad, const Vector3d& v_N) {
  const Eigen::Matrix3d R = RotationAbout<double>(NedFromNeu<double>(axis_N), angle_rad);
  return NeuFromNed<double>(R * NedFromNeu<double>(v_N));
}

// TRIAD: the sensor frame (X, U, W right-handed) from H, M in sensor components and in NEU; the
// rotation is built in NED (right-handed), and the rocket axis X is returned in NEU.
Vector3d TriadAxisN(const Vector3d& h_S, const Vector3d& m_S, const Vector3d& H_N,
                    const Vector3d& M_N) {
  auto triad = [](const Vector3d& a, const Vector3d& b) {
    Eigen::Matrix3d T;
    const Vector3d t1 = a.normalized();
    const Vector3d t2 = a.cross(b).normalized();
    T.col(0) = t1;
    T.col(1) = t2;
    T.col(2) = t1.cross(t2);
    return T;
  };
  const Eigen::Matrix3d R_NED_S =
      triad(NedFromNeu<double>(H_N), NedFromNeu<double>(M_N)) * triad(h_S, m_S).transpose();
  return NeuFromNed<double>(R_NED_S.col(0));
}

// A random readout geometry: axis e_N, field H, Moon M, and the sensor-frame measurements.
struct Readout {
  Vector3d e_N, u_N, w_N, H, M;
  double h_x, h_u, h_w, m_x, m_u;
};
Readout MakeReadout(const Vector3d& e_N, const Vector3d& H, const Vector3d& M) {
  Readout r;
  r.e_N = e_N;
  r.H = H;
  r.M = M;
  r.u_N = (M - M.dot(e_N) * e_N).normalized();  // Moon in the X-U half plane, M_u >= 0
  r.w_N = PhysicalCrossN(e_N, r.u_N);           // W = X x U
  r.h_x = H.dot(e_N);
  r.h_u = H.dot(r.u_N);
  r.h_w = H.dot(r.w_N);
  r.m_x = M.dot(e_N);
  r.m_u = M.dot(r.u_N);
  return r;
}

// ---- Section 3.1 ----

TEST(LegacyReadoutAxis, RandomGeometriesRecoverTheAxisWithTheSignOfHw) {
  std::mt19937 rng(20240501);
  int tested = 0;
  double worst_right = 0.0, worst_triad = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Readout r = MakeReadout(RandomUnit(rng), RandomUnit(rng), RandomUnit(rng));
    if (1.0 - std::pow(r.H.dot(r.M), 2) < 1e-3) continue;  // near-singular, tested separately
    if (r.m_u < 1e-3) continue;
    ++tested;
    // Brute force: TRIAD with the true H_w gives the axis, with -H_w the mirror root.
    const Vector3d triad_true =
        TriadAxisN(Vector3d(r.h_x, r.h_u, r.h_w), Vector3d(r.m_x, r.m_u, 0), r.H, r.M);
    const Vector3d triad_mirror =
        TriadAxisN(Vector3d(r.h_x, r.h_u, -r.h_w), Vector3d(r.m_x, r.m_u, 0), r.H, r.M);
    worst_triad = std::max(worst_triad, AngleBetween(triad_true, r.e_N));
    for (const bool with_hu : {true, false}) {
      LunarReadoutReadings in;
      in.h_x = r.h_x;
      in.m_x = r.m_x;
      in.m_u = r.m_u;
      if (with_hu) in.h_u = r.h_u;
      const ReadoutAxisSolution s = AxisAtLunarReadout(2.7 * r.H, 0.3 * r.M, in);
      EXPECT_NEAR(s.hm_dot, r.H.dot(r.M), 1e-14);
      const ReadoutAxisRoot& chosen = s.ForMeasuredHw(r.h_w);
      const ReadoutAxisRoot& other = s.ForMeasuredHw(-r.h_w);
      const double err = AngleBetween(chosen.axis_N, triad_true);
      worst_right = std::max(worst_right, err);
      EXPECT_LT(err, 1e-7) << "trial " << trial << " with_hu " << with_hu;
      EXPECT_LT(AngleBetween(other.axis_N, triad_mirror), 1e-6) << "trial " << trial;
      EXPECT_NEAR(chosen.h_w, r.h_w, 1e-9);
      EXPECT_NEAR(chosen.hm_x, -r.h_w * r.m_u, 1e-9);
      // (HM_x) = X . (H x M) with the physical cross product.
      EXPECT_NEAR(chosen.hm_x, r.e_N.dot(PhysicalCrossN(r.H, r.M)), 1e-9);
      EXPECT_NEAR(chosen.raw_norm, 1.0, 1e-9);
      EXPECT_FALSE(chosen.sin_el_clamped && std::abs(r.e_N(2)) < 0.999);
      // Both roots satisfy the two scalar constraints; the wrong one differs when H_w != 0.
      EXPECT_NEAR(other.axis_N.dot(r.H), r.h_x, 1e-7);
      EXPECT_NEAR(other.axis_N.dot(r.M), r.m_x, 1e-7);
      if (std::abs(r.h_w) > 0.05) {
        EXPECT_GT(AngleBetween(other.axis_N, r.e_N), 1e-3);
      }
    }
  }
  EXPECT_GT(tested, 1800);
  EXPECT_LT(worst_triad, 1e-10);  // the brute force itself reproduces the constructed axis
  RecordProperty("worst_axis_error_rad", Sci(worst_right));
}

TEST(LegacyReadoutAxis, CrossProductTermsArePhysicalNotNeuComponentCross) {
  // With the component cross product (the wrong convention in left-handed NEU) the root chosen
  // by the sign of H_w would be the mirror: check the report's (y_m m1 - m2 x_m) is physical.
  const Vector3d H = Vector3d(0.4, 0.1, 0.9).normalized();
  const Vector3d M = Vector3d(-0.3, -0.9, 0.1).normalized();
  const Vector3d e_N = Vector3d(0.2, 0.3, 0.93).normalized();
  const Readout r = MakeReadout(e_N, H, M);
  const Vector3d phys = PhysicalCrossN(H, M);
  EXPECT_NEAR(phys(2), H(1) * M(0) - M(1) * H(0), 1e-15);  // the report's vertical term
  EXPECT_NEAR(phys(2), -H.cross(M)(2), 1e-15);
  LunarReadoutReadings in{r.h_x, r.m_x, r.m_u, r.h_u};
  const ReadoutAxisSolution s = AxisAtLunarReadout(H, M, in);
  EXPECT_LT(AngleBetween(s.ForMeasuredHw(r.h_w).axis_N, e_N), 1e-9);
  EXPECT_GT(AngleBetween(s.ForMeasuredHw(-r.h_w).axis_N, e_N), 0.05);
}

TEST(LegacyReadoutAxis, LunarAngleAndPhaseShiftedChannelsGiveTheAxis) {
  // Build the body frame (X, Y, Z) with the lunar sensor 45 deg from Y (Figure 1, section 2.6),
  // read the lunar angle L toward the nose, the Y and Z magnetometers, and recover the axis.
  std::mt19937 rng(7);
  const double chi = DegToRad(45.0);
  for (int trial = 0; trial < 300; ++trial) {
    const Vector3d e_N = RandomUnit(rng);
    Vector3d u_N = RandomUnit(rng);
    u_N = (u_N - u_N.dot(e_N) * e_N).normalized();
    const Vector3d w_N = PhysicalCrossN(e_N, u_N);
    const double L = DegToRad(Uniform(rng, -26.0, 70.0));
    const Vector3d M = std::sin(L) * e_N + std::cos(L) * u_N;
    const Vector3d H = RandomUnit(rng);
    if (1.0 - std::pow(H.dot(M), 2) < 1e-3) continue;
    const Vector3d y_N = std::cos(chi) * u_N - std::sin(chi) * w_N;
    const Vector3d z_N = std::sin(chi) * u_N + std::cos(chi) * w_N;
    EXPECT_LT((PhysicalCrossN(e_N, y_N) - z_N).norm(), 1e-12);  // body frame right-handed
    const LateralComponents lat = LateralComponentsFromYZ(H.dot(y_N), H.dot(z_N), chi);
    EXPECT_NEAR(lat.h_u, H.dot(u_N), 1e-12);
    EXPECT_NEAR(lat.h_w, H.dot(w_N), 1e-12);
    const MoonInSensorPlane moon = MoonFromLunarSensorAngle(L);
    EXPECT_NEAR(moon.m_x, M.dot(e_N), 1e-12);
    EXPECT_NEAR(moon.m_u, M.dot(u_N), 1e-12);
    LunarReadoutReadings in{H.dot(e_N), moon.m_x, moon.m_u, lat.h_u};
    const ReadoutAxisSolution s = AxisAtLunarReadout(H, M, in);
    EXPECT_LT(AngleBetween(s.ForMeasuredHw(lat.h_w).axis_N, e_N), 1e-7) << trial;
  }
  EXPECT_THROW(MoonFromLunarSensorAngle(DegToRad(95.0)), InputError);
}

TEST(LegacyReadoutAxis, ZeroLunarAxisChannelVariantOfSection31) {
  // Section 3.1 as written, M_x = (H.M)_2 / H_x: exact when the section-2.6 channel H_u is zero.
  std::mt19937 rng(31);
  for (int trial = 0; trial < 200; ++trial) {
    const Vector3d e_N = RandomUnit(rng);
    Vector3d u_N = RandomUnit(rng);
    u_N = (u_N - u_N.dot(e_N) * e_N).normalized();
    const Vector3d w_N = PhysicalCrossN(e_N, u_N);
    const double g = Uniform(rng, 0.2, kPi - 0.2);  // field angle from the axis, H in X-W plane
    const double sign_w = trial % 2 ? 1.0 : -1.0;
    const Vector3d H = std::cos(g) * e_N + sign_w * std::sin(g) * w_N;
    const double L = DegToRad(Uniform(rng, -26.0, 70.0));
    const Vector3d M = std::sin(L) * e_N + std::cos(L) * u_N;
    if (std::abs(std::cos(g)) < 0.05) continue;
    const MoonInSensorPlane moon = MoonFromZeroLunarAxisChannel(H, M, H.dot(e_N));
    EXPECT_NEAR(moon.m_x, std::sin(L), 1e-10);
    EXPECT_NEAR(moon.m_u, std::cos(L), 1e-10);
    LunarReadoutReadings in{H.dot(e_N), moon.m_x, moon.m_u, 0.0};
    const ReadoutAxisSolution s = AxisAtLunarReadout(H, M, in);
    EXPECT_LT(AngleBetween(s.ForMeasuredHw(sign_w).axis_N, e_N), 1e-7) << trial;
  }
  // The formula divides by H_x: an axial channel at zero makes it singular, not NaN.
  const Vector3d e_N(0, 0, 1), u_N(1, 0, 0);
  const Vector3d w_N = PhysicalCrossN(e_N, u_N);
  const Vector3d H = w_N;  // H_x = 0, H_u = 0
  const Vector3d M = (0.5 * e_N + 0.8 * u_N).normalized();
  EXPECT_THROW(MoonFromZeroLunarAxisChannel(H, M, 0.0), ComputationError);
  // When H_u is not zero the ratio is not a cosine here: refused, not clamped silently.
  const Vector3d H2 = (0.1 * e_N + 0.99 * u_N).normalized();
  EXPECT_THROW(MoonFromZeroLunarAxisChannel(H2, M, H2.dot(e_N)), ComputationError);
}

TEST(LegacyReadoutAxis, ZeroAxialChannelVariantOfSection42) {
  // Section 4.2: H_x ~ 0, M_u = (H.M)_2 / H_u, M_x = sin(acos(M_u)) (so M_x >= 0).
  std::mt19937 rng(42);
  int negative_l = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vector3d e_N = RandomUnit(rng);
    Vector3d u_N = RandomUnit(rng);
    u_N = (u_N - u_N.dot(e_N) * e_N).normalized();
    const Vector3d w_N = PhysicalCrossN(e_N, u_N);
    const double g = Uniform(rng, 0.0, 2.0 * kPi);
    const Vector3d H = std::cos(g) * u_N + std::sin(g) * w_N;  // H_x = 0
    if (std::abs(std::cos(g)) < 0.3) continue;
    const double L = DegToRad(Uniform(rng, -26.0, 70.0));
    const Vector3d M = std::sin(L) * e_N + std::cos(L) * u_N;
    const MoonInSensorPlane moon = MoonFromZeroAxialChannel(H, M, H.dot(u_N));
    EXPECT_NEAR(moon.m_u, std::cos(L), 1e-10);
    // As written, the sign of M_x is lost: a Moon toward the tail (L < 0) comes out mirrored.
    EXPECT_NEAR(moon.m_x, std::abs(std::sin(L)), 1e-7);
    if (L < 0) {
      ++negative_l;
      continue;
    }
    if (1.0 - std::pow(H.dot(M), 2) < 1e-3) continue;
    LunarReadoutReadings in{0.0, moon.m_x, moon.m_u, H.dot(u_N)};
    const ReadoutAxisSolution s = AxisAtLunarReadout(H, M, in);
    EXPECT_LT(AngleBetween(s.ForMeasuredHw(std::sin(g)).axis_N, e_N), 1e-6) << trial;
  }
  EXPECT_GT(negative_l, 10);
  EXPECT_THROW(MoonFromZeroAxialChannel(Vector3d(1, 0, 0), Vector3d(0, 1, 0), 1e-9),
               ComputationError);
}

TEST(LegacyReadoutAxis, SingularAndNoisyCasesThrowOrFlagButNeverNaN) {
  const Vector3d H = Vector3d(0.3, 0.2, 0.9).normalized();
  // Field and Moon parallel.
  LunarReadoutReadings in{0.5, 0.6, 0.8, 0.1};
  EXPECT_THROW(AxisAtLunarReadout(H, H, in), ComputationError);
  EXPECT_THROW(AxisAtLunarReadout(H, -H * 3.0, in), ComputationError);
  // Inconsistent inputs.
  EXPECT_THROW(AxisAtLunarReadout(H, Vector3d(1, 0, 0), {0.5, 0.6, 0.7, 0.1}), InputError);
  EXPECT_THROW(AxisAtLunarReadout(H, Vector3d(1, 0, 0), {0.5, 0.6, -0.8, 0.1}), InputError);
  EXPECT_THROW(AxisAtLunarReadout(H, Vector3d(0, 0, 0), in), InputError);
  EXPECT_THROW(
      AxisAtLunarReadout(H, Vector3d(1, 0, 0), {std::numeric_limits<double>::quiet_NaN(), 0.6, 0.8, std::nullopt}),
      InputError);
  // Slightly negative radicand from noise (H_x^2 + H_u^2 = 1 + 1e-4): clamped, flagged, finite.
  const Readout r = MakeReadout(Vector3d(0.1, 0.2, 0.97).normalized(), H,
                                Vector3d(-0.5, 0.8, 0.2).normalized());
  const double hu_noisy = std::copysign(std::sqrt(1.0 + 1e-4 - r.h_x * r.h_x), r.h_u);
  const ReadoutAxisSolution s = AxisAtLunarReadout(H, r.M, {r.h_x, r.m_x, r.m_u, hu_noisy});
  EXPECT_TRUE(s.radicand_clamped);
  EXPECT_LT(s.hw_radicand, 0.0);
  for (const ReadoutAxisRoot& root : s.roots) {
    EXPECT_TRUE(root.axis_N.allFinite());
    EXPECT_EQ(root.h_w, 0.0);
  }
  EXPECT_LT((s.roots[0].axis_N - s.roots[1].axis_N).norm(), 1e-15);
  // Grossly inconsistent: an error, not a clamp.
  EXPECT_THROW(AxisAtLunarReadout(H, r.M, {r.h_x, r.m_x, r.m_u, 1.2}), ComputationError);
  // Without H_u and with the Moon on the axis, H_w = -(HM_x)/M_u is undefined.
  EXPECT_THROW(AxisAtLunarReadout(H, Vector3d(1, 0, 0), {0.3, 1.0, 0.0, std::nullopt}),
               ComputationError);
}

// ---- Section 3.2 ----

// A cone: e_N(t) = rotation by w t + phase about e_r of a vector alpha from e_r (Rodrigues, NED).
Vector3d ConeAxisN(const Vector3d& e_r, double alpha, double phase, double omega, double t) {
  Vector3d p = Vector3d(0, 0, 1) - e_r(2) * e_r;
  if (p.norm() < 1e-6) p = Vector3d(1, 0, 0) - e_r(0) * e_r;
  p.normalize();
  const Vector3d start = std::cos(alpha) * e_r + std::sin(alpha) * p;
  return RotateN(e_r, omega * t + phase, start);
}

TEST(LegacyPrecessionAxis, RandomConesRecoverTheAxisAndTheSlopeRulePicksIt) {
  std::mt19937 rng(32);
  int tested = 0;
  double worst = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vector3d e_r = UnitNFromElAz(DegToRad(Uniform(rng, -85, 85)), Uniform(rng, 0, 2 * kPi));
    const double alpha = DegToRad(Uniform(rng, 1.0, 45.0));
    const double phase = Uniform(rng, 0, 2 * kPi);
    const double omega = (trial % 2 ? 1.0 : -1.0) * Uniform(rng, 0.1, 1.0);
    const Vector3d H = RandomUnit(rng);
    const Vector3d e_N = ConeAxisN(e_r, alpha, phase, omega, 0.0);
    const double beta = std::acos(H.dot(e_r));
    if (1.0 - std::pow(H.dot(e_N), 2) < 1e-3) continue;
    // Axial slope by central difference of the brute-force cone.
    const double dt = 1e-5;
    const double slope = (H.dot(ConeAxisN(e_r, alpha, phase, omega, dt)) -
                          H.dot(ConeAxisN(e_r, alpha, phase, omega, -dt))) / (2 * dt);
    ++tested;
    const PrecessionAxisSolution s = PrecessionAxis(H, ElAzFromN(e_N), alpha, beta);
    const double e0 = AngleBetween(s.roots[0].axis_N, e_r);
    const double e1 = AngleBetween(s.roots[1].axis_N, e_r);
    worst = std::max(worst, std::min(e0, e1));
    EXPECT_LT(std::min(e0, e1), 1e-7) << "trial " << trial;
    // The analytic derivative d(H.e_N)/dt = -w (He_N e_r), with the physical triple product.
    const double triple = PhysicalCrossN(H, e_N).dot(e_r);
    EXPECT_NEAR(slope, -omega * triple, 1e-7);
    if (std::abs(slope) > 1e-4) {
      const PrecessionAxisRoot& chosen = s.ForAxialSlope(slope, omega);
      EXPECT_LT(AngleBetween(chosen.axis_N, e_r), 1e-7) << "trial " << trial;
      EXPECT_NEAR(chosen.he_n_e_r, triple, 1e-9);
    }
    // Both roots meet the constraints of section 3.2.
    for (const PrecessionAxisRoot& root : s.roots) {
      EXPECT_NEAR(root.axis_N.dot(e_N), std::cos(alpha), 1e-7);
      EXPECT_NEAR(root.axis_N.dot(H), std::cos(beta), 1e-7);
    }
  }
  EXPECT_GT(tested, 1800);
  RecordProperty("worst_precession_axis_error_rad", Sci(worst));
}

TEST(LegacyPrecessionAxis, SingularAndNoisyCasesThrowOrFlagButNeverNaN) {
  const Vector3d H = UnitNFromElAz(DegToRad(60.0), DegToRad(11.6));
  // Axis along the field: sin gamma_1 = 0.
  EXPECT_THROW(PrecessionAxis(H, ElAzFromN(H), 0.2, 0.3), ComputationError);
  EXPECT_THROW(PrecessionAxis(H, ElAzFromN(-H), 0.2, 0.3), ComputationError);
  // gamma_1 slightly larger than alpha + beta_H (noise): radicand < 0, clamped, roots coincide.
  const ElAz axis{DegToRad(30.0), DegToRad(200.0)};
  const double gamma1 = std::acos(H.dot(UnitNFromElAz(axis.el_rad, axis.az_rad)));
  const double alpha = 0.2;
  const PrecessionAxisSolution s = PrecessionAxis(H, axis, alpha, gamma1 - alpha - 1e-3);
  EXPECT_TRUE(s.radicand_clamped);
  EXPECT_LT(s.radicand, 0.0);
  EXPECT_TRUE(s.roots[0].axis_N.allFinite());
  EXPECT_TRUE(s.roots[1].axis_N.allFinite());
  EXPECT_LT((s.roots[0].axis_N - s.roots[1].axis_N).norm(), 1e-15);
  // Far outside the triangle inequality: no precession axis.
  EXPECT_THROW(PrecessionAxis(H, axis, alpha, gamma1 - alpha - 0.8), ComputationError);
  EXPECT_THROW(PrecessionAxis(H, axis, 0.0, 0.3), InputError);
  EXPECT_THROW(PrecessionAxis(H, axis, 0.2, -0.1), InputError);
  EXPECT_THROW(s.ForAxialSlope(0.0, 1.0), ComputationError);
}

// ---- Section 3.3 ----

TEST(LegacyGeneratedAxis, EqualsARodriguesRotationAboutThePrecessionAxis) {
  std::mt19937 rng(33);
  for (int trial = 0; trial < 200; ++trial) {
    LegacyConeModel m;
    m.precession_axis = {DegToRad(Uniform(rng, -89, 89)), Uniform(rng, 0, 2 * kPi)};
    m.alpha_rad = DegToRad(Uniform(rng, 1, 60));
    m.omega0_rad_s = Uniform(rng, -1.0, 1.0);
    m.chi_rad = Uniform(rng, -kPi, kPi);
    const Vector3d e_r = UnitNFromElAz(m.precession_axis.el_rad, m.precession_axis.az_rad);
    // Independent frame: e_theta = the elevation direction (+up side of e_r); the start vector
    // is alpha from e_r toward it, then a right-handed (physical) rotation by w0 t + chi.
    const Vector3d e_theta =
        UnitNFromElAz(m.precession_axis.el_rad + kPi / 2, m.precession_axis.az_rad);
    const PrecessionFrame f = MakePrecessionFrame(m.precession_axis);
    EXPECT_LT((f.e_theta_N - e_theta).norm(), 1e-12);
    EXPECT_LT((PhysicalCrossN(f.e_r_N, f.e_theta_N) - f.e_phi_N).norm(), 1e-12);
    const Vector3d start = std::cos(m.alpha_rad) * e_r + std::sin(m.alpha_rad) * e_theta;
    for (double t : {0.0, 1.3, 17.0, -4.2, 250.0}) {
      const Vector3d expect = RotateN(e_r, m.omega0_rad_s * t + m.chi_rad, start);
      const Vector3d got = GeneratedAxisN(m, t);
      EXPECT_LT((got - expect).norm(), 1e-12) << trial << " t " << t;
      EXPECT_NEAR(got.norm(), 1.0, 1e-12);
      const ElAz ea = GeneratedAxisElAz(m, t);
      const ElAz ref = ElAzFromN(expect);
      EXPECT_NEAR(ea.el_rad, ref.el_rad, 1e-9);
      EXPECT_NEAR(WrapPi(ea.az_rad - ref.az_rad), 0.0, 1e-9);
    }
  }
}

// Dense sampling: interior local extrema of f on [t0, t1], refined by a parabola through 3 points.
struct Sampled {
  double t, value;
  bool is_max;
};
template <typename F>
std::vector<Sampled> DenseExtrema(F f, double t0, double t1, int n) {
  const double h = (t1 - t0) / n;
  std::vector<double> v(n + 1);
  for (int i = 0; i <= n; ++i) v[i] = f(t0 + i * h);
  std::vector<Sampled> out;
  for (int i = 1; i < n; ++i) {
    const bool is_max = v[i] > v[i - 1] && v[i] >= v[i + 1];
    const bool is_min = v[i] < v[i - 1] && v[i] <= v[i + 1];
    if (!is_max && !is_min) continue;
    const double d2 = v[i - 1] - 2 * v[i] + v[i + 1];
    const double dx = 0.5 * (v[i - 1] - v[i + 1]) / d2;
    const double t = t0 + (i + dx) * h;
    out.push_back({t, f(t), is_max});
  }
  return out;
}

TEST(LegacyGeneratedAxis, ChiFromTheAxialMaximumUsesTheOrderOfEq3422) {
  std::mt19937 rng(34);
  int literal_fails = 0;
  for (int trial = 0; trial < 50; ++trial) {
    LegacyConeModel m;
    m.precession_axis = {DegToRad(Uniform(rng, -80, 80)), Uniform(rng, 0, 2 * kPi)};
    m.alpha_rad = DegToRad(Uniform(rng, 3, 40));
    m.omega0_rad_s = (trial % 2 ? 1.0 : -1.0) * Uniform(rng, 0.2, 1.0);
    m.chi_rad = Uniform(rng, -kPi, kPi);
    const Vector3d H = RandomUnit(rng);
    const Vector3d e_r = UnitNFromElAz(m.precession_axis.el_rad, m.precession_axis.az_rad);
    if (1.0 - std::pow(H.dot(e_r), 2) < 1e-2) continue;
    auto h_axial = [&](double t) { return SimulatedMagneticCosine(m, H, t); };
    const double period = 2 * kPi / std::abs(m.omega0_rad_s);
    std::vector<Sampled> ext = DenseExtrema(h_axial, 10.0, 10.0 + 1.5 * period, 30000);
    double t0 = std::numeric_limits<double>::quiet_NaN();
    for (const Sampled& e : ext) {
      if (e.is_max) {
        t0 = e.t;
        break;
      }
    }
    ASSERT_TRUE(std::isfinite(t0));
    const double chi = PhaseChiFromAxialMaximum(H, m.precession_axis, m.omega0_rad_s, t0);
    EXPECT_NEAR(WrapPi(chi - m.chi_rad), 0.0, 1e-6) << trial;
    // The literal 3.3 form atan(h_theta/h_phi) - w0 t0 misses the maximum in general.
    const PrecessionFrame f = MakePrecessionFrame(m.precession_axis);
    const double ht = H.dot(f.e_theta_N), hp = H.dot(f.e_phi_N);
    LegacyConeModel literal = m;
    literal.chi_rad = std::atan(ht / hp) - m.omega0_rad_s * t0;
    if (SimulatedMagneticCosine(literal, H, t0) < h_axial(t0) - 1e-4) ++literal_fails;
  }
  EXPECT_GT(literal_fails, 30);
  EXPECT_THROW(PhaseChiFromAxialMaximum(Vector3d(0, 0, 1), {kPi / 2, 0.0}, 1.0, 0.0),
               ComputationError);
}

// ---- Section 3.4 ----

TEST(LegacyCriticalValues, TimesAndValuesEqualDenseSampling) {
  std::mt19937 rng(342);
  for (int trial = 0; trial < 40; ++trial) {
    LegacyConeModel m;
    m.precession_axis = {DegToRad(Uniform(rng, -80, 80)), Uniform(rng, 0, 2 * kPi)};
    m.alpha_rad = DegToRad(Uniform(rng, 2, 50));
    m.omega0_rad_s = (trial % 2 ? 1.0 : -1.0) * Uniform(rng, 0.2, 2.0);
    m.chi_rad = Uniform(rng, -kPi, kPi);
    const Vector3d e_r = UnitNFromElAz(m.precession_axis.el_rad, m.precession_axis.az_rad);
    const Vector3d V = RandomUnit(rng);  // stands for H (3.4-1) or M (3.4-2)
    if (1.0 - std::pow(V.dot(e_r), 2) < 1e-2) continue;
    const bool use_moon = trial % 3 == 0;
    auto f = [&](double t) {
      return use_moon ? SimulatedLunarCosine(m, V, t) : SimulatedMagneticCosine(m, V, t);
    };
    const double t_begin = 50.0, t_end = 110.0;
    const int n = 200000;
    const double h = (t_end - t_begin) / n;
    const std::vector<Sampled> dense = DenseExtrema(f, t_begin, t_end, n);
    std::vector<CriticalValue> cv;
    for (const CriticalValue& c : CriticalValues(m, V, t_begin, t_end)) {
      if (c.t_s > t_begin + 2 * h && c.t_s < t_end - 2 * h) cv.push_back(c);
    }
    ASSERT_EQ(cv.size(), dense.size()) << trial;
    const double beta = std::acos(V.dot(e_r));
    for (std::size_t i = 0; i < cv.size(); ++i) {
      EXPECT_NEAR(cv[i].t_s, dense[i].t, 1e-6) << trial;
      EXPECT_EQ(cv[i].is_maximum, dense[i].is_max);
      EXPECT_NEAR(cv[i].value, dense[i].value, 1e-12);
      EXPECT_NEAR(cv[i].value, f(cv[i].t_s), 1e-12);
      EXPECT_NEAR(cv[i].value, cv[i].is_maximum ? std::cos(beta - m.alpha_rad)
                                                : std::cos(beta + m.alpha_rad), 1e-12);
      if (i > 0) {
        EXPECT_LT(cv[i - 1].t_s, cv[i].t_s);
      }
    }
  }
  LegacyConeModel still;
  still.alpha_rad = 0.1;
  EXPECT_THROW(CriticalValues(still, Vector3d(1, 0, 0), 0, 1), InputError);  // omega0 = 0
  still.omega0_rad_s = 1.0;
  still.precession_axis = {kPi / 2, 0.0};
  EXPECT_THROW(CriticalValues(still, Vector3d(0, 0, 1), 0, 1), ComputationError);
}

TEST(LegacyCriticalValues, ConeAndBetaFromAxialExtremesRoundTrip) {
  std::mt19937 rng(345);
  for (int trial = 0; trial < 500; ++trial) {
    const double alpha = Uniform(rng, 0.01, 1.0);
    const double beta = Uniform(rng, alpha, kPi - alpha);
    const AxialExtremes x = AxialExtremesFromCone(alpha, beta);
    const ConeFromExtremes c = ConeFromAxialExtremes(x.max, x.min);
    EXPECT_NEAR(c.alpha_rad, alpha, 1e-7);
    EXPECT_NEAR(c.beta_H_rad, beta, 1e-7);
    EXPECT_FALSE(c.clamped);
  }
  // Through a generated series: the sampled extremes of H_r'' give alpha and beta_H back.
  LegacyConeModel m{{DegToRad(70.0), DegToRad(250.0)}, DegToRad(12.0), 0.35, 0.4};
  const Vector3d H = UnitNFromElAz(DegToRad(60.0), DegToRad(11.6));
  double hi = -2, lo = 2;
  for (int i = 0; i <= 100000; ++i) {
    const double v = SimulatedMagneticCosine(m, H, i * 1e-3 * 20.0 / 100.0);
    hi = std::max(hi, v);
    lo = std::min(lo, v);
  }
  const ConeFromExtremes c = ConeFromAxialExtremes(hi, lo);
  const double beta =
      std::acos(H.dot(UnitNFromElAz(m.precession_axis.el_rad, m.precession_axis.az_rad)));
  EXPECT_NEAR(c.alpha_rad, m.alpha_rad, 1e-6);
  EXPECT_NEAR(c.beta_H_rad, beta, 1e-6);
  // alpha > beta_H: the roles swap (the axial channel cannot tell them apart), as documented.
  const AxialExtremes swapped = AxialExtremesFromCone(0.5, 0.2);
  const ConeFromExtremes cs = ConeFromAxialExtremes(swapped.max, swapped.min);
  EXPECT_NEAR(cs.alpha_rad, 0.2, 1e-12);
  EXPECT_NEAR(cs.beta_H_rad, 0.5, 1e-12);
  // Noise beyond +-1: clamped and flagged; beyond tolerance or max < min: InputError.
  const ConeFromExtremes n = ConeFromAxialExtremes(1.001, 0.2);
  EXPECT_TRUE(n.clamped);
  EXPECT_TRUE(std::isfinite(n.alpha_rad) && std::isfinite(n.beta_H_rad));
  EXPECT_THROW(ConeFromAxialExtremes(1.2, 0.2), InputError);
  EXPECT_THROW(ConeFromAxialExtremes(0.1, 0.2), InputError);
}

// ---- Section 1.4 ----

TEST(LegacyPhaseShift, ConstructedTablesGiveTheLagOrLead) {
  const double period = 0.175;  // [s] spin period
  std::vector<ExtremumRecord> measured, gen_lag, gen_lead, gen_same;
  for (int k = 0; k < 10; ++k) {
    const double t = 100.0 + k * period;
    measured.push_back({t, 30.0 + k, period});
    gen_lag.push_back({t + 0.02, 31.0 + k, period});   // predicted lags by 0.02 s
    gen_lead.push_back({t - 0.02, 29.0 + k, period});  // predicted leads: measured lags
    gen_same.push_back({t, 30.0 + k, period});
  }
  const double shift_deg = 0.02 / period * 360.0;  // 41.14 deg
  const std::vector<PhaseShiftRow> lag = PhaseShiftTable(measured, gen_lag);
  ASSERT_EQ(lag.size(), 10u);
  for (const PhaseShiftRow& row : lag) {
    EXPECT_NEAR(row.chi_deg, shift_deg, 1e-9);
    EXPECT_EQ(row.relation, PhaseRelation::kPredictedLagsOrCoincides);
    EXPECT_NEAR(row.lag_deg, shift_deg, 1e-9);
    EXPECT_NEAR(row.generated.t_s - row.measured.t_s, 0.02, 1e-12);
    EXPECT_NEAR(row.generated.value_deg - row.measured.value_deg, 1.0, 1e-12);
  }
  const std::vector<PhaseShiftRow> lead = PhaseShiftTable(measured, gen_lead);
  ASSERT_EQ(lead.size(), 9u);  // the last measured maximum has no generated one after it
  for (const PhaseShiftRow& row : lead) {
    EXPECT_NEAR(row.chi_deg, 360.0 - shift_deg, 1e-9);
    EXPECT_EQ(row.relation, PhaseRelation::kMeasuredLags);
    EXPECT_NEAR(row.lag_deg, shift_deg, 1e-9);
  }
  for (const PhaseShiftRow& row : PhaseShiftTable(measured, gen_same)) {
    EXPECT_EQ(row.chi_deg, 0.0);
    EXPECT_EQ(row.relation, PhaseRelation::kPredictedLagsOrCoincides);
  }
  // Exactly half a period: 180 deg, "lagging or coincident" side of the rule.
  EXPECT_EQ(PhaseRelationFromChi(180.0), PhaseRelation::kPredictedLagsOrCoincides);
  EXPECT_EQ(PhaseRelationFromChi(180.5), PhaseRelation::kMeasuredLags);
  EXPECT_NEAR(PhaseShiftDeg(10.05, 10.0, 0.2), 90.0, 1e-9);
  // A gap in the generated table: measured rows without a partner within Delta T are left out.
  std::vector<ExtremumRecord> sparse = {gen_lag[0], gen_lag[5]};
  const std::vector<PhaseShiftRow> rows = PhaseShiftTable(measured, sparse);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].measured.t_s, measured[0].t_s);
  EXPECT_EQ(rows[1].measured.t_s, measured[5].t_s);
  // Bad tables.
  std::vector<ExtremumRecord> unsorted = measured;
  std::swap(unsorted[2], unsorted[3]);
  EXPECT_THROW(PhaseShiftTable(unsorted, gen_lag), InputError);
  std::vector<ExtremumRecord> no_dt = measured;
  no_dt[4].delta_t_s = 0.0;
  EXPECT_THROW(PhaseShiftTable(no_dt, gen_lag), InputError);
  EXPECT_THROW(PhaseRelationFromChi(-1.0), InputError);
}

}  // namespace
}  // namespace spinaxis::legacy
