// \brief Tests of models/moon.h against Meeus, a 1973 White Sands sighting, parallax and phases.
#include "models/moon.h"

#include <erfa.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "models/errors.h"
#include "models/frames.h"
#include "models/time.h"

namespace spinaxis {
namespace {

constexpr double kEarthEquatorialRadiusKm = 6378.137;

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

Geodetic Wsmr() { return Geodetic{DegToRad(32.38), DegToRad(-106.48), 1200.0}; }

// Geocentric Moon in ECEF [km] at a UTC epoch, DUT1 = 0.
Eigen::Vector3d MoonEcef(const UtcEpoch& utc) {
  return EcefFromGcrsRotation(utc, 0.0) * MoonGcrsKm(TtFromUtc(utc));
}

// Unit direction in ECEF components of a NEU direction at `where`.
Eigen::Vector3d EcefFromNeuDirection(const Geodetic& where, const Eigen::Vector3d& v_N) {
  return EcefFromEnuRotation(where.lat_rad, where.lon_rad) * EnuFromNeu<double>(v_N);
}

TEST(Moon, MeeusExample47a) {
  // Meeus, Astronomical Algorithms (2nd ed.), example 47.a: 1992 April 12, 0h TD.
  // Meeus's lambda = 133.162655 deg is referred to the mean equinox of date BEFORE nutation; he
  // then adds Delta psi = +0.004610 deg for the apparent lambda = 133.167265 deg. beta = -3.229126
  // deg, Delta = 368409.7 km.
  const TwoPartJd tt{2448724.5, 0.0};
  const EclipticCoordinates ecl = MoonEclipticOfDate(tt);
  EXPECT_NEAR(RadToDeg(ecl.lon_rad), 133.162655, 0.002);
  EXPECT_NEAR(RadToDeg(ecl.lat_rad), -3.229126, 0.002);
  EXPECT_NEAR(ecl.distance_km, 368409.7, 1.0);
  // Apparent longitude: add the nutation in longitude (IAU 2000A via eraNut06a).
  double dpsi_rad = 0.0, deps_rad = 0.0;
  eraNut06a(tt.jd1, tt.jd2, &dpsi_rad, &deps_rad);
  EXPECT_NEAR(RadToDeg(dpsi_rad), 0.004610, 0.00002);
  EXPECT_NEAR(RadToDeg(ecl.lon_rad + dpsi_rad), 133.167265, 0.002);
  // The GCRS vector has the same length.
  EXPECT_NEAR(MoonGcrsKm(tt).norm(), 368409.7, 1.0);
}

TEST(Moon, WhiteSandsAtLaunch) {
  // 1973-04-16 11:06 UTC from WSMR (32.38 N, 106.48 W, 1200 m), airless, DUT1 = 0:
  // azimuth 252.978 deg, elevation 6.887 deg (DESIGN.md: low in the WSW, setting, 99% full).
  const MoonObservation m = ObserveMoon(ParseIso8601Utc("1973-04-16T11:06:00Z"), 0.0, Wsmr());
  EXPECT_NEAR(RadToDeg(m.az_rad), 252.978, 0.01);
  EXPECT_NEAR(RadToDeg(m.el_rad), 6.887, 0.01);
  EXPECT_NEAR(m.direction_N.norm(), 1.0, 1e-12);
  EXPECT_TRUE(m.direction_N.isApprox(UnitNFromElAz(m.el_rad, m.az_rad), 1e-12));
  // Moon near 393700 km (geocentric) on this date; topocentric is shorter (Moon above horizon).
  EXPECT_NEAR(m.geocentric_distance_km, 393700.0, 500.0);
  EXPECT_LT(m.distance_km, m.geocentric_distance_km);
  // Setting: the elevation decreases a minute later.
  const MoonObservation later = ObserveMoon(ParseIso8601Utc("1973-04-16T11:07:00Z"), 0.0, Wsmr());
  EXPECT_LT(later.el_rad, m.el_rad);
  EXPECT_NEAR(RadToDeg(m.el_rad - later.el_rad), 0.2, 0.1);  // ~ 15 deg/h * cos(lat) slant
}

TEST(Moon, Dut1RotatesTheSkyWithTheEarth) {
  // One second of UT1 is 15 arcsec of Earth rotation: the Moon's direction moves by
  // about 15" * cos(declination) (declination ~ -13 deg here).
  const UtcEpoch utc = ParseIso8601Utc("1973-04-16T11:06:00Z");
  const MoonObservation a = ObserveMoon(utc, 0.0, Wsmr());
  const MoonObservation b = ObserveMoon(utc, 0.5, Wsmr());
  const double moved_arcsec = RadToDeg(Angle(a.direction_N, b.direction_N)) * 3600.0;
  EXPECT_NEAR(moved_arcsec, 7.5 * std::cos(DegToRad(13.0)), 0.6);
  EXPECT_THROW(ObserveMoon(utc, 2.0, Wsmr()), InputError);
}

TEST(Moon, HorizontalParallaxOnTheEquator) {
  const UtcEpoch utc = ParseIso8601Utc("2000-03-20T06:00:00Z");
  const Eigen::Vector3d moon_ecef = MoonEcef(utc);
  // Observer on the equator at the longitude where the geocentric Moon is on the horizon.
  const double lon = std::atan2(moon_ecef(1), moon_ecef(0)) + kPi / 2;
  const Geodetic observer{0.0, WrapPi(lon), 0.0};
  const MoonObservation m = ObserveMoon(utc, 0.0, observer);
  const double d = m.geocentric_distance_km;
  const double parallax = Angle(moon_ecef, EcefFromNeuDirection(observer, m.direction_N));
  EXPECT_NEAR(RadToDeg(parallax), RadToDeg(std::asin(kEarthEquatorialRadiusKm / d)), 0.02);
  EXPECT_NEAR(RadToDeg(parallax), 0.95, 0.07);  // 0.90 .. 1.0 deg over perigee..apogee
  // The Moon appears lower: topocentric elevation = -parallax (geocentric elevation 0).
  EXPECT_NEAR(m.el_rad, -parallax, 1e-6);
}

TEST(Moon, TopocentricDistanceShrinksByRCosZenith) {
  const UtcEpoch utc = ParseIso8601Utc("2000-03-20T06:00:00Z");
  const Eigen::Vector3d moon_ecef = MoonEcef(utc);
  const double sub_lat = std::asin(moon_ecef(2) / moon_ecef.norm());
  const double sub_lon = std::atan2(moon_ecef(1), moon_ecef(0));
  // Sub-lunar point: the Moon at the zenith, distance = geocentric - r.
  {
    const Geodetic observer{sub_lat, sub_lon, 0.0};
    const MoonObservation m = ObserveMoon(utc, 0.0, observer);
    const double r = EcefFromGeodetic(observer).norm() / 1000.0;
    EXPECT_NEAR(m.distance_km, m.geocentric_distance_km - r, 0.5);
    EXPECT_GT(RadToDeg(m.el_rad), 89.0);
  }
  // Observers at geocentric zenith angles z: d_topo ~ d - r cos z (second order r^2 sin^2 z/2d).
  for (double z_deg : {20.0, 45.0, 70.0, 100.0, 150.0}) {
    SCOPED_TRACE(z_deg);
    // Walk z south from the sub-lunar point along its meridian (over the pole if needed).
    double lat = sub_lat - DegToRad(z_deg), lon = sub_lon;
    if (lat < -kPi / 2) {
      lat = -kPi - lat;
      lon = WrapPi(lon + kPi);
    }
    const Geodetic observer{lat, lon, 0.0};
    const Eigen::Vector3d obs_ecef_km = EcefFromGeodetic(observer) / 1000.0;
    const double r = obs_ecef_km.norm();
    const double z = Angle(obs_ecef_km, moon_ecef);
    const MoonObservation m = ObserveMoon(utc, 0.0, observer);
    const double second_order =
        r * r * std::sin(z) * std::sin(z) / (2.0 * m.geocentric_distance_km);
    EXPECT_NEAR(m.distance_km, m.geocentric_distance_km - r * std::cos(z) + second_order, 0.5);
  }
}

TEST(Moon, PhaseAtKnownDates) {
  // Launch day: about 98-99% lit (full Moon on 17 April 1973).
  EXPECT_GT(ObserveMoon(ParseIso8601Utc("1973-04-16T11:06:00Z"), 0.0, Wsmr()).illuminated_fraction,
            0.97);
  // New Moon 2000-01-06 18:14 UT.
  const Geodetic greenwich{DegToRad(51.48), 0.0, 0.0};
  EXPECT_LT(
      ObserveMoon(ParseIso8601Utc("2000-01-06T18:14:00Z"), 0.0, greenwich).illuminated_fraction,
      0.01);
  // First quarter 2000-01-14 13:34 UT: half lit (+- ~1 deg of parallax in phase angle).
  EXPECT_NEAR(
      ObserveMoon(ParseIso8601Utc("2000-01-14T13:34:00Z"), 0.0, greenwich).illuminated_fraction,
      0.5, 0.02);
  // Total lunar eclipse, greatest at 2000-01-21 04:44 UT: the Moon is in the Earth's shadow, the
  // phase angle is tiny (< 0.7 deg geocentric, plus up to ~1 deg of parallax).
  const MoonObservation eclipse =
      ObserveMoon(ParseIso8601Utc("2000-01-21T04:44:00Z"), 0.0, greenwich);
  EXPECT_LT(RadToDeg(eclipse.phase_angle_rad), 1.7);
  EXPECT_GT(eclipse.illuminated_fraction, 0.9997);
}

TEST(Moon, ObserverPositionShiftsDirectionByParallax) {
  const UtcEpoch utc = ParseIso8601Utc("1973-04-16T11:06:00Z");
  const Geodetic pad = Wsmr();
  // 100 km higher and 50 km (0.45 deg of latitude) north: a rocket near apogee.
  const Geodetic rocket{pad.lat_rad + 50.0 / 6371.0, pad.lon_rad, pad.alt_m + 100e3};
  const MoonObservation from_pad = ObserveMoon(utc, 0.0, pad);
  const MoonObservation from_rocket = ObserveMoon(utc, 0.0, rocket);
  // Compare in one frame (the pad's NEU).
  const Eigen::Vector3d rocket_dir_pad_N =
      NeuAtLauncherFromNeuAt(pad, rocket, from_rocket.direction_N);
  const double shift = Angle(from_pad.direction_N, rocket_dir_pad_N);
  // Expected: the displacement's component across the line of sight over the distance.
  const Eigen::Vector3d displacement_km =
      (EcefFromGeodetic(rocket) - EcefFromGeodetic(pad)) / 1000.0;
  const Eigen::Vector3d los = EcefFromNeuDirection(pad, from_pad.direction_N);
  const double expected = displacement_km.cross(los).norm() / from_pad.distance_km;
  EXPECT_GT(expected, 1e-4);  // ~0.016 deg: a real shift, not a rounding residue
  EXPECT_NEAR(shift, expected, 0.02 * expected);
  // The distance changes by minus the displacement along the line of sight (here the 100 km
  // climb toward a Moon 6.9 deg up is outweighed by the 50 km move away from it, to the north).
  EXPECT_NEAR(from_rocket.distance_km - from_pad.distance_km, -displacement_km.dot(los), 0.05);
  // The direction in the rocket's own NEU differs from the pad's mostly by the tilt of the local
  // vertical (0.45 deg about the east axis, ~0.15 deg for this Moon), several times the
  // parallax: the two NEU frames are not interchangeable.
  EXPECT_GT(Angle(from_pad.direction_N, from_rocket.direction_N), 5.0 * shift);
}

TEST(Moon, EphemerisAgreesWithDirectCall) {
  const UtcEpoch launch = ParseIso8601Utc("1973-04-16T11:04:40Z");
  const MoonEphemeris eph(launch, 0.1, -60.0, 900.0, 60.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> t(-60.0, 900.0), dlat(-1.0, 1.0), alt(0.0, 250e3);
  double worst_rad = 0.0;
  for (int i = 0; i < 60; ++i) {
    const double t_s = i == 0 ? -60.0 : (i == 1 ? 900.0 : t(rng));
    const Geodetic where{Wsmr().lat_rad + DegToRad(dlat(rng)), Wsmr().lon_rad + DegToRad(dlat(rng)),
                         alt(rng)};
    const MoonObservation a = eph.Observe(t_s, where);
    const MoonObservation b = ObserveMoon(AddSeconds(launch, t_s), 0.1, where);
    worst_rad = std::max(worst_rad, Angle(a.direction_N, b.direction_N));
    EXPECT_NEAR(a.distance_km, b.distance_km, 1e-3);
    EXPECT_NEAR(a.illuminated_fraction, b.illuminated_fraction, 1e-9);
    EXPECT_NEAR(a.phase_angle_rad, b.phase_angle_rad, 1e-8);
  }
  EXPECT_LT(worst_rad, 1e-6);
  // A coarse 10 min table is still good to 1e-6 rad over a 2 h span (error ~ 0.02 (omega h)^4).
  const MoonEphemeris coarse(launch, 0.0, 0.0, 7200.0, 600.0);
  for (double t_s : {0.0, 1234.5, 3600.0, 5000.0, 7200.0}) {
    const MoonObservation a = coarse.Observe(t_s, Wsmr());
    const MoonObservation b = ObserveMoon(AddSeconds(launch, t_s), 0.0, Wsmr());
    EXPECT_LT(Angle(a.direction_N, b.direction_N), 1e-6) << t_s;
  }
  // The interpolated ECEF Moon is the tabulated one at the nodes.
  // (Same DUT1 = 0.1 s: 0.1 s of Earth rotation is 2.8 km at the Moon.)
  const Eigen::Vector3d direct_ecef =
      EcefFromGcrsRotation(launch, 0.1) * MoonGcrsKm(TtFromUtc(launch));
  EXPECT_NEAR((eph.MoonEcefKm(0.0) - direct_ecef).norm(), 0.0, 1e-6);
  EXPECT_GT((eph.MoonEcefKm(0.0) - MoonEcef(launch)).norm(), 2.0);
}

TEST(Moon, EphemerisRejectsBadInput) {
  const UtcEpoch launch = ParseIso8601Utc("1973-04-16T11:04:40Z");
  const MoonEphemeris eph(launch, 0.0, 0.0, 600.0);
  EXPECT_THROW(eph.Observe(-0.5, Wsmr()), InputError);
  EXPECT_THROW(eph.Observe(600.5, Wsmr()), InputError);
  EXPECT_THROW(eph.Observe(std::nan(""), Wsmr()), InputError);
  EXPECT_NO_THROW(eph.Observe(600.0, Wsmr()));
  EXPECT_THROW(MoonEphemeris(launch, 0.0, 10.0, 0.0), InputError);
  EXPECT_THROW(MoonEphemeris(launch, 0.0, 0.0, 10.0, 0.0), InputError);
  EXPECT_THROW(MoonEphemeris(launch, 0.0, 0.0, 10.0, -5.0), InputError);
  EXPECT_THROW(MoonEphemeris(launch, 5.0, 0.0, 10.0), InputError);
  // A zero-length span is allowed and exact at its one time.
  const MoonEphemeris point(launch, 0.0, 5.0, 5.0);
  EXPECT_LT(Angle(point.Observe(5.0, Wsmr()).direction_N,
                  ObserveMoon(AddSeconds(launch, 5.0), 0.0, Wsmr()).direction_N),
            1e-9);
}

}  // namespace
}  // namespace spinaxis
