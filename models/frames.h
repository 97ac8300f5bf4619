// \brief Frames, rotations and angle conventions of spinaxis: the one place they are defined.
//
// Frames (suffix on every vector and rotation name):
//   _N    local north, east, up at the launcher (the report's e_theta_c, e_phi_c, e_r_c). This is
//         the frame of every vector in files and of elevation/azimuth. NOTE: as an ordered triad
//         (N, E, U) it is LEFT-handed (N x E = -U physically), so
//           - a physical cross product of two vectors given in _N components is
//             CrossN(a, b) = -(a.cross(b)) (the report's Eqs. 3.2 use exactly this);
//           - no proper rotation maps body axes to _N components.
//         Rotations are therefore kept in the right-handed _NED frame below, and vectors are
//         converted at the edge with NeuFromNed / NedFromNeu.
//   _NED  local north, east, down at the launcher: right-handed. Attitude is R_NED_B (a proper
//         rotation, body components -> NED components) or q_NED_B (Eigen quaternion; in files
//         written scalar first as qw,qx,qy,qz).
//   _ENU  local east, north, up (what GeographicLib returns). Converted only by NeuFromEnu /
//         EnuFromNeu below.
//   _B    body: x along the rocket axis toward the nose, y toward the instrument azimuth mu = 0
//         (the lunar sensor on A09.209-1), z = x cross y (right-handed).
//
// Angles: radians inside the code, degrees only in files and on screen (convert at the edge).
//   elevation el: positive up from the horizontal plane, [-pi/2, pi/2].
//   azimuth az: from true north, positive toward east, wrapped to [0, 2 pi).
//   instrument mounting (section 1.3.1): lambda = angle from the rocket axis, mu = azimuth about
//   the axis from body +y toward body +z; the axis is (cos l, sin l cos mu, sin l sin mu)_B.
//   roll: angle about the rocket axis (right-handed about +x_B) from the vertical plane through
//   the axis (the reference direction is the component of "up" perpendicular to the axis) to
//   body +y. When the axis is within 1e-9 rad of vertical, "north" replaces "up" as reference.
#pragma once

#include <cmath>
#include <numbers>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace spinaxis {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

inline double DegToRad(double deg) { return deg * kDegToRad; }
inline double RadToDeg(double rad) { return rad * kRadToDeg; }

/// Wrap an angle [rad] to [0, 2 pi).
inline double WrapTwoPi(double angle_rad) {
  double a = std::fmod(angle_rad, 2.0 * kPi);
  if (a < 0.0) a += 2.0 * kPi;
  if (a >= 2.0 * kPi) a = 0.0;
  return a;
}

/// Wrap an angle [rad] to [-pi, pi).
inline double WrapPi(double angle_rad) { return WrapTwoPi(angle_rad + kPi) - kPi; }

/// Geodetic position on the WGS84 ellipsoid.
struct Geodetic {
  double lat_rad = 0.0;  ///< geodetic latitude [rad], + north
  double lon_rad = 0.0;  ///< longitude [rad], + east
  double alt_m = 0.0;    ///< height above the WGS84 ellipsoid [m]
};

/// Elevation and azimuth of a direction.
struct ElAz {
  double el_rad = 0.0;  ///< elevation [rad], + up
  double az_rad = 0.0;  ///< azimuth [rad] from north, + east, in [0, 2 pi)
};

// ---- The named conversions between local frames (the only place they happen). ----

/// NED components -> NEU components (negate the vertical).
template <typename T>
Eigen::Matrix<T, 3, 1> NeuFromNed(const Eigen::Matrix<T, 3, 1>& v_NED) {
  return Eigen::Matrix<T, 3, 1>(v_NED(0), v_NED(1), -v_NED(2));
}
/// NEU components -> NED components.
template <typename T>
Eigen::Matrix<T, 3, 1> NedFromNeu(const Eigen::Matrix<T, 3, 1>& v_N) {
  return Eigen::Matrix<T, 3, 1>(v_N(0), v_N(1), -v_N(2));
}
/// ENU components (GeographicLib) -> NEU components (swap the horizontal pair).
template <typename T>
Eigen::Matrix<T, 3, 1> NeuFromEnu(const Eigen::Matrix<T, 3, 1>& v_ENU) {
  return Eigen::Matrix<T, 3, 1>(v_ENU(1), v_ENU(0), v_ENU(2));
}
/// NEU components -> ENU components.
template <typename T>
Eigen::Matrix<T, 3, 1> EnuFromNeu(const Eigen::Matrix<T, 3, 1>& v_N) {
  return Eigen::Matrix<T, 3, 1>(v_N(1), v_N(0), v_N(2));
}

/// Physical cross product a x b of two vectors given in (left-handed) NEU components.
template <typename T>
Eigen::Matrix<T, 3, 1> CrossN(const Eigen::Matrix<T, 3, 1>& a_N, const Eigen::Matrix<T, 3, 1>& b_N) {
  return -a_N.cross(b_N);
}

// ---- Elevation / azimuth. ----

/// Unit vector in NEU components of the direction at elevation el [rad], azimuth az [rad]:
/// (cos el cos az, cos el sin az, sin el), the report's form (e.g. Eq. 3.3-4).
template <typename T>
Eigen::Matrix<T, 3, 1> UnitNFromElAz(const T& el_rad, const T& az_rad) {
  using std::cos;
  using std::sin;
  return Eigen::Matrix<T, 3, 1>(cos(el_rad) * cos(az_rad), cos(el_rad) * sin(az_rad), sin(el_rad));
}

/// Elevation and azimuth of a (not necessarily unit, nonzero) vector in NEU components.
/// Azimuth is 0 for a vertical vector.
inline ElAz ElAzFromN(const Eigen::Vector3d& v_N) {
  ElAz out;
  const double horizontal = std::hypot(v_N(0), v_N(1));
  out.el_rad = std::atan2(v_N(2), horizontal);
  out.az_rad = horizontal > 0.0 ? WrapTwoPi(std::atan2(v_N(1), v_N(0))) : 0.0;
  return out;
}

// ---- Body frame and instruments. ----

/// Axis of an instrument mounted at lambda [rad] from the rocket axis and azimuth mu [rad] about
/// it, in body components (section 1.3.1).
template <typename T>
Eigen::Matrix<T, 3, 1> InstrumentAxisB(const T& lambda_rad, const T& mu_rad) {
  using std::cos;
  using std::sin;
  return Eigen::Matrix<T, 3, 1>(cos(lambda_rad), sin(lambda_rad) * cos(mu_rad),
                                sin(lambda_rad) * sin(mu_rad));
}

/// Rocket axis (body +x) in NEU components for an attitude R_NED_B.
inline Eigen::Vector3d AxisN(const Eigen::Matrix3d& R_NED_B) {
  return NeuFromNed<double>(R_NED_B.col(0));
}

/// A body vector expressed in NEU components.
inline Eigen::Vector3d NeuFromBody(const Eigen::Matrix3d& R_NED_B, const Eigen::Vector3d& v_B) {
  return NeuFromNed<double>(R_NED_B * v_B);
}

/// A NEU vector expressed in body components.
inline Eigen::Vector3d BodyFromNeu(const Eigen::Matrix3d& R_NED_B, const Eigen::Vector3d& v_N) {
  return R_NED_B.transpose() * NedFromNeu<double>(v_N);
}

/// Attitude from the axis elevation/azimuth and the roll [rad] (convention in the file header).
Eigen::Matrix3d RotationNedFromAxisRoll(double axis_el_rad, double axis_az_rad, double roll_rad);

/// Inverse of RotationNedFromAxisRoll: axis elevation/azimuth and roll [rad] of R_NED_B.
struct AxisRoll {
  double el_rad = 0.0;    ///< axis elevation [rad]
  double az_rad = 0.0;    ///< axis azimuth [rad], [0, 2 pi)
  double roll_rad = 0.0;  ///< roll [rad], [0, 2 pi)
};
AxisRoll AxisRollFromRotation(const Eigen::Matrix3d& R_NED_B);

/// Rotation matrix of angle [rad] about a unit axis, right-handed, for vectors in a
/// right-handed frame (NED or body). Do not apply it to NEU components.
template <typename T>
Eigen::Matrix<T, 3, 3> RotationAbout(const Eigen::Matrix<T, 3, 1>& unit_axis, const T& angle_rad) {
  using std::cos;
  using std::sin;
  const T c = cos(angle_rad), s = sin(angle_rad), one_c = T(1) - c;
  const T x = unit_axis(0), y = unit_axis(1), z = unit_axis(2);
  Eigen::Matrix<T, 3, 3> R;
  R << c + x * x * one_c, x * y * one_c - z * s, x * z * one_c + y * s,  //
      y * x * one_c + z * s, c + y * y * one_c, y * z * one_c - x * s,   //
      z * x * one_c - y * s, z * y * one_c + x * s, c + z * z * one_c;
  return R;
}

// ---- Earth-fixed geometry (WGS84). ----

/// Rotation taking ENU components at a geodetic point to ECEF components.
Eigen::Matrix3d EcefFromEnuRotation(double lat_rad, double lon_rad);

/// ECEF position [m] of a geodetic point (WGS84).
Eigen::Vector3d EcefFromGeodetic(const Geodetic& p);

/// Re-express a vector given in the NEU frame at `here` in the NEU frame at `launcher`
/// (the local verticals differ by the angle between the two points, about 1 deg per 111 km).
Eigen::Vector3d NeuAtLauncherFromNeuAt(const Geodetic& launcher, const Geodetic& here,
                                       const Eigen::Vector3d& v_N_here);

/// Position of `p` in the launcher's NEU frame [m] (north, east, up from the launcher).
Eigen::Vector3d LocalNeuFromGeodetic(const Geodetic& launcher, const Geodetic& p);

/// Inverse of LocalNeuFromGeodetic: the geodetic point at launcher-NEU position [m].
Geodetic GeodeticFromLocalNeu(const Geodetic& launcher, const Eigen::Vector3d& position_N_m);

}  // namespace spinaxis
