// \brief The Moon (ERFA): topocentric direction, distance and phase; tabulated ephemeris.
#include "models/moon.h"

#include <erfa.h>
#include <erfam.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kAuKm = ERFA_DAU / 1000.0;  // astronomical unit [km]

Eigen::Vector3d FromArray(const double v[3]) { return Eigen::Vector3d(v[0], v[1], v[2]); }

Eigen::Matrix3d FromArray(const double m[3][3]) {
  Eigen::Matrix3d out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out(i, j) = m[i][j];
  return out;
}

// Angle between two nonzero vectors [rad], robust near 0 and pi.
double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

Eigen::Vector3d MoonGcrsKm(const TwoPartJd& tt) {
  double pv[2][3];
  eraMoon98(tt.jd1, tt.jd2, pv);
  return FromArray(pv[0]) * kAuKm;
}

Eigen::Vector3d SunGcrsKm(const TwoPartJd& tt) {
  double pvh[2][3], pvb[2][3];
  eraEpv00(tt.jd1, tt.jd2, pvh, pvb);  // status +1 outside 1900-2100: still usable, accepted
  return -FromArray(pvh[0]) * kAuKm;
}

Eigen::Matrix3d EcefFromGcrsRotation(const UtcEpoch& utc, double dut1_s) {
  const TwoPartJd tt = TtFromUtc(utc);
  const TwoPartJd ut1 = Ut1FromUtc(utc, dut1_s);
  double rc2t[3][3];
  eraC2t06a(tt.jd1, tt.jd2, ut1.jd1, ut1.jd2, 0.0, 0.0, rc2t);
  return FromArray(rc2t);
}

EclipticCoordinates MoonEclipticOfDate(const TwoPartJd& tt) {
  double rm[3][3];
  eraEcm06(tt.jd1, tt.jd2, rm);  // GCRS (ICRS axes) -> mean ecliptic and equinox of date
  const Eigen::Vector3d ecl = FromArray(rm) * MoonGcrsKm(tt);
  EclipticCoordinates out;
  out.distance_km = ecl.norm();
  out.lon_rad = WrapTwoPi(std::atan2(ecl(1), ecl(0)));
  out.lat_rad = std::atan2(ecl(2), std::hypot(ecl(0), ecl(1)));
  return out;
}

MoonObservation ObserveMoonFromEcef(const Eigen::Vector3d& moon_ecef_km,
                                    const Eigen::Vector3d& sun_ecef_km, const Geodetic& observer) {
  const Eigen::Vector3d observer_ecef_km = EcefFromGeodetic(observer) / 1000.0;
  const Eigen::Vector3d topo_ecef_km = moon_ecef_km - observer_ecef_km;
  const Eigen::Vector3d topo_enu_km =
      EcefFromEnuRotation(observer.lat_rad, observer.lon_rad).transpose() * topo_ecef_km;
  MoonObservation out;
  out.distance_km = topo_enu_km.norm();
  out.geocentric_distance_km = moon_ecef_km.norm();
  out.direction_N = NeuFromEnu<double>(topo_enu_km) / out.distance_km;
  const ElAz elaz = ElAzFromN(out.direction_N);
  out.el_rad = elaz.el_rad;
  out.az_rad = elaz.az_rad;
  // Phase angle at the Moon between the Sun and the observer (a photometer sees this disc).
  out.phase_angle_rad = AngleBetween(sun_ecef_km - moon_ecef_km, -topo_ecef_km);
  out.illuminated_fraction = 0.5 * (1.0 + std::cos(out.phase_angle_rad));
  return out;
}

MoonObservation ObserveMoon(const UtcEpoch& utc, double dut1_s, const Geodetic& observer) {
  const Eigen::Matrix3d R_ecef_gcrs = EcefFromGcrsRotation(utc, dut1_s);
  const TwoPartJd tt = TtFromUtc(utc);
  return ObserveMoonFromEcef(R_ecef_gcrs * MoonGcrsKm(tt), R_ecef_gcrs * SunGcrsKm(tt), observer);
}

// ---- MoonEphemeris ----

MoonEphemeris::MoonEphemeris(const UtcEpoch& epoch, double dut1_s, double t_begin_s, double t_end_s,
                             double step_s)
    : epoch_(epoch), t_begin_s_(t_begin_s), t_end_s_(t_end_s), step_s_(step_s) {
  if (!std::isfinite(t_begin_s) || !std::isfinite(t_end_s) || !(t_end_s >= t_begin_s)) {
    throw InputError("MoonEphemeris: the time span [" + std::to_string(t_begin_s) + ", " +
                     std::to_string(t_end_s) + "] s is empty or not finite");
  }
  if (!std::isfinite(step_s) || !(step_s > 0.0) || step_s > 3600.0) {
    throw InputError("MoonEphemeris: step " + std::to_string(step_s) + " s is outside (0, 3600] s");
  }
  const double intervals = std::ceil((t_end_s - t_begin_s) / step_s);
  if (intervals > 1e6) {
    throw InputError("MoonEphemeris: " + std::to_string(intervals) +
                     " nodes requested; use a larger step or a shorter span");
  }
  // Nodes t_begin - step .. t_begin + (n + 1) step so that every t in the span has two nodes on
  // each side (a centred cubic).
  const int nodes = std::max(static_cast<int>(intervals), 1) + 3;
  moon_ecef_km_.reserve(nodes);
  sun_ecef_km_.reserve(nodes);
  for (int i = 0; i < nodes; ++i) {
    const UtcEpoch utc = AddSeconds(epoch, t_begin_s + (i - 1) * step_s);
    const Eigen::Matrix3d R_ecef_gcrs = EcefFromGcrsRotation(utc, dut1_s);
    const TwoPartJd tt = TtFromUtc(utc);
    moon_ecef_km_.push_back(R_ecef_gcrs * MoonGcrsKm(tt));
    sun_ecef_km_.push_back(R_ecef_gcrs * SunGcrsKm(tt));
  }
}

void MoonEphemeris::Weights(double t_s, int* k, double w[4]) const {
  if (!std::isfinite(t_s) || t_s < t_begin_s_ || t_s > t_end_s_) {
    throw InputError("MoonEphemeris: time " + std::to_string(t_s) +
                     " s after the epoch is outside the tabulated span [" +
                     std::to_string(t_begin_s_) + ", " + std::to_string(t_end_s_) + "] s");
  }
  const double x = (t_s - t_begin_s_) / step_s_;  // node index offset by 1
  const int last_k = static_cast<int>(moon_ecef_km_.size()) - 3;
  *k = std::clamp(static_cast<int>(std::floor(x)) + 1, 1, last_k);
  const double u = x + 1.0 - *k;  // position in [node k, node k+1], nodes at -1, 0, 1, 2
  w[0] = -u * (u - 1.0) * (u - 2.0) / 6.0;
  w[1] = (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0;
  w[2] = -(u + 1.0) * u * (u - 2.0) / 2.0;
  w[3] = (u + 1.0) * u * (u - 1.0) / 6.0;
}

Eigen::Vector3d MoonEphemeris::MoonEcefKm(double t_s) const {
  int k = 0;
  double w[4];
  Weights(t_s, &k, w);
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int j = 0; j < 4; ++j) out += w[j] * moon_ecef_km_[k - 1 + j];
  return out;
}

MoonObservation MoonEphemeris::Observe(double t_s, const Geodetic& observer) const {
  int k = 0;
  double w[4];
  Weights(t_s, &k, w);
  Eigen::Vector3d moon = Eigen::Vector3d::Zero(), sun = Eigen::Vector3d::Zero();
  for (int j = 0; j < 4; ++j) {
    moon += w[j] * moon_ecef_km_[k - 1 + j];
    sun += w[j] * sun_ecef_km_[k - 1 + j];
  }
  return ObserveMoonFromEcef(moon, sun, observer);
}

}  // namespace spinaxis
