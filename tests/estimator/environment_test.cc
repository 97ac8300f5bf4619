// \brief Tests of the flight environment (trajectory + field + Moon in the launcher NEU frame).
#include "estimator/environment.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "estimator/environment_report.h"
#include "estimator/flight_config.h"
#include "models/errors.h"
#include "models/time.h"

namespace spinaxis {
namespace {

const std::string kA09 = std::string(SPINAXIS_SOURCE_DIR) + "/configs/a09_209_1.yaml";

TEST(Environment, FieldAndMoonAtTheLauncherMatchTheDirectModels) {
  const FlightConfig config = LoadFlightConfig(kA09);
  const Environment env(config);
  const EnvironmentSample s = env.At(0.0);
  // At t = 0 the rocket is on the launcher: the environment equals the direct evaluation there.
  const Eigen::Vector3d field_direct =
      GeomagneticModel::Igrf13().FieldN_mG(config.site, DecimalYear(config.launch_epoch));
  EXPECT_LT((s.field_N_mG - field_direct).norm(), 1e-9);
  const MoonObservation moon = ObserveMoon(config.launch_epoch, config.dut1_s, config.site);
  EXPECT_LT((s.moon_N - moon.direction_N).norm(), 1e-8);
  EXPECT_NEAR(s.field_N_mG.norm(), 512.5, 1.0);  // DESIGN.md: about 512 mG at White Sands
}

TEST(Environment, AtAltitudeFieldWeakensAndMoonShowsParallax) {
  const FlightConfig config = LoadFlightConfig(kA09);
  const Environment env(config);
  const EnvironmentSample top = env.At(215.0);  // near apogee (165 km above the launcher)
  EXPECT_GT(top.state.position.alt_m, 160e3);
  const double weakening = 1.0 - top.field_N_mG.norm() / env.At(0.0).field_N_mG.norm();
  EXPECT_GT(weakening, 0.05);
  EXPECT_LT(weakening, 0.09);
  // The Moon seen from the rocket differs from the Moon seen from the launcher at the same time
  // by the parallax of the rocket's displacement: |d_perp| / distance, a few hundredths of a deg.
  const UtcEpoch when = AddSeconds(config.launch_epoch, 215.0);
  const MoonObservation from_pad = ObserveMoon(when, config.dut1_s, config.site);
  const double angle = std::acos(std::clamp(top.moon_N.dot(from_pad.direction_N), -1.0, 1.0));
  const Eigen::Vector3d d = top.state.position_N_m;
  const Eigen::Vector3d d_perp = d - d.dot(from_pad.direction_N) * from_pad.direction_N;
  EXPECT_NEAR(angle, d_perp.norm() / (from_pad.distance_km * 1e3), 2e-6);
  EXPECT_GT(RadToDeg(angle), 0.01);
}

TEST(Environment, OutsideTheTrajectoryThrows) {
  const Environment env(LoadFlightConfig(kA09));
  EXPECT_THROW(env.At(1e4), InputError);
}

TEST(EnvironmentReport, CoversTheWindowWithItsEnds) {
  const EnvironmentReport r = MakeEnvironmentReport(kA09, 100.0);
  ASSERT_GE(r.rows.size(), 4u);
  EXPECT_DOUBLE_EQ(r.rows.front().t_s, 51.0);
  EXPECT_DOUBLE_EQ(r.rows.back().t_s, 376.0);
  for (const EnvironmentRow& row : r.rows) {
    EXPECT_NEAR(row.moon_el_deg, 6.5, 1.0);     // low in the west-southwest, setting
    EXPECT_NEAR(row.moon_az_deg, 253.0, 1.0);
    EXPECT_NEAR(row.field_el_deg, -60.5, 1.0);  // inclination about 60 deg (down)
  }
  EXPECT_GT(r.moon_illuminated_fraction, 0.97);
  EXPECT_THROW(MakeEnvironmentReport(kA09, -1.0), InputError);
}

}  // namespace
}  // namespace spinaxis
