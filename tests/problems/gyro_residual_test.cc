// Tests of problems/gyro_residual.h: the templated gimbal model against models/gyro_platform.h,
// the spline basis, zero residuals at synthetic truth (NaN-prefilled outputs), the gimbal-angle
// meaning of the gyro residual, and Ceres gradient checks at random points.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include <ceres/gradient_checker.h>

#include "models/frames.h"
#include "models/gyro_platform.h"
#include "problems/gyro_residual.h"

namespace spinaxis {
namespace {

GyroReference TestReference() {
  GyroReference ref;
  ref.launch_el_rad = DegToRad(84.0);
  ref.launch_az_rad = DegToRad(12.0);
  ref.notch_angle_rad = DegToRad(170.0);
  ref.rail_angle_rad = DegToRad(10.0);
  ref.tdc_from_rail_rad = DegToRad(25.0);
  return ref;
}

Eigen::Vector3d LogRotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd a(R);
  return a.axis() * a.angle();
}

TEST(GimbalModel, MatchesAttitudeNedFromGyro) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    GyroReference ref = TestReference();
    ref.notch_angle_rad = kPi * (1.0 + 0.5 * u(rng));
    ref.tdc_from_rail_rad = kPi * u(rng);
    const GimbalModel m = GimbalModel::FromReference(ref);
    const GyroAngles g{3.0 * u(rng), 0.8 * u(rng), 0.8 * u(rng)};
    const Eigen::Matrix3d expected = AttitudeNedFromGyro(ref, g);
    const Eigen::Matrix3d got = m.RotationNedFromGimbal<double>(g.roll_rad, g.pitch_rad, g.yaw_rad);
    EXPECT_LT((got - expected).cwiseAbs().maxCoeff(), 1e-12) << "trial " << trial;
    EXPECT_NEAR(m.R_NED_P.determinant(), 1.0, 1e-12);
  }
}

TEST(CubicSpline, PartitionOfUnityAndLayout) {
  for (double u : {0.0, 0.3, 0.77, 1.0}) {
    const std::array<double, 4> w = CubicBSplineWeights(u);
    EXPECT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0, 1e-15);
  }
  const UniformCubicSpline3 s = UniformCubicSpline3::Covering(100.0, 160.0, 2.0);
  EXPECT_EQ(s.num_control, 33);
  std::array<double, 4> w;
  EXPECT_EQ(s.Locate(100.0, &w), 0);
  EXPECT_EQ(s.Locate(160.0, &w), 29);  // the last segment, u = 1
  EXPECT_NEAR(w[3], 1.0 / 6.0, 1e-12);
  EXPECT_THROW(UniformCubicSpline3::Covering(1.0, 1.0, 2.0), InputError);
}

// A constant spline c (all control points equal) and the drift d: the residual vanishes when
// Exp(c) R(g) = R(g - d(t)).
TEST(GyroAngleResidual, ZeroAtTruthAndGimbalMeaning) {
  const GyroReference ref = TestReference();
  const GimbalModel m = GimbalModel::FromReference(ref);
  const double t = 150.0, t_ref = 0.0;
  const Eigen::Vector3d g(1.3, DegToRad(5.0), DegToRad(-3.0));
  std::array<double, 6> drift = {DegToRad(0.2), DegToRad(-0.1), DegToRad(0.3),
                                 DegToRad(0.004), DegToRad(-0.002), DegToRad(0.003)};
  const double tau = t - t_ref;
  const Eigen::Vector3d g_true(g(0) - drift[0] - drift[3] * tau, g(1) - drift[1] - drift[4] * tau,
                               g(2) - drift[2] - drift[5] * tau);
  const Eigen::Matrix3d R_true = m.RotationNedFromGimbal<double>(g_true(0), g_true(1), g_true(2));
  const Eigen::Matrix3d R_gyro = m.RotationNedFromGimbal<double>(g(0), g(1), g(2));
  const Eigen::Vector3d c = LogRotation(R_true * R_gyro.transpose());
  std::array<double, 3> knot = {c(0), c(1), c(2)};
  const std::array<double, 4> w = CubicBSplineWeights(0.4);
  const GyroAngleResidual f(m, t, g, w, t_ref);
  double e[3] = {NAN, NAN, NAN};
  ASSERT_TRUE(f(knot.data(), knot.data(), knot.data(), knot.data(), drift.data(), e));
  for (double v : e) EXPECT_NEAR(v, 0.0, 1e-10);

  // A pitch drift error of 0.01 deg shows as 0.01 deg in the pitch row (G maps body rotations to
  // gimbal angles); the other rows see only the cross-talk of G taken at g instead of g - d (d of
  // about 1 deg: 1-2% of the error).
  std::array<double, 6> d2 = drift;
  const double delta = DegToRad(0.01);
  d2[1] += delta;
  ASSERT_TRUE(f(knot.data(), knot.data(), knot.data(), knot.data(), d2.data(), e));
  EXPECT_NEAR(e[1], delta, 1e-3 * delta);
  EXPECT_NEAR(e[0], 0.0, 3e-2 * delta);
  EXPECT_NEAR(e[2], 0.0, 3e-2 * delta);
}

TEST(GyroAngleResidual, GimbalLockRejected) {
  const GimbalModel m = GimbalModel::FromReference(TestReference());
  EXPECT_THROW(GyroAngleResidual(m, 1.0, Eigen::Vector3d(0.0, 0.1, kPi / 2), CubicBSplineWeights(0.0), 0.0),
               ComputationError);
}

TEST(GyroMagnetometerResidual, ZeroAtTruthFieldOutput) {
  const GimbalModel m = GimbalModel::FromReference(TestReference());
  const Eigen::Matrix3d R_gyro = m.RotationNedFromGimbal<double>(0.7, 0.05, -0.04);
  const Eigen::Vector3d c(0.01, -0.02, 0.015);
  const Eigen::Matrix3d R_true = Eigen::AngleAxisd(c.norm(), c.normalized()).toRotationMatrix() * R_gyro;
  MagnetometerChainConstants k;
  k.axes_B = Eigen::Matrix3d::Identity();
  k.bias_t_ref_s = 100.0;
  k.sigma = Eigen::Vector3d::Constant(1.0);
  MagnetometerResidualSample s;
  s.t_s = 110.0;
  s.field_NED_mG = Eigen::Vector3d(240.0, 50.0, 440.0);
  std::array<double, 9> bias = {3.0, -2.0, 1.0, 0.01, 0.0, -0.02, 0.0, 0.0, 0.0};
  std::array<double, 9> induced{};
  induced[0] = 0.01;
  const Eigen::Vector3d b = R_true.transpose() * s.field_NED_mG;
  Eigen::Matrix3d gain = Eigen::Matrix3d::Identity();
  gain(0, 0) += 0.01;
  s.measured = gain * b + Eigen::Vector3d(3.0, -2.0, 1.0) + Eigen::Vector3d(0.01, 0.0, -0.02) * 10.0;
  std::array<double, 3> knot = {c(0), c(1), c(2)};
  const GyroMagnetometerResidual<MagnetometerOutput::kFieldMg> f(s, R_gyro, CubicBSplineWeights(0.6), k);
  double e[3] = {NAN, NAN, NAN};
  ASSERT_TRUE(f(knot.data(), knot.data(), knot.data(), knot.data(), bias.data(), induced.data(), e));
  for (double v : e) EXPECT_NEAR(v, 0.0, 1e-9);
  // The wrong correction (zero) leaves an error of about |c| |b| = 0.027 * 500 mG.
  std::array<double, 3> zero{};
  ASSERT_TRUE(f(zero.data(), zero.data(), zero.data(), zero.data(), bias.data(), induced.data(), e));
  EXPECT_GT(std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), 5.0);
}

TEST(GyroResiduals, GradientCheck) {
  const GimbalModel m = GimbalModel::FromReference(TestReference());
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Vector3d g(3.0 * u(rng), 0.2 * u(rng), 0.2 * u(rng));
    std::unique_ptr<ceres::CostFunction> cost(GyroAngleResidual::Create(
        DiagonalNoise<3>::FromSigma(DegToRad(0.05)), m, 120.0, g, CubicBSplineWeights(0.5 + 0.4 * u(rng)), 0.0));
    std::array<std::array<double, 3>, 4> k;
    for (auto& c : k)
      for (double& v : c) v = 0.02 * u(rng);
    std::array<double, 6> drift;
    for (int i = 0; i < 3; ++i) drift[i] = 0.005 * u(rng);
    for (int i = 3; i < 6; ++i) drift[i] = 1e-4 * u(rng);
    std::vector<const double*> params = {k[0].data(), k[1].data(), k[2].data(), k[3].data(), drift.data()};
    ceres::NumericDiffOptions nd;
    // Ridders' default first step (1e-2, absolute for small parameters) turns a drift rate into
    // 1.2 rad over the 120 s lever arm; start at 1e-5 (as magnetometer_residual_test does).
    nd.ridders_relative_initial_step_size = 1e-5;
    const std::vector<const ceres::Manifold*> manifolds(5, nullptr);
    ceres::GradientChecker checker(cost.get(), &manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(params.data(), 1e-5, &results)) << results.error_log;

    MagnetometerChainConstants kc;
    kc.curves = std::make_shared<std::array<VendorCurve, 3>>(
        std::array<VendorCurve, 3>{VendorCurve::Figure19(), VendorCurve::Figure19(), VendorCurve::Figure19()});
    kc.sigma = Eigen::Vector3d::Constant(0.002);
    kc.bias_t_ref_s = 128.0;  // tau = 2 s: keep c2's step inside one row of the vendor table
    MagnetometerResidualSample s;
    s.t_s = 130.0;
    s.field_NED_mG = Eigen::Vector3d(240.0, 50.0, 440.0);
    s.measured = Eigen::Vector3d(2.5, 2.3, 2.1);
    std::unique_ptr<ceres::CostFunction> mc(GyroMagnetometerResidual<>::Create(
        DiagonalNoise<3>::FromSigma(0.002), s, m.RotationNedFromGimbal<double>(g(0), g(1), g(2)),
        CubicBSplineWeights(0.3), kc));
    std::array<double, 9> bias{}, induced{};
    for (double& v : induced) v = 0.01 * u(rng);
    bias[0] = 5.0 * u(rng);
    std::vector<const double*> mp = {k[0].data(), k[1].data(), k[2].data(), k[3].data(), bias.data(), induced.data()};
    const std::vector<const ceres::Manifold*> mmanifolds(6, nullptr);
    ceres::GradientChecker mchecker(mc.get(), &mmanifolds, nd);
    EXPECT_TRUE(mchecker.Probe(mp.data(), 1e-5, &results)) << results.error_log;
  }
}

}  // namespace
}  // namespace spinaxis
