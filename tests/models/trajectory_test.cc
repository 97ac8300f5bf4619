// \brief Tests of models/trajectory.h: Hermite tabulation and the ballistic boost + coast.
#include "models/trajectory.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kGm_m3ps2 = 3.986004418e14;

// White Sands-like launcher of A09.209-1 (the brief's values).
Geodetic Launcher() { return {DegToRad(32.38), DegToRad(-106.48), 1200.0}; }

// A sample of a motion given in the launcher NEU frame: geodetic position, and the velocity
// re-expressed in the local NEU at the sample point (NeuAtLauncherFromNeuAt with the roles of
// the two points swapped maps launcher NEU -> local NEU).
TrajectorySample SampleFromLauncherNeu(const Geodetic& launcher, double t_s,
                                       const Eigen::Vector3d& p_N_m,
                                       const Eigen::Vector3d& v_N_mps) {
  const Geodetic here = GeodeticFromLocalNeu(launcher, p_N_m);
  const Eigen::Vector3d v_here = NeuAtLauncherFromNeuAt(here, launcher, v_N_mps);
  TrajectorySample s;
  s.t_s = t_s;
  s.lat_deg = RadToDeg(here.lat_rad);
  s.lon_deg = RadToDeg(here.lon_rad);
  s.alt_m = here.alt_m;
  s.v_north_mps = v_here(0);
  s.v_east_mps = v_here(1);
  s.v_up_mps = v_here(2);
  return s;
}

// A cubic motion in the launcher NEU frame: p(t) = p0 + v0 t + a t^2 / 2 + j t^3 / 6.
struct CubicMotion {
  Eigen::Vector3d p0_m{100.0, -50.0, 0.0};
  Eigen::Vector3d v0_mps{120.0, 40.0, 1500.0};
  Eigen::Vector3d a_mps2{1.5, -2.0, -9.8};
  Eigen::Vector3d j_mps3{0.01, 0.02, -0.03};
  Eigen::Vector3d P(double t) const {
    return p0_m + v0_mps * t + 0.5 * a_mps2 * t * t + j_mps3 * (t * t * t / 6.0);
  }
  Eigen::Vector3d V(double t) const { return v0_mps + a_mps2 * t + 0.5 * j_mps3 * t * t; }
};

std::vector<TrajectorySample> CubicTable(const Geodetic& launcher, const CubicMotion& m,
                                         double dt_s, double t_end_s) {
  std::vector<TrajectorySample> rows;
  for (double t = 0.0; t <= t_end_s + 1e-9; t += dt_s) {
    rows.push_back(SampleFromLauncherNeu(launcher, t, m.P(t), m.V(t)));
  }
  return rows;
}

// ---- Tabulated. ----

TEST(TabulatedTrajectory, CubicMotionIsReproducedExactlyBetweenSamples) {
  const Geodetic L = Launcher();
  const CubicMotion m;
  const TabulatedTrajectory tr(L, CubicTable(L, m, 10.0, 300.0));
  EXPECT_DOUBLE_EQ(tr.StartTime(), 0.0);
  EXPECT_DOUBLE_EQ(tr.EndTime(), 300.0);
  for (double t = 5.0; t < 300.0; t += 10.0) {  // midpoints, plus quarter points
    for (double dt : {0.0, 2.5}) {
      const TrajectoryState s = tr.At(t + dt);
      EXPECT_LT((s.position_N_m - m.P(t + dt)).norm(), 1e-5) << "t = " << t + dt;
      // Linear interpolation of velocity would be off by |j| h^2 / 8 = 0.47 m/s at midpoints.
      EXPECT_LT((s.velocity_N_mps - m.V(t + dt)).norm(), 1e-7) << "t = " << t + dt;
      const Geodetic g = GeodeticFromLocalNeu(L, m.P(t + dt));
      EXPECT_NEAR(s.position.lat_rad, g.lat_rad, 1e-12);
      EXPECT_NEAR(s.position.lon_rad, g.lon_rad, 1e-12);
      EXPECT_NEAR(s.position.alt_m, g.alt_m, 1e-5);
      EXPECT_DOUBLE_EQ(s.t_s, t + dt);
    }
  }
}

TEST(TabulatedTrajectory, SamplesAreReproducedAtTheirTimes) {
  const Geodetic L = Launcher();
  const CubicMotion m;
  const TabulatedTrajectory tr(L, CubicTable(L, m, 10.0, 300.0));
  for (double t : {0.0, 10.0, 150.0, 290.0, 300.0}) {
    const TrajectoryState s = tr.At(t);
    EXPECT_LT((s.position_N_m - m.P(t)).norm(), 1e-5) << t;
    EXPECT_LT((s.velocity_N_mps - m.V(t)).norm(), 1e-8) << t;
  }
}

TEST(TabulatedTrajectory, VelocityIsTheDerivativeOfPosition) {
  // A non-polynomial motion (circle in the north-up plane plus drift), coarsely sampled so that
  // the Hermite cubic is not exact: the velocity must still be the derivative of the position.
  const Geodetic L = Launcher();
  const double w = 0.02;  // [rad/s]
  auto P = [&](double t) {
    return Eigen::Vector3d(5.0e4 * std::sin(w * t), 30.0 * t, 5.0e4 * (1.0 - std::cos(w * t)));
  };
  auto V = [&](double t) {
    return Eigen::Vector3d(5.0e4 * w * std::cos(w * t), 30.0, 5.0e4 * w * std::sin(w * t));
  };
  std::vector<TrajectorySample> rows;
  for (double t = 0.0; t <= 200.0; t += 20.0)
    rows.push_back(SampleFromLauncherNeu(L, t, P(t), V(t)));
  const TabulatedTrajectory tr(L, rows);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> frac(0.01, 0.99);
  const double h = 1e-3;
  for (int i = 0; i < 200; ++i) {
    const double t = 20.0 * (i % 10) + 20.0 * frac(rng);
    const Eigen::Vector3d fd = (tr.At(t + h).position_N_m - tr.At(t - h).position_N_m) / (2.0 * h);
    const Eigen::Vector3d v = tr.At(t).velocity_N_mps;
    EXPECT_LT((fd - v).norm(), 1e-6 * v.norm()) << "t = " << t;
  }
  // And the interpolant is within the cubic Hermite error bound max|p''''| h^4 / 384 of the true
  // circle (3.33 m for R = 50 km, w h = 0.4 rad): a sanity check of the conversions.
  const double bound_m = 5.0e4 * std::pow(w * 20.0, 4) / 384.0;
  for (double t : {10.0, 50.0, 110.0, 190.0}) {
    EXPECT_LT((tr.At(t).position_N_m - P(t)).norm(), 1.01 * bound_m) << t;
  }
}

TEST(TabulatedTrajectory, OutOfSpanThrows) {
  const Geodetic L = Launcher();
  const TabulatedTrajectory tr(L, CubicTable(L, CubicMotion(), 100.0, 400.0));
  EXPECT_NO_THROW(tr.At(0.0));
  EXPECT_NO_THROW(tr.At(400.0));
  EXPECT_THROW(tr.At(-0.001), InputError);
  EXPECT_THROW(tr.At(std::numeric_limits<double>::quiet_NaN()), InputError);
  try {
    tr.At(401.2);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "time 401.2 s outside the trajectory span [0, 400] s");
  }
}

TEST(TabulatedTrajectory, BadTablesThrow) {
  const Geodetic L = Launcher();
  std::vector<TrajectorySample> good = CubicTable(L, CubicMotion(), 10.0, 40.0);
  EXPECT_NO_THROW(TabulatedTrajectory(L, good));
  EXPECT_THROW(TabulatedTrajectory(L, {}), InputError);
  EXPECT_THROW(TabulatedTrajectory(L, {good[0]}), InputError);
  auto bad = good;
  bad[2].t_s = bad[1].t_s;  // repeated time
  EXPECT_THROW(TabulatedTrajectory(L, bad), InputError);
  bad = good;
  bad[3].t_s = 5.0;  // decreasing
  try {
    TabulatedTrajectory tr(L, bad);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sample 4"), std::string::npos) << e.what();
  }
  bad = good;
  bad[1].v_up_mps = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(TabulatedTrajectory(L, bad), InputError);
  bad = good;
  bad[1].lat_deg = 91.0;
  EXPECT_THROW(TabulatedTrajectory(L, bad), InputError);
}

// ---- Ballistic parameters. ----

BallisticParams Params(double burnout_velocity_mps) {
  BallisticParams p;
  p.launch_elevation_rad = DegToRad(84.0);
  p.launch_azimuth_rad = 0.0;
  p.burnout_velocity_mps = burnout_velocity_mps;
  p.apogee_m = 165000.0;
  p.end_time_s = 600.0;
  return p;
}

void ExpectCheckThrowsNaming(const BallisticParams& p, const std::string& field) {
  try {
    p.Check();
    FAIL() << "no exception for " << field;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

TEST(BallisticParams, CheckNamesTheBadField) {
  EXPECT_NO_THROW(Params(1600.0).Check());
  BallisticParams p = Params(1600.0);
  p.launch_elevation_rad = DegToRad(90.0);
  EXPECT_NO_THROW(p.Check());
  p.launch_elevation_rad = 0.0;
  ExpectCheckThrowsNaming(p, "elevation");
  p.launch_elevation_rad = DegToRad(91.0);
  ExpectCheckThrowsNaming(p, "elevation");
  p = Params(std::numeric_limits<double>::quiet_NaN());
  ExpectCheckThrowsNaming(p, "burnout_velocity");
  p = Params(0.0);
  ExpectCheckThrowsNaming(p, "burnout_velocity");
  p = Params(1600.0);
  p.apogee_m = -1.0;
  ExpectCheckThrowsNaming(p, "apogee");
  p = Params(1600.0);
  p.end_time_s = 0.0;
  ExpectCheckThrowsNaming(p, "end_time");
  p = Params(1600.0);
  p.launch_azimuth_rad = std::numeric_limits<double>::infinity();
  ExpectCheckThrowsNaming(p, "azimuth");
}

// ---- Ballistic trajectory. ----

// Burnout speed for the physics tests. The A09.209-1-like 1900 m/s cannot reach 165 km
// drag-free (see AThousandNineHundredMpsOvershoots); 1600 m/s puts burnout (33 km) below the
// 40 km crossing, so the ascent crossing is in the coast.
constexpr double kTestBurnout_mps = 1600.0;

const BallisticTrajectory& TestBallistic() {
  static const BallisticTrajectory tr(Launcher(), Params(kTestBurnout_mps));
  return tr;
}

// Time in [a, b] where the geodetic height crosses h_m (bisection; the sign must differ).
double CrossingTime(const Trajectory& tr, double h_m, double a, double b) {
  const bool below_a = tr.At(a).position.alt_m < h_m;
  EXPECT_NE(below_a, tr.At(b).position.alt_m < h_m);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (a + b);
    ((tr.At(mid).position.alt_m < h_m) == below_a ? a : b) = mid;
  }
  return 0.5 * (a + b);
}

Eigen::Vector3d EcefOf(const TrajectoryState& s) { return EcefFromGeodetic(s.position); }

TEST(BallisticTrajectory, AThousandNineHundredMpsOvershoots) {
  // Drag-free, 1900 m/s at 84 deg from the launcher already coasts to about 187 km: no boost
  // duration gives 165 km, and the message says what to change.
  try {
    BallisticTrajectory tr(Launcher(), Params(1900.0));
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("lower burnout_velocity_mps"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1873"), std::string::npos) << msg;  // 187390 m above the launcher
  }
}

TEST(BallisticTrajectory, TooLowBurnoutVelocityThrows) {
  try {
    BallisticTrajectory tr(Launcher(), Params(500.0));
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("raise burnout_velocity_mps"), std::string::npos)
        << e.what();
  }
  BallisticParams p = Params(1600.0);
  p.launch_elevation_rad = -0.1;
  EXPECT_THROW(BallisticTrajectory(Launcher(), p), InputError);
}

TEST(BallisticTrajectory, ReachesTheRequestedApogee) {
  const BallisticTrajectory& tr = TestBallistic();
  const double ta = tr.ApogeeTime();
  ASSERT_GT(ta, tr.BurnoutTime());
  ASSERT_LT(ta, tr.EndTime());
  const TrajectoryState apo = tr.At(ta);
  EXPECT_NEAR(apo.position.alt_m, 165000.0 + 1200.0, 10.0);
  // It is the maximum: lower a second either side and on a coarse scan.
  EXPECT_LT(tr.At(ta - 1.0).position.alt_m, apo.position.alt_m);
  EXPECT_LT(tr.At(ta + 1.0).position.alt_m, apo.position.alt_m);
  for (double t = 0.0; t <= tr.EndTime(); t += 0.5) {
    EXPECT_LE(tr.At(t).position.alt_m, apo.position.alt_m + 1e-6) << t;
  }
}

TEST(BallisticTrajectory, StraightBoostToBurnoutSpeed) {
  const BallisticTrajectory& tr = TestBallistic();
  const double tb = tr.BurnoutTime();
  ASSERT_GT(tb, 0.0);
  ASSERT_LT(tb, 200.0);
  const TrajectoryState start = tr.At(0.0);
  EXPECT_DOUBLE_EQ(tr.StartTime(), 0.0);
  EXPECT_LT(start.position_N_m.norm(), 1e-6);
  EXPECT_LT(start.velocity_N_mps.norm(), 1e-9);
  EXPECT_NEAR(start.position.alt_m, 1200.0, 1e-6);
  EXPECT_NEAR(tr.At(tb).velocity_N_mps.norm(), kTestBurnout_mps, 1e-6);
  // Halfway through the boost: half the speed, a quarter of the burnout distance, along the
  // launch direction (elevation 84 deg, azimuth 0).
  const Eigen::Vector3d u_N = UnitNFromElAz(DegToRad(84.0), 0.0);
  const TrajectoryState half = tr.At(0.5 * tb);
  EXPECT_LT((half.velocity_N_mps - 0.5 * kTestBurnout_mps * u_N).norm(), 1e-6);
  EXPECT_LT((half.position_N_m - 0.125 * kTestBurnout_mps * tb * u_N).norm(), 1e-5);
}

TEST(BallisticTrajectory, EnergyIsConservedAlongTheCoast) {
  const BallisticTrajectory& tr = TestBallistic();
  auto energy = [&](double t) {
    const TrajectoryState s = tr.At(t);
    return 0.5 * s.velocity_N_mps.squaredNorm() - kGm_m3ps2 / EcefOf(s).norm();
  };
  const double e0 = energy(tr.BurnoutTime());
  for (double t = tr.BurnoutTime(); t <= tr.EndTime(); t += 0.37) {
    EXPECT_NEAR(energy(t), e0, 1e-6 * std::abs(e0)) << "t = " << t;
  }
  // The boost is not a coast: energy rises during it (sanity that the check can fail).
  EXPECT_LT(energy(0.5 * tr.BurnoutTime()), e0 - 1e-3 * std::abs(e0));
}

TEST(BallisticTrajectory, CrossesFortyKilometresSymmetricallyAboutApogee) {
  const BallisticTrajectory& tr = TestBallistic();
  const double ta = tr.ApogeeTime();
  ASSERT_LT(tr.At(tr.BurnoutTime()).position.alt_m, 40000.0);  // ascent crossing in the coast
  const double up = CrossingTime(tr, 40000.0, 0.0, ta);
  const double down = CrossingTime(tr, 40000.0, ta, tr.EndTime());
  EXPECT_NEAR(ta - up, down - ta, 1.0)
      << "up " << up << " s, apogee " << ta << " s, down " << down << " s";
  EXPECT_GT(up, tr.BurnoutTime());
}

TEST(BallisticTrajectory, StaysInTheLaunchAzimuthPlane) {
  // Azimuth 0 and a non-rotating Earth: the flight stays in the launcher's meridian plane.
  const BallisticTrajectory& tr = TestBallistic();
  for (double t = 0.0; t <= tr.EndTime(); t += 10.0) {
    const TrajectoryState s = tr.At(t);
    EXPECT_LT(std::abs(s.position_N_m(1)), 1e-4) << t;
    EXPECT_LT(std::abs(s.velocity_N_mps(1)), 1e-6) << t;
  }
  EXPECT_GT(tr.At(tr.ApogeeTime()).position_N_m(0), 1.0e4);  // goes north (azimuth 0)
}

TEST(BallisticTrajectory, StopsAtImpactAndAtEndTime) {
  const BallisticTrajectory& tr = TestBallistic();
  // 600 s requested, but it is back at the launcher's height well before.
  EXPECT_LT(tr.EndTime(), 600.0);
  EXPECT_NEAR(tr.At(tr.EndTime()).position.alt_m, 1200.0, 1e-3);
  EXPECT_THROW(tr.At(tr.EndTime() + 0.01), InputError);

  BallisticParams p = Params(kTestBurnout_mps);
  p.end_time_s = 100.0;
  const BallisticTrajectory shorter(Launcher(), p);
  EXPECT_DOUBLE_EQ(shorter.EndTime(), 100.0);
  EXPECT_NEAR(shorter.BurnoutTime(), tr.BurnoutTime(), 1e-9);
  EXPECT_NEAR(shorter.ApogeeTime(), tr.ApogeeTime(), 1e-9);
  EXPECT_LT((shorter.At(73.3).position_N_m - tr.At(73.3).position_N_m).norm(), 1e-6);
  EXPECT_THROW(shorter.At(100.5), InputError);
}

}  // namespace
}  // namespace spinaxis
