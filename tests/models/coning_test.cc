// \brief Tests of the closed-form coning kinematics in models/coning.h (double and ceres::Jet).
#include "models/coning.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace spinaxis {
namespace {

constexpr double kSpinRate = 2057.0 * kDegToRad;  // A09.209-1 axial rate [rad/s]
constexpr double kPrecessionPeriod = 20.0;        // [s]
constexpr double kAlpha = 10.0 * kDegToRad;       // half-cone [rad]

// Axisymmetric inertias giving the A09.209-1-like rates above: I_t = I_a omega_x / (w_p cos a).
AxisymmetricInertia A09Inertia() {
  const double wp = 2.0 * kPi / kPrecessionPeriod;
  return {0.5, 0.5 * kSpinRate / (wp * std::cos(kAlpha))};
}

ConingParams<double> A09Params() {
  const AxisymmetricInertia inertia = A09Inertia();
  const Eigen::Vector3d L = NedFromNeu<double>(UnitNFromElAz(DegToRad(78.0), DegToRad(252.0)));
  const double H = 2.0 * kPi / kPrecessionPeriod * inertia.transverse_kgm2;
  return ConingFromMomentum<double>(inertia, L, H, kAlpha, 0.7, -1.9, 100.0);
}

double RotationAngle(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle(); }

Eigen::Vector3d LogSO3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

TEST(Coning, RotationIsProperAndAxisMatchesEq331) {
  const ConingParams<double> p = A09Params();
  const Eigen::Vector3d L = p.L_NED.normalized();
  for (double t : {100.0, 101.234, 137.5, 260.0}) {
    const Eigen::Matrix3d R = RotationNedFromBody(p, t);
    EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    const Eigen::Vector3d axis = AxisNed(p, t);
    EXPECT_NEAR((axis - R.col(0)).norm(), 0.0, 1e-14);
    EXPECT_NEAR(std::acos(axis.dot(L)), kAlpha, 1e-12);
  }
  // phi = 0 at t_ref puts the axis on the "up" side of L in the vertical plane through L.
  ConingParams<double> p0 = p;
  p0.precession_phase_rad = 0.0;
  const Eigen::Vector3d axis = AxisNed(p0, p0.t_ref_s);
  const Eigen::Vector3d up_NED(0, 0, -1);
  EXPECT_GT(axis.dot(up_NED), L.dot(up_NED));
  EXPECT_NEAR(axis.dot(L.cross(up_NED)), 0.0, 1e-14);
  // The precession is right-handed about L at w_p: a quarter period later the axis has moved
  // toward q = L x p.
  const Eigen::Matrix3d C = ConingReferenceFrame<double>(p.L_NED);
  const double quarter = 0.25 * 2.0 * kPi / p.precession_rate_rad_s;
  const Eigen::Vector3d later = AxisNed(p0, p0.t_ref_s + quarter);
  EXPECT_NEAR(later.dot(C.col(2)), std::sin(kAlpha), 1e-12);
}

TEST(Coning, AnalyticBodyRateEqualsFiniteDifferenceOfAttitude) {
  const ConingParams<double> p = A09Params();
  const double h = 1e-5;
  for (double t : {100.0, 100.05, 103.3, 117.77, 180.0}) {
    const Eigen::Matrix3d Rm = RotationNedFromBody(p, t - 0.5 * h);
    const Eigen::Matrix3d Rp = RotationNedFromBody(p, t + 0.5 * h);
    const Eigen::Vector3d fd_B = LogSO3(Rm.transpose() * Rp) / h;
    const Eigen::Vector3d omega_B = BodyAngularVelocity_B(p, t);
    EXPECT_NEAR((fd_B - omega_B).norm(), 0.0, 1e-6) << "t = " << t;
    EXPECT_NEAR(omega_B(0), kSpinRate, 1e-9);  // the axial rate is the built-in 2057 deg/s
  }
}

TEST(Coning, ClosedFormIsTorqueFreeForItsInertia) {
  // H_NED = R I omega is constant and the body rate obeys Euler's torque-free equations, for
  // the inertias that ConingFromMomentum used (independent check of w_p and w_r).
  const AxisymmetricInertia inertia = A09Inertia();
  const Eigen::Matrix3d I = inertia.Tensor_B();
  const ConingParams<double> p = A09Params();
  const Eigen::Vector3d H0 = RotationNedFromBody(p, 100.0) * I * BodyAngularVelocity_B(p, 100.0);
  const double H = AngularMomentumMagnitude(inertia, p);
  EXPECT_NEAR((H0 - H * p.L_NED.normalized()).norm() / H, 0.0, 1e-13);
  using Jet1 = ceres::Jet<double, 1>;
  const ConingParams<Jet1> pj = p.Cast<Jet1>();
  for (double t : {100.3, 111.0, 142.9}) {
    const Eigen::Vector3d w = BodyAngularVelocity_B(p, t);
    EXPECT_NEAR((RotationNedFromBody(p, t) * I * w - H0).norm() / H, 0.0, 1e-13);
    // d omega / dt by autodiff in t, then Euler: I w' + w x I w = 0.
    const Eigen::Matrix<Jet1, 3, 1> wj = BodyAngularVelocity_B(pj, Jet1(t, 0));
    const Eigen::Vector3d wdot(wj(0).v[0], wj(1).v[0], wj(2).v[0]);
    const Eigen::Vector3d euler = I * wdot + w.cross(I * w);
    EXPECT_NEAR(euler.norm() / (I * wdot).norm(), 0.0, 1e-12) << "t = " << t;
    EXPECT_GT((I * wdot).norm(), 10.0);  // the check is not trivially 0 = 0
  }
  EXPECT_NEAR(ImpliedInertiaRatio(p), inertia.transverse_kgm2 / inertia.axial_kgm2, 1e-9);
}

TEST(Coning, StateToClosedFormRoundTrip) {
  const AxisymmetricInertia inertia = A09Inertia();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Matrix3d R0 =
        RotationNedFromAxisRoll(1.5 * u(rng), kPi * (1 + u(rng)), kPi * (1 + u(rng)));
    const Eigen::Vector3d w0(kSpinRate * (1 + 0.5 * u(rng)), 0.3 * u(rng), 0.3 * u(rng));
    const double t0 = 50.0 + 10 * u(rng);
    const ConingParams<double> p = ConingFromState(inertia, R0, w0, t0);
    EXPECT_NEAR(RotationAngle(RotationNedFromBody(p, t0).transpose() * R0), 0.0, 1e-12);
    EXPECT_NEAR((BodyAngularVelocity_B(p, t0) - w0).norm(), 0.0, 1e-12 * w0.norm());
    EXPECT_NEAR(p.L_NED.norm(), 1.0, 1e-15);
    EXPECT_GE(p.half_cone_rad, 0.0);
    EXPECT_LE(p.half_cone_rad, kPi);
    // Physical -> closed form -> physical.
    const double H = AngularMomentumMagnitude(inertia, p);
    const ConingParams<double> q = ConingFromMomentum(
        inertia, p.L_NED, H, p.half_cone_rad, p.precession_phase_rad, p.spin_phase_rad, p.t_ref_s);
    EXPECT_NEAR(q.precession_rate_rad_s, p.precession_rate_rad_s, 1e-12);
    EXPECT_NEAR(q.relative_spin_rate_rad_s, p.relative_spin_rate_rad_s, 1e-10);
  }
}

TEST(Coning, StateWithZeroHalfConeAndNegativeSpin) {
  const AxisymmetricInertia inertia = A09Inertia();
  const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(DegToRad(80), DegToRad(250), 0.4);
  for (double sign : {1.0, -1.0}) {
    const Eigen::Vector3d w0(sign * kSpinRate, 0.0, 0.0);
    const ConingParams<double> p = ConingFromState(inertia, R0, w0, 3.0);
    EXPECT_NEAR(p.half_cone_rad, sign > 0 ? 0.0 : kPi, 1e-14);
    EXPECT_EQ(p.precession_phase_rad, 0.0);
    EXPECT_NEAR(RotationAngle(RotationNedFromBody(p, 3.0).transpose() * R0), 0.0, 1e-12);
    EXPECT_NEAR((BodyAngularVelocity_B(p, 7.0) - w0).norm(), 0.0, 1e-12);
    // Pure spin: the axis stays put.
    EXPECT_NEAR((AxisNed(p, 9.0) - R0.col(0)).norm(), 0.0, 1e-12);
  }
}

TEST(Coning, BadInputsThrow) {
  const AxisymmetricInertia inertia = A09Inertia();
  EXPECT_THROW(ConingFromState(inertia, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 0.0),
               InputError);
  EXPECT_THROW((AxisymmetricInertia{-1.0, 2.0}.Check()), InputError);
  EXPECT_THROW((AxisymmetricInertia{5.0, 2.0}.Check()), InputError);  // I_a > 2 I_t
  ConingParams<double> p = A09Params();
  p.precession_rate_rad_s = 0.0;
  EXPECT_THROW(ImpliedInertiaRatio(p), ComputationError);
}

// ---- ceres::Jet ----

constexpr int kN = 8;  // L(3), alpha, w_p, w_r, phi0, psi0
using Jet8 = ceres::Jet<double, kN>;

ConingParams<Jet8> ToJet(const ConingParams<double>& p) {
  ConingParams<Jet8> j = p.Cast<Jet8>();
  for (int i = 0; i < 3; ++i) j.L_NED(i).v[i] = 1.0;
  j.half_cone_rad.v[3] = 1.0;
  j.precession_rate_rad_s.v[4] = 1.0;
  j.relative_spin_rate_rad_s.v[5] = 1.0;
  j.precession_phase_rad.v[6] = 1.0;
  j.spin_phase_rad.v[7] = 1.0;
  return j;
}

ConingParams<double> Perturbed(ConingParams<double> p, int k, double d) {
  if (k < 3) p.L_NED(k) += d;
  if (k == 3) p.half_cone_rad += d;
  if (k == 4) p.precession_rate_rad_s += d;
  if (k == 5) p.relative_spin_rate_rad_s += d;
  if (k == 6) p.precession_phase_rad += d;
  if (k == 7) p.spin_phase_rad += d;
  return p;
}

// All outputs stacked: R (9), axis (3), omega (3).
template <typename T>
Eigen::Matrix<T, 15, 1> Outputs(const ConingParams<T>& p, double t) {
  Eigen::Matrix<T, 15, 1> out;
  const Eigen::Matrix<T, 3, 3> R = RotationNedFromBody(p, t);
  for (int i = 0; i < 9; ++i) out(i) = R(i % 3, i / 3);
  out.template segment<3>(9) = AxisNed(p, t);
  out.template segment<3>(12) = BodyAngularVelocity_B(p, t);
  return out;
}

void ExpectAllFinite(const Eigen::Matrix<Jet8, 15, 1>& out) {
  for (int i = 0; i < 15; ++i) {
    ASSERT_TRUE(std::isfinite(out(i).a)) << "value " << i;
    ASSERT_TRUE(out(i).v.allFinite()) << "derivative of output " << i;
  }
}

void ExpectJetMatchesFiniteDifference(const ConingParams<double>& p, double t, double tol) {
  const Eigen::Matrix<Jet8, 15, 1> jet = Outputs(ToJet(p), t);
  ExpectAllFinite(jet);
  const Eigen::Matrix<double, 15, 1> value = Outputs(p, t);
  const double d = 1e-6;
  for (int k = 0; k < kN; ++k) {
    const Eigen::Matrix<double, 15, 1> fd =
        (Outputs(Perturbed(p, k, d), t) - Outputs(Perturbed(p, k, -d), t)) / (2 * d);
    for (int i = 0; i < 15; ++i) {
      EXPECT_NEAR(jet(i).a, value(i), 1e-15);
      EXPECT_NEAR(jet(i).v[k], fd(i), tol * std::max(1.0, std::abs(fd(i))))
          << "output " << i << " parameter " << k << " t " << t;
    }
  }
}

TEST(ConingJet, DerivativesMatchFiniteDifferences) {
  ConingParams<double> p = A09Params();
  p.t_ref_s = 0.0;
  p.relative_spin_rate_rad_s = 3.0;  // keep (t - t_ref) * w_r moderate for clean differences
  for (double t : {0.0, 0.37, 2.5}) ExpectJetMatchesFiniteDifference(p, t, 1e-6);
}

TEST(ConingJet, FiniteAndCorrectAtZeroHalfCone) {
  ConingParams<double> p = A09Params();
  p.t_ref_s = 0.0;
  p.relative_spin_rate_rad_s = 3.0;
  p.half_cone_rad = 0.0;
  ExpectJetMatchesFiniteDifference(p, 1.3, 1e-6);
}

TEST(ConingJet, FiniteNearTheVerticalSwitch) {
  ConingParams<double> p = A09Params();
  p.t_ref_s = 0.0;
  // Exactly vertical (down and up), just inside and just outside the 1e-9 rad switch.
  for (const Eigen::Vector3d& L :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(5e-10, 0, -1),
        Eigen::Vector3d(0, 2e-9, -1), Eigen::Vector3d(1e-6, -1e-6, 1)}) {
    p.L_NED = L;
    const Eigen::Matrix<Jet8, 15, 1> jet = Outputs(ToJet(p), 0.8);
    ExpectAllFinite(jet);
    const Eigen::Matrix3d R = RotationNedFromBody(p, 0.8);
    EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(std::acos(std::clamp(R.col(0).dot(L.normalized()), -1.0, 1.0)), p.half_cone_rad,
                1e-9);
  }
  // Vertical L: p falls back to the part of north perpendicular to L, as frames.h's roll
  // reference does.
  const Eigen::Matrix3d C = ConingReferenceFrame<double>(Eigen::Vector3d(0, 0, -1));
  EXPECT_NEAR((C.col(1) - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-15);
}

TEST(ConingJet, TimeJetGivesTheAngularVelocity) {
  // With t a Jet (e.g. a clock offset being estimated), dR/dt = R [omega_B]x.
  using Jet1 = ceres::Jet<double, 1>;
  const ConingParams<double> p = A09Params();
  const ConingParams<Jet1> pj = p.Cast<Jet1>();
  const double t = 104.2;
  const Eigen::Matrix<Jet1, 3, 3> R = RotationNedFromBody(pj, Jet1(t, 0));
  Eigen::Matrix3d dR;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) dR(i, j) = R(i, j).v[0];
  const Eigen::Vector3d w = BodyAngularVelocity_B(p, t);
  Eigen::Matrix3d W;
  W << 0, -w(2), w(1), w(2), 0, -w(0), -w(1), w(0), 0;
  EXPECT_NEAR((dR - RotationNedFromBody(p, t) * W).norm(), 0.0, 1e-10);
}

}  // namespace
}  // namespace spinaxis
