// \brief Tests of the lunar sensor (models/lunar_sensor.h): geometry, reading, and the readout finder
// (one readout per spin, exact times, no misses or duplicates on a grid aligned with the roots).
#include "models/lunar_sensor.h"

#include <cmath>
#include <vector>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "models/errors.h"

namespace spinaxis {
namespace {

Eigen::Matrix3d RotX(double angle_rad) { return RotationAbout<double>(Eigen::Vector3d::UnitX(), angle_rad); }

// A rocket spinning at w [rad/s] about its own axis, the axis fixed in space.
struct PureSpin {
  Eigen::Matrix3d R0_NED_B;
  double w_rad_per_s;
  double psi0_rad;
  Eigen::Matrix3d operator()(double t) const { return R0_NED_B * RotX(w_rad_per_s * t + psi0_rad); }
  // Independent root times: the body azimuth of the Moon, atan2(z, y) - theta(t), equals mu.
  double RootTime(const Eigen::Vector3d& moon_N, double mu_rad, long k) const {
    const Eigen::Vector3d m0_B = BodyFromNeu(R0_NED_B, moon_N);
    const double theta = std::atan2(m0_B(2), m0_B(1)) - mu_rad + 2.0 * kPi * static_cast<double>(k);
    return (theta - psi0_rad) / w_rad_per_s;
  }
};

const double kSpinRate = 2057.0 * kDegToRad;  // [rad/s], A09.209-1
const double kSpinPeriod = 2.0 * kPi / kSpinRate;

class PureSpinReadouts : public ::testing::TestWithParam<double> {};  // param: mu [deg]

TEST_P(PureSpinReadouts, ExactlyOnePerSpinAtTheAnalyticTimes) {
  LunarSensorParams params;
  params.mu_rad = DegToRad(GetParam());
  const LunarSensor sensor(params);
  const PureSpin spin{RotationNedFromAxisRoll(DegToRad(80.0), DegToRad(200.0), 0.3), kSpinRate, 1.1};
  const Eigen::Vector3d moon_N = UnitNFromElAz(DegToRad(7.0), DegToRad(252.0));
  LunarEventOptions options;
  options.spin_period_s = kSpinPeriod;
  const double t0 = 3.0, t1 = 3.0 + 40.3 * kSpinPeriod;
  const auto readouts = sensor.FindReadouts(spin, [&](double) { return moon_N; }, t0, t1, options);

  std::vector<double> expected;
  for (long k = -100; k < 1000; ++k) {
    const double t = spin.RootTime(moon_N, params.mu_rad, k);
    if (t >= t0 && t <= t1) expected.push_back(t);
  }
  ASSERT_GE(expected.size(), 40u);
  ASSERT_EQ(readouts.size(), expected.size());
  // The true angle: the Moon's elevation above the body's y-z plane (lambda = 90 deg).
  const Eigen::Vector3d m0_B = BodyFromNeu(spin.R0_NED_B, moon_N);
  const double expected_angle = std::atan2(m0_B(0), std::hypot(m0_B(1), m0_B(2)));
  for (std::size_t k = 0; k < readouts.size(); ++k) {
    const LunarReadout& r = readouts[k];
    EXPECT_NEAR(r.t_s, expected[k], 1e-12) << k;
    const Eigen::Vector3d moon_B = BodyFromNeu(spin(r.t_s), moon_N);
    const auto geo = sensor.Geometry(moon_B);
    EXPECT_LT(std::abs(std::asin(geo.plane_residual)), 1e-9);
    EXPECT_LT(std::abs(r.plane_residual), 1e-12);
    EXPECT_GT(geo.side, 0.99 * std::hypot(m0_B(1), m0_B(2)));
    EXPECT_NEAR(r.angle_rad, expected_angle, 1e-9);
    if (k > 0) {
      EXPECT_NEAR(r.t_s - readouts[k - 1].t_s, kSpinPeriod, 1e-10);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(LunarSensor, PureSpinReadouts, ::testing::Values(0.0, 45.0, 200.0));

TEST(LunarSensor, GridAlignedWithRootsNeitherMissesNorDuplicates) {
  const LunarSensor sensor;
  const PureSpin spin{RotationNedFromAxisRoll(DegToRad(60.0), DegToRad(30.0), 0.0), kSpinRate, 0.25};
  const Eigen::Vector3d moon_N = UnitNFromElAz(DegToRad(20.0), DegToRad(100.0));
  const double t_root = spin.RootTime(moon_N, 0.0, 5);
  // Grid step P / 16 exactly (a hair under the option's limit), grid points on every root.
  const double t0 = t_root - 3.25 * kSpinPeriod, t1 = t0 + 20.5 * kSpinPeriod;
  LunarEventOptions options;
  options.spin_period_s = kSpinPeriod * (1.0 + 1e-12);
  const std::vector<LunarReadout> readouts =
      sensor.FindReadouts(spin, [&](double) { return moon_N; }, t0, t1, options);
  // Independently confirm that the grid really sits on the roots: g at the aligned grid points.
  const double step = (t1 - t0) / 328.0;
  for (int k = 0; k < 20; ++k) {
    const double t_grid = t0 + step * (4 + 16 * k);
    const auto geo = sensor.Geometry(BodyFromNeu(spin(t_grid), moon_N));
    EXPECT_LT(std::abs(geo.plane_residual), 1e-12) << k;
  }
  // Roots at t0 + 0.25 P + k P, k = 0 .. 20 (21 of them), all inside.
  ASSERT_EQ(readouts.size(), 21u);
  for (std::size_t k = 0; k < readouts.size(); ++k) {
    EXPECT_NEAR(readouts[k].t_s, t0 + (0.25 + static_cast<double>(k)) * kSpinPeriod, 1e-11) << k;
  }
}

TEST(LunarSensor, RootExactlyOnAGridPointIsCountedOnce) {
  const LunarSensor sensor;
  // Body = NED at t = 0 and the Moon exactly in the body x-y plane there: g(0) == 0 exactly.
  const PureSpin spin{Eigen::Matrix3d::Identity(), kSpinRate, 0.0};
  const Eigen::Vector3d moon_N(0.3, 0.9, 0.0);
  const LunarGeometryT<double> at0 = sensor.Geometry(BodyFromNeu(spin(0.0), moon_N));
  ASSERT_EQ(at0.plane_residual, 0.0);
  LunarEventOptions options;
  options.spin_period_s = kSpinPeriod;
  const auto readouts =
      sensor.FindReadouts(spin, [&](double) { return moon_N; }, 0.0, 5.5 * kSpinPeriod, options);
  ASSERT_EQ(readouts.size(), 6u);
  for (std::size_t k = 0; k < readouts.size(); ++k) {
    EXPECT_NEAR(readouts[k].t_s, static_cast<double>(k) * kSpinPeriod, 1e-12);
    EXPECT_NEAR(readouts[k].angle_rad, std::atan2(0.3, 0.9), 1e-9);
  }
}

TEST(LunarSensor, ConingRocketAndMovingMoonMatchADenseBisectionScan) {
  const LunarSensor sensor;
  const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(DegToRad(80.0), DegToRad(190.0), 0.0);
  const Eigen::Vector3d L_NED = R0.col(0);
  const double alpha = DegToRad(12.0), w_p = 2 * kPi / 9.0, w_r = kSpinRate;
  const AttitudeFunction attitude = [&](double t) -> Eigen::Matrix3d {
    return RotationAbout<double>(L_NED, w_p * t) * R0 *
           RotationAbout<double>(Eigen::Vector3d::UnitY(), alpha) * RotX(w_r * t);
  };
  const DirectionNeuFunction moon = [](double t) {
    return UnitNFromElAz(DegToRad(7.0 - 0.01 * t), DegToRad(252.0 + 0.004 * t));
  };
  LunarEventOptions options;
  options.spin_period_s = kSpinPeriod;
  const double t0 = 100.0, t1 = 110.0;
  const auto readouts = sensor.FindReadouts(attitude, moon, t0, t1, options);

  // Independent: a grid 128 times finer and plain bisection.
  auto g = [&](double t) { return sensor.Geometry(BodyFromNeu(attitude(t), moon(t))).plane_residual; };
  std::vector<double> expected;
  const int n = static_cast<int>((t1 - t0) / (kSpinPeriod / 2048.0)) + 1;
  double t_prev = t0, g_prev = g(t0);
  for (int i = 1; i <= n; ++i) {
    const double t = t0 + (t1 - t0) * i / n, gt = g(t);
    if ((g_prev < 0.0) != (gt < 0.0)) {
      double a = t_prev, b = t, ga = g_prev;
      for (int it = 0; it < 80; ++it) {
        const double m = 0.5 * (a + b), gm = g(m);
        if ((gm < 0.0) == (ga < 0.0)) {
          a = m;
          ga = gm;
        } else {
          b = m;
        }
      }
      const double root = 0.5 * (a + b);
      if (sensor.Geometry(BodyFromNeu(attitude(root), moon(root))).side > 0.0) expected.push_back(root);
    }
    t_prev = t;
    g_prev = gt;
  }
  ASSERT_GT(expected.size(), 50u);
  ASSERT_EQ(readouts.size(), expected.size());
  for (std::size_t k = 0; k < readouts.size(); ++k) {
    EXPECT_NEAR(readouts[k].t_s, expected[k], 1e-9) << k;
    const auto geo = sensor.Geometry(BodyFromNeu(attitude(readouts[k].t_s), moon(readouts[k].t_s)));
    EXPECT_LT(std::abs(std::asin(geo.plane_residual)), 1e-9);
    EXPECT_GT(geo.side, 0.0);
    if (k > 0) {
      EXPECT_GT(readouts[k].t_s - readouts[k - 1].t_s, 0.5 * kSpinPeriod);
    }
  }
}

TEST(LunarSensor, ReadingQuantisesTo2DegAndSaturatesOutsideMinus26To70) {
  const LunarSensor sensor;
  auto read_deg = [&](double deg) { return RadToDeg(sensor.Read(DegToRad(deg)).angle_rad); };
  EXPECT_NEAR(read_deg(10.3), 10.0, 1e-9);
  EXPECT_NEAR(read_deg(10.9), 10.0, 1e-9);
  EXPECT_NEAR(read_deg(11.1), 12.0, 1e-9);
  EXPECT_NEAR(read_deg(-25.2), -26.0, 1e-9);
  EXPECT_NEAR(read_deg(69.5), 70.0, 1e-9);
  EXPECT_NEAR(read_deg(0.2), 0.0, 1e-9);
  EXPECT_FALSE(sensor.Read(DegToRad(-26.0)).saturated);
  EXPECT_FALSE(sensor.Read(DegToRad(70.0)).saturated);
  EXPECT_TRUE(sensor.Read(DegToRad(-26.5)).saturated);
  EXPECT_TRUE(sensor.Read(DegToRad(70.5)).saturated);
  EXPECT_TRUE(sensor.Read(std::nan("")).saturated);
  double worst = 0.0;
  for (double deg = -26.0; deg <= 70.0; deg += 0.013) worst = std::max(worst, std::abs(read_deg(deg) - deg));
  EXPECT_LE(worst, 1.0 + 1e-9);  // the +-1 deg accuracy
  EXPECT_GT(worst, 0.99);
}

TEST(LunarSensor, AngleFromTheCentreLineForATiltedSensor) {
  // lambda = 80 deg: the centre line is 10 deg toward the nose from the y-z plane.
  const double lambda = DegToRad(80.0), mu = DegToRad(30.0);
  const Eigen::Vector3d up(0.0, std::cos(mu), std::sin(mu));
  const Eigen::Vector3d moon_B = std::cos(DegToRad(15.0)) * up + std::sin(DegToRad(15.0)) * Eigen::Vector3d::UnitX();
  const LunarGeometryT<double> geo = LunarSensorGeometry(lambda, mu, Eigen::Vector3d(2.0 * moon_B));
  EXPECT_NEAR(RadToDeg(geo.angle_rad), 5.0, 1e-12);
  EXPECT_NEAR(geo.plane_residual, 0.0, 1e-15);
  EXPECT_NEAR(geo.side, std::cos(DegToRad(15.0)), 1e-15);
  // The sensor axis itself reads 0.
  const LunarGeometryT<double> on_axis = LunarSensorGeometry(lambda, mu, InstrumentAxisB(lambda, mu));
  EXPECT_NEAR(on_axis.angle_rad, 0.0, 1e-15);
  // Out of the plane by 3 deg toward +n: g = sin 3 deg.
  const Eigen::Vector3d n(0.0, -std::sin(mu), std::cos(mu));
  const Eigen::Vector3d off = std::cos(DegToRad(3.0)) * moon_B + std::sin(DegToRad(3.0)) * n;
  EXPECT_NEAR(LunarSensorGeometry(lambda, mu, off).plane_residual, std::sin(DegToRad(3.0)), 1e-15);
}

TEST(LunarSensor, JetDerivativesOfTheGeometryEqualFiniteDifferences) {
  using Jet = ceres::Jet<double, 4>;
  const double lambda = DegToRad(90.0), mu = DegToRad(12.0);
  const Eigen::Vector3d moon_B(0.2, 0.7, -0.3);
  const Eigen::Matrix<Jet, 3, 1> moon_j(Jet(moon_B(0), 1), Jet(moon_B(1), 2), Jet(moon_B(2), 3));
  const LunarGeometryT<Jet> gj = LunarSensorGeometry(Jet(lambda), Jet(mu, 0), moon_j);
  const double h = 1e-7;
  auto geo = [&](double mu_v, const Eigen::Vector3d& m) { return LunarSensorGeometry(lambda, mu_v, m); };
  EXPECT_NEAR(gj.plane_residual.v[0], (geo(mu + h, moon_B).plane_residual - geo(mu - h, moon_B).plane_residual) / (2 * h), 1e-8);
  EXPECT_NEAR(gj.angle_rad.v[0], (geo(mu + h, moon_B).angle_rad - geo(mu - h, moon_B).angle_rad) / (2 * h), 1e-8);
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d plus = moon_B, minus = moon_B;
    plus(i) += h;
    minus(i) -= h;
    EXPECT_NEAR(gj.plane_residual.v[i + 1], (geo(mu, plus).plane_residual - geo(mu, minus).plane_residual) / (2 * h), 1e-8);
    EXPECT_NEAR(gj.angle_rad.v[i + 1], (geo(mu, plus).angle_rad - geo(mu, minus).angle_rad) / (2 * h), 1e-8);
    EXPECT_NEAR(gj.side.v[i + 1], (geo(mu, plus).side - geo(mu, minus).side) / (2 * h), 1e-8);
  }
  EXPECT_TRUE(std::isfinite(gj.angle_rad.v[0]));
}

TEST(LunarSensor, BadInputsThrow) {
  LunarSensorParams p;
  p.lambda_rad = 0.0;
  EXPECT_THROW(LunarSensor{p}, InputError);
  p = LunarSensorParams();
  p.resolution_rad = 0.0;
  EXPECT_THROW(LunarSensor{p}, InputError);
  const LunarSensor sensor;
  const AttitudeFunction still = [](double) { return Eigen::Matrix3d::Identity().eval(); };
  const DirectionNeuFunction moon = [](double) { return Eigen::Vector3d(1.0, 0.0, 0.0); };
  LunarEventOptions options;
  options.grid_points_per_spin = 8;
  EXPECT_THROW(sensor.FindReadouts(still, moon, 0.0, 1.0, options), InputError);
  options = LunarEventOptions();
  EXPECT_THROW(sensor.FindReadouts(still, moon, 2.0, 1.0, options), InputError);
  const DirectionNeuFunction no_moon = [](double) { return Eigen::Vector3d(0.0, 0.0, 0.0); };
  EXPECT_THROW(sensor.FindReadouts(still, no_moon, 0.0, 1.0, options), ComputationError);
}

}  // namespace
}  // namespace spinaxis
