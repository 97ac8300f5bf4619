// \brief Tests of the frame conventions in models/frames.h.
#include "models/frames.h"

#include <random>

#include <gtest/gtest.h>

namespace spinaxis {
namespace {

TEST(Frames, ElAzRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> el(-1.5, 1.5), az(0.0, 2 * kPi);
  for (int i = 0; i < 1000; ++i) {
    const double e = el(rng), a = az(rng);
    const ElAz back = ElAzFromN(UnitNFromElAz(e, a));
    EXPECT_NEAR(back.el_rad, e, 1e-12);
    EXPECT_NEAR(WrapPi(back.az_rad - a), 0.0, 1e-12);
  }
}

TEST(Frames, NeuIsLeftHandedAndCrossNIsPhysical) {
  const Eigen::Vector3d north(1, 0, 0), east(0, 1, 0), up(0, 0, 1);
  // Physically north x east = down.
  EXPECT_TRUE(CrossN(north, east).isApprox(-up));
  // Same product computed in the right-handed NED frame agrees.
  const Eigen::Vector3d a(0.3, -0.2, 0.9), b(-0.5, 0.7, 0.1);
  const Eigen::Vector3d via_ned = NeuFromNed<double>(NedFromNeu(a).cross(NedFromNeu(b)));
  EXPECT_TRUE(CrossN(a, b).isApprox(via_ned));
}

TEST(Frames, EnuNedConversionsAreNamedInverses) {
  const Eigen::Vector3d v(1, 2, 3);
  EXPECT_EQ(NeuFromEnu(EnuFromNeu(v)), v);
  EXPECT_EQ(NeuFromNed(NedFromNeu(v)), v);
  EXPECT_EQ(EnuFromNeu(v), Eigen::Vector3d(2, 1, 3));
  EXPECT_EQ(NedFromNeu(v), Eigen::Vector3d(1, 2, -3));
}

TEST(Frames, AxisRollRoundTripIsProperRotation) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> el(-1.5, 1.5), az(0.0, 2 * kPi), roll(0.0, 2 * kPi);
  for (int i = 0; i < 500; ++i) {
    const double e = el(rng), a = az(rng), r = roll(rng);
    const Eigen::Matrix3d R = RotationNedFromAxisRoll(e, a, r);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_TRUE((R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-12));
    EXPECT_TRUE(AxisN(R).isApprox(UnitNFromElAz(e, a), 1e-12));
    const AxisRoll back = AxisRollFromRotation(R);
    EXPECT_NEAR(back.el_rad, e, 1e-10);
    EXPECT_NEAR(WrapPi(back.az_rad - a), 0.0, 1e-10);
    EXPECT_NEAR(WrapPi(back.roll_rad - r), 0.0, 1e-10);
  }
}

TEST(Frames, ZeroRollPutsBodyYInVerticalPlaneTowardUp) {
  // Axis at 80 deg elevation toward azimuth 30 deg: with roll 0, body +y is in the vertical plane
  // through the axis, on the upper side (elevation 80 - 90 = -10 deg, azimuth 30 + 180 deg).
  const Eigen::Matrix3d R = RotationNedFromAxisRoll(DegToRad(80), DegToRad(30), 0.0);
  const ElAz y = ElAzFromN(NeuFromBody(R, Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(RadToDeg(y.el_rad), 10.0, 1e-9);
  EXPECT_NEAR(RadToDeg(y.az_rad), 210.0, 1e-9);
  // Roll +90 deg turns y right-handed about the (nearly vertical) axis, i.e. counterclockwise
  // seen from above: azimuth 210 -> 120 deg, horizontal.
  const Eigen::Matrix3d R90 = RotationNedFromAxisRoll(DegToRad(80), DegToRad(30), DegToRad(90));
  const ElAz y90 = ElAzFromN(NeuFromBody(R90, Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(RadToDeg(y90.el_rad), 0.0, 1e-9);
  EXPECT_NEAR(RadToDeg(y90.az_rad), 120.0, 1e-9);
}

TEST(Frames, VerticalAxisRollUsesNorthAndStaysFinite) {
  const Eigen::Matrix3d R = RotationNedFromAxisRoll(kPi / 2, 0.0, 0.25);
  EXPECT_TRUE(R.allFinite());
  EXPECT_NEAR(AxisRollFromRotation(R).roll_rad, 0.25, 1e-12);
}

TEST(Frames, InstrumentAxisFollowsSection131) {
  // A09.209-1 (Figure 1): lunar sensor lambda 90, mu 0 is body +y; Y magnetometer mu 225.
  EXPECT_TRUE(InstrumentAxisB(kPi / 2, 0.0).isApprox(Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d ymag = InstrumentAxisB(kPi / 2, DegToRad(225));
  const Eigen::Vector3d zmag = InstrumentAxisB(kPi / 2, DegToRad(315));
  EXPECT_NEAR(ymag.dot(zmag), 0.0, 1e-12);
  // X, Y, Z magnetometers form a right-handed triad.
  EXPECT_TRUE(Eigen::Vector3d::UnitX().cross(ymag).isApprox(zmag, 1e-12));
  // The photometer 5 deg toward the nose (lambda 85).
  EXPECT_NEAR(InstrumentAxisB(DegToRad(85), 0.0)(0), std::cos(DegToRad(85)), 1e-15);
}

TEST(Frames, RotationAboutIsRightHanded) {
  const Eigen::Matrix3d R = RotationAbout<double>(Eigen::Vector3d::UnitZ(), kPi / 2);
  EXPECT_TRUE((R * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-15));
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  const Eigen::Matrix3d Ra = RotationAbout<double>(axis, 0.7);
  EXPECT_TRUE(Ra.isApprox(Eigen::AngleAxisd(0.7, axis).toRotationMatrix(), 1e-14));
}

TEST(Frames, LocalVerticalTiltsBetweenLauncherAndDownrange) {
  const Geodetic launcher{DegToRad(32.38), DegToRad(-106.48), 1200.0};
  const Geodetic here{DegToRad(33.38), DegToRad(-106.48), 100e3};
  // "Up" at a point 1 deg further north leans about 1 deg north in the launcher's frame.
  const Eigen::Vector3d up_here = NeuAtLauncherFromNeuAt(launcher, here, Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(RadToDeg(std::atan2(up_here(0), up_here(2))), 1.0, 0.01);
  const Eigen::Vector3d pos = LocalNeuFromGeodetic(launcher, here);
  const Geodetic back = GeodeticFromLocalNeu(launcher, pos);
  EXPECT_NEAR(back.lat_rad, here.lat_rad, 1e-12);
  EXPECT_NEAR(back.lon_rad, here.lon_rad, 1e-12);
  EXPECT_NEAR(back.alt_m, here.alt_m, 1e-6);
}

}  // namespace
}  // namespace spinaxis
