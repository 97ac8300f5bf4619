// \brief Tests of the lunar residuals (problems/lunar_residuals.h): the readout residual is zero at the
// readout times FindReadouts finds on a closed-form coning truth and has the predicted sign and scale
// for a time shift; the clock convention; the angle residual; NaN prefill; gradient checks; double == Jet.
#include "problems/lunar_residuals.h"

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/sphere_manifold.h>
#include <gtest/gtest.h>

#include "models/coning.h"
#include "models/lunar_sensor.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Truth {
  double t_ref_s = 50.0;
  std::array<double, 3> L_NED;
  std::array<double, 5> motion{15.0 * kDegToRad, 0.3, 35.6, -0.7, 2.1};
  std::array<double, 1> clock{0.003};  // lunar clock minus magnetometer clock [s]
  Eigen::Vector3d moon_N = UnitNFromElAz(25.0 * kDegToRad, 130.0 * kDegToRad);
  Truth() {
    const Eigen::Vector3d L = NedFromNeu<double>(UnitNFromElAz(60.0 * kDegToRad, 200.0 * kDegToRad));
    L_NED = {L(0), L(1), L(2)};
  }
  ConingParams<double> Coning() const { return ConingFromBlocks(L_NED.data(), motion.data(), t_ref_s); }
  Eigen::Vector3d MoonNed() const { return NedFromNeu<double>(moon_N); }
  double SpinRate() const { return motion[2] + motion[1] * std::cos(motion[0]); }
  std::vector<LunarReadout> Readouts(const LunarSensor& sensor, double t0, double t1) const {
    LunarEventOptions options;
    options.spin_period_s = 2.0 * kPi / SpinRate();
    return sensor.FindReadouts([this](double t) { return RotationNedFromBody(Coning(), t); },
                               [this](double) { return moon_N; }, t0, t1, options);
  }
};

// Evaluate a 1-residual, 4-block cost with NaN-prefilled buffers.
double Evaluate(const ceres::CostFunction& cost, std::array<double, 3>& L, std::array<double, 5>& motion,
                std::array<double, 1>& clock, std::array<double, 1>& mu, std::vector<std::vector<double>>* jac_out = nullptr) {
  double r = kNaN;
  std::vector<std::vector<double>> J = {std::vector<double>(3, kNaN), std::vector<double>(5, kNaN),
                                        std::vector<double>(1, kNaN), std::vector<double>(1, kNaN)};
  double* jac[4] = {J[0].data(), J[1].data(), J[2].data(), J[3].data()};
  double* params[4] = {L.data(), motion.data(), clock.data(), mu.data()};
  EXPECT_TRUE(cost.Evaluate(params, &r, jac));
  for (const auto& block : J)
    for (double v : block) EXPECT_TRUE(std::isfinite(v));
  if (jac_out) *jac_out = J;
  return r;
}

struct Mounting {
  double lambda_deg, mu_deg;
};
class LunarReadoutTest : public ::testing::TestWithParam<Mounting> {};

TEST_P(LunarReadoutTest, ZeroAtFoundReadoutsAndScaledByTheSpinElsewhere) {
  const Truth truth;
  LunarSensorParams sp;
  sp.lambda_rad = GetParam().lambda_deg * kDegToRad;
  sp.mu_rad = GetParam().mu_deg * kDegToRad;
  const LunarSensor sensor(sp);
  const auto readouts = truth.Readouts(sensor, 48.0, 50.5);
  ASSERT_GE(readouts.size(), 12u);
  const double sigma_g = LunarReadoutResidual::SigmaG(truth.SpinRate(), 1e-3, 1e-3);
  std::array<double, 3> L = truth.L_NED;
  std::array<double, 5> motion = truth.motion;
  std::array<double, 1> clock = truth.clock, mu{sp.mu_rad};
  for (const LunarReadout& ro : readouts) {
    const double stamp = ro.t_s + truth.clock[0];  // the lunar clock runs clock ahead
    std::unique_ptr<ceres::CostFunction> at(LunarReadoutResidual::Create(
        DiagonalNoise<1>::FromSigma(sigma_g), stamp, truth.MoonNed(), sp.lambda_rad, truth.t_ref_s));
    EXPECT_NEAR(Evaluate(*at, L, motion, clock, mu), 0.0, 1e-9 / sigma_g) << ro.t_s;

    // A small shift dt of the stamp: g ~ slope * dt with slope = dg/dt = -(omega_B x m_B) . n_B.
    const double dt = 2e-5;
    const Eigen::Matrix3d R = RotationNedFromBody(truth.Coning(), ro.t_s);
    const Eigen::Vector3d m_B = R.transpose() * truth.MoonNed();
    const Eigen::Vector3d omega_B = BodyAngularVelocity_B(truth.Coning(), ro.t_s);
    const Eigen::Vector3d n_B(0.0, -std::sin(sp.mu_rad), std::cos(sp.mu_rad));
    const double slope = -(omega_B.cross(m_B)).dot(n_B);
    std::unique_ptr<ceres::CostFunction> shifted(LunarReadoutResidual::Create(
        DiagonalNoise<1>::FromSigma(sigma_g), stamp + dt, truth.MoonNed(), sp.lambda_rad, truth.t_ref_s));
    std::vector<std::vector<double>> J;
    const double r = Evaluate(*shifted, L, motion, clock, mu, &J);
    EXPECT_NEAR(r, slope * dt / sigma_g, 1e-3 * std::abs(slope * dt / sigma_g));
    // The brief's scale: |g| ~ dt * spin rate * (Moon's in-plane cosine), negative for a late stamp.
    const double cos_out_of_axis = std::hypot(m_B(1), m_B(2));
    EXPECT_LT(r, 0.0);
    EXPECT_NEAR(r, -dt * truth.SpinRate() * cos_out_of_axis / sigma_g, 0.05 * std::abs(r));
    // d r / d clock = -slope / sigma_g (a later true time is an earlier stamp).
    EXPECT_NEAR(J[2][0], -slope / sigma_g, 1e-3 * std::abs(slope / sigma_g));

    // A quarter spin away the Moon is far out of the plane.
    std::unique_ptr<ceres::CostFunction> quarter(LunarReadoutResidual::CreateUnweighted(
        stamp + 0.25 * 2.0 * kPi / truth.SpinRate(), truth.MoonNed(), sp.lambda_rad, truth.t_ref_s));
    EXPECT_GT(std::abs(Evaluate(*quarter, L, motion, clock, mu)), 0.8 * cos_out_of_axis);
  }
  // With the clock parameter wrong by 1 ms every readout is off by about spin * 1 ms.
  clock[0] += 1e-3;
  std::unique_ptr<ceres::CostFunction> first(LunarReadoutResidual::CreateUnweighted(
      readouts[0].t_s + truth.clock[0], truth.MoonNed(), sp.lambda_rad, truth.t_ref_s));
  EXPECT_GT(std::abs(Evaluate(*first, L, motion, clock, mu)), 0.5 * truth.SpinRate() * 1e-3 * std::cos(70.0 * kDegToRad));
}

TEST_P(LunarReadoutTest, AngleResidualZeroAtTruthAndShiftedByMeasurement) {
  const Truth truth;
  LunarSensorParams sp;
  sp.lambda_rad = GetParam().lambda_deg * kDegToRad;
  sp.mu_rad = GetParam().mu_deg * kDegToRad;
  const LunarSensor sensor(sp);
  const auto readouts = truth.Readouts(sensor, 49.0, 50.0);
  ASSERT_GE(readouts.size(), 4u);
  std::array<double, 3> L = truth.L_NED;
  std::array<double, 5> motion = truth.motion;
  std::array<double, 1> clock = truth.clock, mu{sp.mu_rad};
  const double sigma = 2.3 * kDegToRad;
  for (const LunarReadout& ro : readouts) {
    const double stamp = ro.t_s + truth.clock[0];
    for (double offset : {0.0, 0.01, 2.0 * kPi, -2.0 * kPi + 0.02}) {
      std::unique_ptr<ceres::CostFunction> cost(LunarAngleResidual::Create(
          DiagonalNoise<1>::FromSigma(sigma), stamp, ro.angle_rad + offset, truth.MoonNed(), sp.lambda_rad,
          truth.t_ref_s));
      const double expected = -std::remainder(offset, 2.0 * kPi) / sigma;
      EXPECT_NEAR(Evaluate(*cost, L, motion, clock, mu), expected, 1e-9) << "offset " << offset;
    }
  }
  // Independent value: for lambda = 90 deg the angle is the Moon's elevation above the body y-z plane.
  if (GetParam().lambda_deg == 90.0) {
    const Eigen::Vector3d m_B = RotationNedFromBody(truth.Coning(), readouts[0].t_s).transpose() * truth.MoonNed();
    std::unique_ptr<ceres::CostFunction> cost(LunarAngleResidual::CreateUnweighted(
        readouts[0].t_s + truth.clock[0], 0.0, truth.MoonNed(), sp.lambda_rad, truth.t_ref_s));
    EXPECT_NEAR(Evaluate(*cost, L, motion, clock, mu), std::atan2(m_B(0), std::hypot(m_B(1), m_B(2))), 1e-9);
  }
}

TEST_P(LunarReadoutTest, GradientCheckerAtSeededRandomPoints) {
  const Truth truth;
  const double lambda = GetParam().lambda_deg * kDegToRad;
  std::mt19937_64 rng(424242);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(48.0, 52.0);
  ceres::SphereManifold<3> sphere;
  const std::vector<const ceres::Manifold*> manifolds{&sphere, nullptr, nullptr, nullptr};
  ceres::NumericDiffOptions options;
  // The checker uses Ridders' method; its default first step (1% of a parameter, at least 0.01)
  // turns the spin by ~0.4 rad through the rate (2 s lever arm) or the clock and aliases.
  options.ridders_relative_initial_step_size = 1e-5;
  for (int trial = 0; trial < 6; ++trial) {
    Eigen::Vector3d L(truth.L_NED[0] + 0.1 * n(rng), truth.L_NED[1] + 0.1 * n(rng), truth.L_NED[2] + 0.1 * n(rng));
    L.normalize();
    std::array<double, 3> Lb{L(0), L(1), L(2)};
    std::array<double, 5> motion = truth.motion;
    motion[0] += 0.05 * n(rng);
    motion[1] *= 1.0 + 0.05 * n(rng);
    motion[2] *= 1.0 + 0.01 * n(rng);
    motion[3] += n(rng);
    motion[4] += n(rng);
    std::array<double, 1> clock{0.003 + 0.002 * n(rng)}, mu{GetParam().mu_deg * kDegToRad + 0.1 * n(rng)};
    const double stamp = u(rng);
    std::unique_ptr<ceres::CostFunction> readout(LunarReadoutResidual::Create(
        DiagonalNoise<1>::FromSigma(0.04), stamp, truth.MoonNed(), lambda, truth.t_ref_s));
    std::unique_ptr<ceres::CostFunction> angle(LunarAngleResidual::Create(
        DiagonalNoise<1>::FromSigma(0.04), stamp, 0.3, truth.MoonNed(), lambda, truth.t_ref_s));
    const double* params[4] = {Lb.data(), motion.data(), clock.data(), mu.data()};
    for (const ceres::CostFunction* cost : {readout.get(), angle.get()}) {
      const ceres::GradientChecker checker(cost, &manifolds, options);
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << results.error_log;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Mountings, LunarReadoutTest,
                         ::testing::Values(Mounting{90.0, 0.0}, Mounting{80.0, 25.0}, Mounting{105.0, -40.0}));

TEST(LunarResiduals, DoubleEqualsJetValue) {
  const Truth truth;
  std::array<double, 3> L = truth.L_NED;
  std::array<double, 5> motion = truth.motion;
  std::array<double, 1> clock{0.004}, mu{0.2};
  const LunarReadoutResidual readout(49.3, truth.MoonNed(), 1.5, truth.t_ref_s);
  const LunarAngleResidual angle(49.3, 0.1, truth.MoonNed(), 1.5, truth.t_ref_s);
  double g = kNaN, a = kNaN;
  ASSERT_TRUE(readout(L.data(), motion.data(), clock.data(), mu.data(), &g));
  ASSERT_TRUE(angle(L.data(), motion.data(), clock.data(), mu.data(), &a));
  std::unique_ptr<ceres::CostFunction> cg(LunarReadoutResidual::CreateUnweighted(49.3, truth.MoonNed(), 1.5, truth.t_ref_s));
  std::unique_ptr<ceres::CostFunction> ca(LunarAngleResidual::CreateUnweighted(49.3, 0.1, truth.MoonNed(), 1.5, truth.t_ref_s));
  EXPECT_NEAR(Evaluate(*cg, L, motion, clock, mu), g, 1e-14);
  EXPECT_NEAR(Evaluate(*ca, L, motion, clock, mu), a, 1e-14);
  EXPECT_TRUE(std::isfinite(g) && std::isfinite(a));
}

TEST(LunarResiduals, BadInputThrows) {
  const Eigen::Vector3d moon(0.0, 1.0, 0.0);
  EXPECT_THROW(LunarReadoutResidual(kNaN, moon, 1.5, 0.0), InputError);
  EXPECT_THROW(LunarReadoutResidual(1.0, Eigen::Vector3d::Zero(), 1.5, 0.0), InputError);
  EXPECT_THROW(LunarReadoutResidual(1.0, moon, 0.0, 0.0), InputError);
  EXPECT_THROW(LunarAngleResidual(1.0, kNaN, moon, 1.5, 0.0), InputError);
  EXPECT_THROW(LunarReadoutResidual::SigmaG(0.0, 0.0, 0.0), InputError);
  EXPECT_THROW(DiagonalNoise<1>::FromSigma(-1.0), InputError);
  EXPECT_NEAR(LunarReadoutResidual::SigmaG(36.0, 1e-3, 0.0), 0.036, 1e-15);
}

}  // namespace
}  // namespace spinaxis
