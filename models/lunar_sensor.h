// \brief Lunar sensor (section 2.1): readout geometry (templated), angle reading, readout-time finder.
//
// Geometry, in body components (frames.h), for a sensor mounted at lambda from the rocket axis and
// azimuth mu about it (A09.209-1: lambda = 90 deg, mu = 0, Figure 1):
//   x_B      = (1, 0, 0)                           rocket axis (nose)
//   u_B      = InstrumentAxisB(lambda, mu)         sensor axis
//   up_B     = (0, cos mu, sin mu)                 unit part of u perpendicular to x (lambda in (0, pi))
//   n_B      = x_B cross up_B = (0, -sin mu, cos mu)   unit normal of the plane (x, u)
//   m        = moon_B / |moon_B|
//   g        = m . n_B          plane residual: the sine of the Moon's angle out of the plane (x, u).
//                               (The brief's moon . (x cross u) is sin(lambda) times this; n_B is
//                               normalised so that g is an angle for every lambda.)
//   side     = m . up_B         > 0: the Moon is on the sensor's side of the rocket axis
//   readout  <=> g = 0 and side > 0   (once per spin, section 2.1)
//   angle    = atan2(m . x_B, m . up_B) - (pi/2 - lambda)
//            the in-plane angle of the Moon from the sensor centre line, positive toward the nose.
//            For lambda = 90 deg this is exactly atan2(m . x, m . up). For lambda != 90 deg the
//            centre line itself sits (pi/2 - lambda) toward the nose from up_B in that plane, so the
//            offset is subtracted: the angle is still measured from the sensor's centre line. Away
//            from a readout the angle is that of the Moon's projection onto the plane.
// Reading: the sensor reads angles in [min, max] = [-26, +70] deg at 2 deg resolution (+-1 deg
// accuracy): reported = min + res * round((angle - min) / res); outside [min, max] it is saturated
// (time only, no angle), as on A09.209-1 for nearly the whole flight.
//
// Readout times: FindReadouts samples g(t) on a uniform grid no coarser than 1/16 of the nominal
// spin period, brackets every strict sign change (and takes grid points where g is exactly 0), then
// refines with Brent's method to |g| < 1e-12 (or to the resolution of double time, whichever comes
// first: near t = 400 s one ulp of t moves g by ~2e-12 at 2057 deg/s), and keeps the roots with
// side > 0. Two roots of g closer than one grid step (possible only when the Moon is within about a
// grid step's worth of angle of the spin axis) can be missed; choose more grid points per spin then.
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "models/frames.h"

namespace spinaxis {

/// Mounting and reading characteristics of the lunar sensor.
struct LunarSensorParams {
  double lambda_rad = kPi / 2;                ///< angle of the sensor axis from the rocket axis [rad]
  double mu_rad = 0.0;                        ///< azimuth of the sensor axis about the rocket axis [rad]
  double min_angle_rad = -26.0 * kDegToRad;   ///< smallest readable angle [rad] (toward the tail)
  double max_angle_rad = 70.0 * kDegToRad;    ///< largest readable angle [rad] (toward the nose)
  double resolution_rad = 2.0 * kDegToRad;    ///< output step [rad] (+-half of it is the accuracy)
  /// Throws InputError unless 0 < lambda < pi, mu finite, min < max, resolution > 0.
  void Check() const;
};

/// Geometry of the Moon relative to the sensor (see the file comment).
template <typename T>
struct LunarGeometryT {
  T plane_residual;  ///< g: sine of the Moon's angle out of the plane (x, u) [dimensionless]
  T side;            ///< m . up_B: > 0 on the sensor's side [dimensionless]
  T angle_rad;       ///< angle from the sensor centre line toward the nose [rad]
};

/// The readout geometry for a Moon direction moon_B (body components, any nonzero length), sensor
/// mounted at lambda_rad, mu_rad [rad]. T = double or ceres::Jet; differentiable wherever the Moon
/// is not along the rocket axis (atan2 is used, never acos).
template <typename T>
LunarGeometryT<T> LunarSensorGeometry(const T& lambda_rad, const T& mu_rad,
                                      const Eigen::Matrix<T, 3, 1>& moon_B) {
  using std::atan2;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T c = cos(mu_rad), s = sin(mu_rad);
  const T along_x = moon_B(0);
  const T along_up = c * moon_B(1) + s * moon_B(2);
  const T along_n = -s * moon_B(1) + c * moon_B(2);
  const T norm = sqrt(moon_B.squaredNorm());
  LunarGeometryT<T> out;
  out.plane_residual = along_n / norm;
  out.side = along_up / norm;
  out.angle_rad = atan2(along_x, along_up) - (T(kPi / 2) - lambda_rad);
  return out;
}

/// What the sensor reports for one readout.
struct LunarReading {
  bool saturated = true;  ///< the angle is outside the readable range: the time only is known
  double angle_rad = 0.0; ///< reported (quantised) angle [rad]; meaningless when saturated
};

/// One readout found along an attitude history.
struct LunarReadout {
  double t_s = 0.0;             ///< readout time [s] after launch
  double angle_rad = 0.0;       ///< true angle from the sensor centre line toward the nose [rad]
  double plane_residual = 0.0;  ///< g at t_s (|g| < tolerance, or at the resolution of t)
  LunarReading reading;         ///< what the sensor reports
};

/// Options of the readout-time finder.
struct LunarEventOptions {
  double spin_period_s = 0.175;   ///< nominal spin period [s] (sets the grid); A09.209-1: ~0.175 s
  int grid_points_per_spin = 16;  ///< grid intervals per spin period; >= 16 (step <= period / 16)
  double plane_tolerance = 1e-12; ///< stop Brent when |g| < this [dimensionless, ~rad]
  int max_iterations = 200;       ///< Brent iterations per root
  /// Throws InputError unless spin_period_s > 0, grid_points_per_spin >= 16,
  /// plane_tolerance > 0, max_iterations >= 10.
  void Check() const;
};

/// Attitude R_NED_B (body -> NED components) at t [s] after launch.
using AttitudeFunction = std::function<Eigen::Matrix3d(double t_s)>;
/// A direction in NEU components (e.g. the topocentric Moon) at t [s] after launch.
using DirectionNeuFunction = std::function<Eigen::Vector3d(double t_s)>;

/// The Bayshore lunar sensor LS-11-DR-2 of A09.209-1.
class LunarSensor {
 public:
  /// Throws InputError from params.Check().
  explicit LunarSensor(const LunarSensorParams& params = LunarSensorParams());

  const LunarSensorParams& Params() const { return params_; }

  /// Sensor axis u_B (body components, unit).
  Eigen::Vector3d AxisB() const { return InstrumentAxisB(params_.lambda_rad, params_.mu_rad); }

  /// Geometry for moon_B (body components, nonzero), with this sensor's mounting.
  template <typename T>
  LunarGeometryT<T> Geometry(const Eigen::Matrix<T, 3, 1>& moon_B) const {
    return LunarSensorGeometry(T(params_.lambda_rad), T(params_.mu_rad), moon_B);
  }

  /// The reported value for a true angle [rad]: quantised to the resolution on the grid that starts
  /// at min_angle_rad, or saturated outside [min_angle_rad, max_angle_rad] (or NaN).
  LunarReading Read(double true_angle_rad) const;

  /// Every readout time in [t0_s, t1_s] (ascending) for the attitude R_NED_B(t) and the Moon
  /// direction moon_N(t) (NEU, any nonzero length). Throws InputError for t1_s < t0_s (or non-finite)
  /// or bad options, ComputationError if the Moon direction is zero or non-finite.
  std::vector<LunarReadout> FindReadouts(const AttitudeFunction& R_NED_B_at,
                                         const DirectionNeuFunction& moon_N_at, double t0_s,
                                         double t1_s, const LunarEventOptions& options) const;

 private:
  LunarSensorParams params_;
};

}  // namespace spinaxis
