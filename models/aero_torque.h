// \brief Aerodynamic torque on the rocket: a restoring (weathervane) torque growing with dynamic
// pressure, plus optional rate damping; air density from an exponential atmosphere.
//
// Model (body components, no wind: the air-relative velocity is the trajectory velocity):
//   rho(h)  = 1.225 exp(-h / 7200 m) [kg/m^3]    (default; or a piecewise-exponential table)
//   q       = rho |v|^2 / 2 [Pa]
//   tau_B   = + k_restoring q (e_x x v_hat_B)                          restoring [N m]
//             - c_transverse q (0, omega_y, omega_z) - c_roll q (omega_x, 0, 0)   damping [N m]
// |e_x x v_hat_B| = sin(angle of attack), so k_restoring is the torque per Pa per rad of angle of
// attack in the small-angle limit. SIGN: a positive rotation about e_x x v_hat carries e_x toward
// v_hat, so the + sign turns the nose into the wind (a statically stable rocket, centre of
// pressure behind the centre of mass). (The task brief wrote -k q (e_x x v_hat_B) and asked that
// the sign be checked: with the cross product in this order the restoring sign is +;
// tests/models/rigid_body_test.cc checks that a resting tilted body turns toward the velocity.)
// Above ~150 km q is below ~1e-3 Pa and the torque is negligible (the test checks it).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "models/rigid_body.h"
#include "models/trajectory.h"

namespace spinaxis {

enum class AtmosphereModel {
  /// rho = 1.225 exp(-h / 7200 m): within a factor ~2 of the US Standard Atmosphere 1976 up to
  /// ~100 km, too dense by 10-100x above 130 km (where q is negligible anyway).
  kExponential7200,
  /// Piecewise exponential (base densities and scale heights of Vallado, "Fundamentals of
  /// Astrodynamics and Applications", Table 8-4: US Standard Atmosphere 1976 below 25 km, CIRA-72
  /// above), layers at 0, 25, 30, 40, ..., 150, 180, 200, 250, ..., 500 km, continuous in rho;
  /// the first layer extends below 0 km, the last above 500 km.
  kPiecewiseExponential,
};

/// Air density [kg/m^3] at altitude_m [m] above sea level (ellipsoid height is close enough).
/// Throws InputError on a non-finite altitude.
double AirDensity_kg_m3(double altitude_m,
                        AtmosphereModel model = AtmosphereModel::kExponential7200);

/// Dynamic pressure q = rho v^2 / 2 [Pa] from density [kg/m^3] and air-relative speed [m/s].
inline double DynamicPressure_Pa(double density_kg_m3, double speed_mps) {
  return 0.5 * density_kg_m3 * speed_mps * speed_mps;
}

/// Aerodynamic torque coefficients (config keys would carry the same names and units).
struct AeroTorqueParams {
  double restoring_Nm_per_Pa_per_rad = 0.0;         ///< k_restoring [N m / (Pa rad)], >= 0
  double transverse_damping_Nm_s_per_Pa_rad = 0.0;  ///< c_transverse [N m / (Pa rad/s)], >= 0
  double roll_damping_Nm_s_per_Pa_rad = 0.0;        ///< c_roll [N m / (Pa rad/s)], >= 0
  AtmosphereModel atmosphere = AtmosphereModel::kExponential7200;
  /// Throws InputError naming the field unless every coefficient is finite and >= 0.
  void Check() const;
};

/// Torque [N m] in body components for attitude q_NED_B (unit, body -> NED; Eigen [x,y,z,w]
/// storage), body rate omega_B [rad/s], air-relative velocity in NED components [m/s] and
/// altitude [m]. Zero restoring term at zero speed. Throws InputError on non-finite input.
Eigen::Vector3d AeroTorque_B_Nm(const AeroTorqueParams& params, const Eigen::Quaterniond& q_NED_B,
                                const Eigen::Vector3d& omega_B_rad_s,
                                const Eigen::Vector3d& velocity_NED_mps, double altitude_m);

/// A TorqueFunction for RigidBodyPropagator that takes the velocity (launcher NEU, converted to
/// NED with NedFromNeu) and altitude (position.alt_m) from `trajectory` at the torque's time.
/// Throws InputError on bad params. The trajectory is held by reference: it must outlive the
/// returned function; Trajectory::At's InputError outside its span propagates out of Propagate.
TorqueFunction MakeAeroTorqueFunction(const AeroTorqueParams& params, const Trajectory& trajectory);

}  // namespace spinaxis
