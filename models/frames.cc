// \brief Frames and rotations (conventions in frames.h).
#include "models/frames.h"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>

namespace spinaxis {
namespace {

// Reference direction for roll, perpendicular to the unit axis x (NED components): the part of
// "up" perpendicular to x, or of "north" when the axis is vertical within 1e-9 rad.
Eigen::Vector3d RollReferenceNed(const Eigen::Vector3d& x_NED) {
  const Eigen::Vector3d up_NED(0.0, 0.0, -1.0);
  Eigen::Vector3d r0 = up_NED - up_NED.dot(x_NED) * x_NED;
  if (r0.norm() < 1e-9) {
    const Eigen::Vector3d north_NED(1.0, 0.0, 0.0);
    r0 = north_NED - north_NED.dot(x_NED) * x_NED;
  }
  return r0.normalized();
}

}  // namespace

Eigen::Matrix3d RotationNedFromAxisRoll(double axis_el_rad, double axis_az_rad, double roll_rad) {
  const Eigen::Vector3d x_NED = NedFromNeu<double>(UnitNFromElAz(axis_el_rad, axis_az_rad));
  const Eigen::Vector3d r0 = RollReferenceNed(x_NED);
  const Eigen::Vector3d y_NED = std::cos(roll_rad) * r0 + std::sin(roll_rad) * x_NED.cross(r0);
  Eigen::Matrix3d R_NED_B;
  R_NED_B.col(0) = x_NED;
  R_NED_B.col(1) = y_NED;
  R_NED_B.col(2) = x_NED.cross(y_NED);
  return R_NED_B;
}

AxisRoll AxisRollFromRotation(const Eigen::Matrix3d& R_NED_B) {
  const Eigen::Vector3d x_NED = R_NED_B.col(0).normalized();
  const ElAz elaz = ElAzFromN(NeuFromNed<double>(x_NED));
  const Eigen::Vector3d r0 = RollReferenceNed(x_NED);
  const Eigen::Vector3d y_NED = R_NED_B.col(1);
  AxisRoll out;
  out.el_rad = elaz.el_rad;
  out.az_rad = elaz.az_rad;
  out.roll_rad = WrapTwoPi(std::atan2(y_NED.dot(x_NED.cross(r0)), y_NED.dot(r0)));
  return out;
}

Eigen::Matrix3d EcefFromEnuRotation(double lat_rad, double lon_rad) {
  const double sl = std::sin(lat_rad), cl = std::cos(lat_rad);
  const double so = std::sin(lon_rad), co = std::cos(lon_rad);
  Eigen::Matrix3d M;
  // Columns: east, north, up unit vectors in ECEF.
  M << -so, -sl * co, cl * co,  //
      co, -sl * so, cl * so,    //
      0.0, cl, sl;
  return M;
}

Eigen::Vector3d EcefFromGeodetic(const Geodetic& p) {
  double X = 0, Y = 0, Z = 0;
  GeographicLib::Geocentric::WGS84().Forward(RadToDeg(p.lat_rad), RadToDeg(p.lon_rad), p.alt_m, X,
                                             Y, Z);
  return {X, Y, Z};
}

Eigen::Vector3d NeuAtLauncherFromNeuAt(const Geodetic& launcher, const Geodetic& here,
                                       const Eigen::Vector3d& v_N_here) {
  const Eigen::Vector3d v_ecef =
      EcefFromEnuRotation(here.lat_rad, here.lon_rad) * EnuFromNeu<double>(v_N_here);
  const Eigen::Vector3d v_enu_launcher =
      EcefFromEnuRotation(launcher.lat_rad, launcher.lon_rad).transpose() * v_ecef;
  return NeuFromEnu<double>(v_enu_launcher);
}

Eigen::Vector3d LocalNeuFromGeodetic(const Geodetic& launcher, const Geodetic& p) {
  const GeographicLib::LocalCartesian local(RadToDeg(launcher.lat_rad), RadToDeg(launcher.lon_rad),
                                            launcher.alt_m);
  double e = 0, n = 0, u = 0;
  local.Forward(RadToDeg(p.lat_rad), RadToDeg(p.lon_rad), p.alt_m, e, n, u);
  return NeuFromEnu<double>(Eigen::Vector3d(e, n, u));
}

Geodetic GeodeticFromLocalNeu(const Geodetic& launcher, const Eigen::Vector3d& position_N_m) {
  const GeographicLib::LocalCartesian local(RadToDeg(launcher.lat_rad), RadToDeg(launcher.lon_rad),
                                            launcher.alt_m);
  const Eigen::Vector3d enu = EnuFromNeu<double>(position_N_m);
  double lat = 0, lon = 0, h = 0;
  local.Reverse(enu(0), enu(1), enu(2), lat, lon, h);
  return Geodetic{DegToRad(lat), DegToRad(lon), h};
}

}  // namespace spinaxis
