// \brief The Moon (ERFA): topocentric direction, distance and phase for an observer on or above
// the Earth, plus a tabulated ephemeris for many times in one flight.
//
// Method: eraMoon98 (TT) gives the geometric geocentric Moon in the GCRS; eraC2t06a (TT, UT1,
// polar motion xp = yp = 0) rotates it to the ITRS (= ECEF, WGS84 axes to well under 1"); the
// observer's ECEF position (WGS84, frames.h EcefFromGeodetic) is subtracted and the result is
// expressed in the observer's local NEU frame. No refraction (airless), no light-time or
// aberration: together they move the Moon by the Moon-observer relative velocity times the light
// time (about 1 km/s * 1.3 s, i.e. < 1 arcsec), far below the sensors' resolution. eraMoon98 (a
// truncated ELP/MPP02) is good to ~4 arcsec RMS (max ~18 arcsec) in longitude and ~11 km in
// distance against JPL DE404 over 1960-2025 (SOFA/ERFA notes).
//
// Cost (measured on this machine, Release): one ObserveMoon call is about 76 us, almost all in
// eraC2t06a (precession-nutation IAU 2006/2000A). MoonEphemeris tabulates the Moon and Sun in ECEF
// once per node (default every 60 s; ~80 us per node, 1.7 ms for a 1100 s flight) and then
// costs about 0.25 us per observation (one EcefFromGeodetic and a cubic interpolation),
// agreeing with ObserveMoon to ~2e-12 rad.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "models/frames.h"
#include "models/time.h"

namespace spinaxis {

/// The Moon seen by one observer at one time.
struct MoonObservation {
  Eigen::Vector3d direction_N = Eigen::Vector3d::Zero();  ///< unit vector to the Moon, NEU
                                                          ///< components at the OBSERVER (not
                                                          ///< the launcher), topocentric
  double el_rad = 0.0;                                    ///< topocentric elevation [rad], airless
  double az_rad = 0.0;                  ///< topocentric azimuth [rad] from north, + east, [0, 2 pi)
  double distance_km = 0.0;             ///< observer-to-Moon-centre distance [km]
  double geocentric_distance_km = 0.0;  ///< Earth-centre-to-Moon-centre distance [km]
  double illuminated_fraction = 0.0;    ///< fraction of the disc lit as seen by the observer, 0..1
  double phase_angle_rad = 0.0;  ///< Sun-Moon-observer angle at the Moon [rad], 0 = full Moon
};

/// Geocentric geometric Moon position [km] in the GCRS at TT (eraMoon98).
Eigen::Vector3d MoonGcrsKm(const TwoPartJd& tt);

/// Geocentric Sun position [km] in the GCRS at TT (minus eraEpv00's heliocentric Earth; the
/// BCRS/GCRS difference is negligible here).
Eigen::Vector3d SunGcrsKm(const TwoPartJd& tt);

/// Celestial (GCRS) to terrestrial (ITRS = ECEF) rotation at a UTC epoch with DUT1 = UT1 - UTC
/// [s], polar motion neglected (eraC2t06a). Throws InputError for an invalid epoch or |DUT1| > 1 s.
Eigen::Matrix3d EcefFromGcrsRotation(const UtcEpoch& utc, double dut1_s);

/// Ecliptic coordinates.
struct EclipticCoordinates {
  double lon_rad = 0.0;      ///< ecliptic longitude [rad], [0, 2 pi)
  double lat_rad = 0.0;      ///< ecliptic latitude [rad]
  double distance_km = 0.0;  ///< [km]
};

/// Geocentric geometric Moon in ecliptic coordinates referred to the MEAN ecliptic and MEAN
/// equinox of date (eraMoon98 rotated by eraEcm06). For the apparent longitude (as in almanacs
/// and Meeus) add the nutation in longitude (eraNut06a dpsi, up to +-17 arcsec).
EclipticCoordinates MoonEclipticOfDate(const TwoPartJd& tt);

/// The Moon seen from `observer` given the geocentric Moon and Sun in ECEF [km]. The shared
/// geometry of ObserveMoon and MoonEphemeris::Observe.
MoonObservation ObserveMoonFromEcef(const Eigen::Vector3d& moon_ecef_km,
                                    const Eigen::Vector3d& sun_ecef_km, const Geodetic& observer);

/// The Moon seen from `observer` at UTC epoch `utc` with DUT1 = UT1 - UTC [s] (about 76 us per
/// call). Throws InputError for an invalid epoch or |DUT1| > 1 s.
MoonObservation ObserveMoon(const UtcEpoch& utc, double dut1_s, const Geodetic& observer);

/// Cheap Moon for many times in one flight: the geocentric Moon and Sun in ECEF are tabulated on
/// a uniform grid of times and interpolated with 4-point (cubic) Lagrange polynomials; the
/// observer position is applied per call. The ECEF Moon turns with the Earth (omega = 7.3e-5
/// rad/s), so the direction error is about 0.02 (omega h)^4 rad: ~2e-12 rad measured with the
/// default 60 s step, ~1e-7 rad with 600 s, ~2e-5 rad with 3600 s.
/// Times are SI seconds after `epoch`, as elsewhere in spinaxis. A leap second inside the span is
/// handled by the time scales, but DUT1 is taken constant over the span.
class MoonEphemeris {
 public:
  /// Tabulate for t in [t_begin_s, t_end_s] seconds after `epoch` (UTC), DUT1 [s], node spacing
  /// step_s [s] (0 < step_s <= 3600). Throws InputError for an empty or non-finite span, a bad
  /// step, more than 1e6 nodes, or an invalid epoch / DUT1.
  MoonEphemeris(const UtcEpoch& epoch, double dut1_s, double t_begin_s, double t_end_s,
                double step_s = 60.0);

  /// The Moon seen from `observer` at t_s seconds after the epoch. Throws InputError when t_s is
  /// outside [t_begin_s, t_end_s].
  MoonObservation Observe(double t_s, const Geodetic& observer) const;

  /// Interpolated geocentric Moon [km] in ECEF at t_s. Throws InputError outside the span.
  Eigen::Vector3d MoonEcefKm(double t_s) const;

  double t_begin_s() const { return t_begin_s_; }  ///< [s] after the epoch
  double t_end_s() const { return t_end_s_; }      ///< [s] after the epoch
  const UtcEpoch& epoch() const { return epoch_; }

 private:
  // Node index k and Lagrange weights w[0..3] for nodes k-1..k+2.
  void Weights(double t_s, int* k, double w[4]) const;

  UtcEpoch epoch_;
  double t_begin_s_ = 0.0, t_end_s_ = 0.0, step_s_ = 60.0;
  std::vector<Eigen::Vector3d> moon_ecef_km_;  // node i at t_begin_s + (i - 1) * step_s
  std::vector<Eigen::Vector3d> sun_ecef_km_;
};

}  // namespace spinaxis
