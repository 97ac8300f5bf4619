// \brief Coning: the torque-free axisymmetric rigid body in closed form, templated for autodiff.
//
// A torque-free axisymmetric body (inertias I_a about body x, I_t about any transverse axis)
// keeps its angular momentum H_NED = H * L constant, its axis on a cone of constant half-angle
// alpha about L, and rotates as two uniform rotations (DESIGN.md "Coning"; Eq. (3.3-1) is the
// axis part):
//
//   R_NED_B(t) = Rot(L, phi(t)) * C_L * Rot_z(alpha) * Rot_x(psi(t))
//              = C_L * Rot_x(phi(t)) * Rot_z(alpha) * Rot_x(psi(t))     (Rot(L,a) C_L = C_L
//              Rot_x(a))
//   phi(t) = w_p (t - t_ref) + phi0      precession phase [rad]
//   psi(t) = w_r (t - t_ref) + psi0      spin phase relative to the precessing frame [rad]
//
// C_L = [L, p, q] (columns in NED components) is a fixed frame built from L alone:
//   p = component of "up" (NED (0,0,-1)) perpendicular to L, normalised; when L is within 1e-9
//       rad of the vertical, "north" (1,0,0) replaces "up";
//   q = L x p.
// Rot_z(alpha) turns e_x toward e_y, so the rocket axis (body +x) in NED is
//   x_NED(t) = cos(alpha) L + sin(alpha) (cos(phi) p + sin(phi) q)               (Eq. 3.3-1)
// i.e. alpha is the angle between the axis and L and phi = 0 puts the axis on the "up" side of L.
//
// Body angular velocity (from R^T dR/dt):
//   omega_B = w_p R^T L + w_r e_x = (w_p cos a + w_r, -w_p sin a cos psi, w_p sin a sin psi).
//
// Physics of the rates (derivation, verified numerically in tests/models/coning_test.cc):
//   H_B = I omega_B with I = diag(I_a, I_t, I_t). Write omega_B = w_p L_B + w_r e_x. Then
//   I omega_B = w_p (I_t L_B + (I_a - I_t) L_Bx e_x) + w_r I_a e_x, which equals H L_B for
//   w_p = H / I_t and w_r = w_p L_Bx (I_t - I_a) / I_a. With L_Bx = cos(alpha) and
//   omega_x = H cos(alpha) / I_a (constant for an axisymmetric body):
//     w_p = H / I_t                               inertial precession (coning) rate [rad/s]
//     w_r = omega_x (I_t - I_a) / I_t             body spin relative to the precessing frame
//     omega_x = w_p cos(alpha) + w_r              total axial rate (what magnetometers see)
//     I_t / I_a = 1 + w_r / (w_p cos(alpha))      the ratio the closed form implies
//   A prolate body (I_t > I_a, a rocket) has w_r with the sign of omega_x. A09.209-1: spin
//   period about 0.175 s (omega_x about 2057 deg/s), precession period tens of seconds.
//
// Autodiff (ceres::Jet): everything is templated on the scalar T; no sqrt(0), acos or
// atan2 on the templated paths. L is normalised on use (so a SphereManifold block or any
// nonzero vector works; the derivative along L is then zero). The vertical-L switch is taken
// on the value part; near it, dR/dL grows like 1/(angle of L from vertical) because p swings
// about L (a compensating change of phi0 would undo it): finite, but a poorly conditioned
// parametrisation for an L within a few degrees of the vertical.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <type_traits>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {

/// Closed-form coning parameters. T = double or ceres::Jet.
template <typename T>
struct ConingParams {
  /// Angular momentum direction, NED components (normalised on use; must be nonzero).
  Eigen::Matrix<T, 3, 1> L_NED = Eigen::Matrix<T, 3, 1>(T(1), T(0), T(0));
  T half_cone_rad = T(0);             ///< alpha: angle between body +x and L [rad]
  T precession_rate_rad_s = T(0);     ///< w_p: rate of the axis about L [rad/s]
  T relative_spin_rate_rad_s = T(0);  ///< w_r: body spin about +x relative to the cone [rad/s]
  T precession_phase_rad = T(0);      ///< phi0: precession phase at t_ref [rad]
  T spin_phase_rad = T(0);            ///< psi0: relative spin phase at t_ref [rad]
  double t_ref_s = 0.0;               ///< reference time [s] after launch (not estimated)

  /// The same parameters in another scalar type (e.g. double -> Jet with zero derivatives).
  template <typename U>
  ConingParams<U> Cast() const {
    ConingParams<U> out;
    for (int i = 0; i < 3; ++i) out.L_NED(i) = U(L_NED(i));
    out.half_cone_rad = U(half_cone_rad);
    out.precession_rate_rad_s = U(precession_rate_rad_s);
    out.relative_spin_rate_rad_s = U(relative_spin_rate_rad_s);
    out.precession_phase_rad = U(precession_phase_rad);
    out.spin_phase_rad = U(spin_phase_rad);
    out.t_ref_s = t_ref_s;
    return out;
  }
};

namespace coning_internal {

template <typename T>
T TimeSinceRef(const ConingParams<T>& params, const T& t_s) {
  return t_s - T(params.t_ref_s);
}
template <typename T>
T TimeSinceRef(const ConingParams<T>& params,
               const double& t_s) requires(!std::is_same_v<T, double>) {
  return T(t_s - params.t_ref_s);
}

template <typename T>
Eigen::Matrix<T, 3, 3> RotX(const T& angle_rad) {
  using std::cos;
  using std::sin;
  const T c = cos(angle_rad), s = sin(angle_rad);
  Eigen::Matrix<T, 3, 3> R;
  R << T(1), T(0), T(0),  //
      T(0), c, -s,        //
      T(0), s, c;
  return R;
}

template <typename T>
Eigen::Matrix<T, 3, 3> RotZ(const T& angle_rad) {
  using std::cos;
  using std::sin;
  const T c = cos(angle_rad), s = sin(angle_rad);
  Eigen::Matrix<T, 3, 3> R;
  R << c, -s, T(0),  //
      s, c, T(0),    //
      T(0), T(0), T(1);
  return R;
}

}  // namespace coning_internal

/// Angle [rad] of L from the vertical below which C_L uses "north" instead of "up".
inline constexpr double kConingVerticalSwitchRad = 1e-9;

/// The fixed frame C_L = [L, p, q] (columns, NED components) of a nonzero angular momentum
/// direction L_NED (normalised here). See the file header for p and q.
template <typename T>
Eigen::Matrix<T, 3, 3> ConingReferenceFrame(const Eigen::Matrix<T, 3, 1>& L_NED) {
  using std::sqrt;
  const Eigen::Matrix<T, 3, 1> L = L_NED / sqrt(L_NED.squaredNorm());
  const T horizontal2 = L(0) * L(0) + L(1) * L(1);  // sin^2(angle of L from the vertical)
  Eigen::Matrix<T, 3, 1> p;
  if (horizontal2 < T(kConingVerticalSwitchRad * kConingVerticalSwitchRad)) {
    // north - (north . L) L, with 1 - L_x^2 written as L_y^2 + L_z^2 (no cancellation)
    p = Eigen::Matrix<T, 3, 1>(L(1) * L(1) + L(2) * L(2), -L(0) * L(1), -L(0) * L(2));
  } else {
    // up - (up . L) L with up = (0, 0, -1), up . L = -L_z, and L_z^2 - 1 written as
    // -(L_x^2 + L_y^2) so that p keeps full precision for an L near the vertical
    p = Eigen::Matrix<T, 3, 1>(L(2) * L(0), L(2) * L(1), -horizontal2);
  }
  p /= sqrt(p.squaredNorm());
  Eigen::Matrix<T, 3, 3> C;
  C.col(0) = L;
  C.col(1) = p;
  C.col(2) = L.cross(p);
  return C;
}

/// Attitude R_NED_B at time t_s [s] (body components -> NED components). t_s may be double or
/// the parameters' scalar type (e.g. a Jet carrying a clock-offset derivative).
template <typename T, typename TimeT>
Eigen::Matrix<T, 3, 3> RotationNedFromBody(const ConingParams<T>& params, const TimeT& t_s) {
  const T dt = coning_internal::TimeSinceRef(params, t_s);
  const T phi = params.precession_rate_rad_s * dt + params.precession_phase_rad;
  const T psi = params.relative_spin_rate_rad_s * dt + params.spin_phase_rad;
  return ConingReferenceFrame(params.L_NED) * coning_internal::RotX(phi) *
         coning_internal::RotZ(params.half_cone_rad) * coning_internal::RotX(psi);
}

/// Rocket axis (body +x) at t_s [s], unit vector in NED components (Eq. 3.3-1).
template <typename T, typename TimeT>
Eigen::Matrix<T, 3, 1> AxisNed(const ConingParams<T>& params, const TimeT& t_s) {
  using std::cos;
  using std::sin;
  const T dt = coning_internal::TimeSinceRef(params, t_s);
  const T phi = params.precession_rate_rad_s * dt + params.precession_phase_rad;
  const Eigen::Matrix<T, 3, 3> C = ConingReferenceFrame(params.L_NED);
  const T ca = cos(params.half_cone_rad), sa = sin(params.half_cone_rad);
  return ca * C.col(0) + (sa * cos(phi)) * C.col(1) + (sa * sin(phi)) * C.col(2);
}

/// Body angular velocity omega_B [rad/s] at t_s [s] (analytic, body components):
/// w_p R^T L + w_r e_x = (w_p cos a + w_r, -w_p sin a cos psi, w_p sin a sin psi).
template <typename T, typename TimeT>
Eigen::Matrix<T, 3, 1> BodyAngularVelocity_B(const ConingParams<T>& params, const TimeT& t_s) {
  using std::cos;
  using std::sin;
  const T dt = coning_internal::TimeSinceRef(params, t_s);
  const T psi = params.relative_spin_rate_rad_s * dt + params.spin_phase_rad;
  const T wp = params.precession_rate_rad_s;
  const T ca = cos(params.half_cone_rad), sa = sin(params.half_cone_rad);
  return Eigen::Matrix<T, 3, 1>(wp * ca + params.relative_spin_rate_rad_s, -wp * sa * cos(psi),
                                wp * sa * sin(psi));
}

// ---- Physical rigid body <-> closed form. ----

/// Principal inertias of an axisymmetric body (symmetry axis = body x).
struct AxisymmetricInertia {
  double axial_kgm2 = 0.0;       ///< I_a about body x [kg m^2]
  double transverse_kgm2 = 0.0;  ///< I_t about body y and z [kg m^2]
  /// Throws InputError unless both are finite and > 0 (the triangle inequality for an
  /// axisymmetric body, I_a <= 2 I_t, is also required).
  void Check() const {
    if (!(std::isfinite(axial_kgm2) && axial_kgm2 > 0.0))
      throw InputError("axisymmetric inertia: axial_kgm2 = " + std::to_string(axial_kgm2) +
                       " must be finite and > 0 [kg m^2]");
    if (!(std::isfinite(transverse_kgm2) && transverse_kgm2 > 0.0))
      throw InputError("axisymmetric inertia: transverse_kgm2 = " +
                       std::to_string(transverse_kgm2) + " must be finite and > 0 [kg m^2]");
    if (axial_kgm2 > 2.0 * transverse_kgm2 * (1.0 + 1e-12))
      throw InputError("axisymmetric inertia: axial_kgm2 = " + std::to_string(axial_kgm2) +
                       " exceeds 2 * transverse_kgm2 = " + std::to_string(2.0 * transverse_kgm2) +
                       " (no rigid body has such inertias)");
  }
  /// The 3x3 inertia tensor diag(I_a, I_t, I_t) in body components [kg m^2].
  Eigen::Matrix3d Tensor_B() const {
    return Eigen::Vector3d(axial_kgm2, transverse_kgm2, transverse_kgm2).asDiagonal();
  }
};

/// Closed-form parameters of a torque-free axisymmetric body from its physical description:
/// angular momentum direction L_NED (nonzero, NED), magnitude H [kg m^2/s] (> 0), half-cone
/// alpha [rad], phases phi0, psi0 [rad] at t_ref_s [s]. w_p = H / I_t,
/// w_r = (H cos(alpha) / I_a) (I_t - I_a) / I_t. Throws InputError on bad inertias.
template <typename T>
ConingParams<T> ConingFromMomentum(const AxisymmetricInertia& inertia,
                                   const Eigen::Matrix<T, 3, 1>& L_NED, const T& H_kgm2_s,
                                   const T& half_cone_rad, const T& precession_phase_rad,
                                   const T& spin_phase_rad, double t_ref_s) {
  using std::cos;
  inertia.Check();
  const double Ia = inertia.axial_kgm2, It = inertia.transverse_kgm2;
  ConingParams<T> out;
  out.L_NED = L_NED;
  out.half_cone_rad = half_cone_rad;
  out.precession_rate_rad_s = H_kgm2_s / T(It);
  const T omega_x = H_kgm2_s * cos(half_cone_rad) / T(Ia);
  out.relative_spin_rate_rad_s = omega_x * T((It - Ia) / It);
  out.precession_phase_rad = precession_phase_rad;
  out.spin_phase_rad = spin_phase_rad;
  out.t_ref_s = t_ref_s;
  return out;
}

/// Closed-form parameters (with t_ref = t_s) of the torque-free motion of an axisymmetric body
/// that has attitude R_NED_B (proper rotation, body -> NED) and body rate omega_B_rad_s
/// [rad/s] at time t_s [s]. L is returned as a unit vector, alpha in [0, pi], phases in
/// (-pi, pi]. When alpha is below 1e-12 rad only phi0 + psi0 is defined: phi0 = 0 is chosen.
/// Throws InputError on bad inertias, non-finite input, or a zero angular momentum.
inline ConingParams<double> ConingFromState(const AxisymmetricInertia& inertia,
                                            const Eigen::Matrix3d& R_NED_B,
                                            const Eigen::Vector3d& omega_B_rad_s, double t_s) {
  inertia.Check();
  if (!R_NED_B.allFinite() || !omega_B_rad_s.allFinite() || !std::isfinite(t_s))
    throw InputError("ConingFromState: non-finite attitude, rate or time");
  const Eigen::Vector3d H_B = inertia.Tensor_B() * omega_B_rad_s;
  const double H = H_B.norm();
  if (!(H > 0.0))
    throw InputError(
        "ConingFromState: body rate is zero, the angular momentum direction is undefined");
  const Eigen::Vector3d L_B = H_B / H;
  ConingParams<double> out;
  out.L_NED = (R_NED_B * L_B).normalized();
  out.t_ref_s = t_s;
  out.precession_rate_rad_s = H / inertia.transverse_kgm2;
  out.relative_spin_rate_rad_s =
      omega_B_rad_s(0) * (inertia.transverse_kgm2 - inertia.axial_kgm2) / inertia.transverse_kgm2;
  // M = C_L^T R_NED_B = Rot_x(phi0) Rot_z(alpha) Rot_x(psi0);
  // M e_x = (cos a, sin a cos phi0, sin a sin phi0).
  const Eigen::Matrix3d M = ConingReferenceFrame<double>(out.L_NED).transpose() * R_NED_B;
  const double sin_a = std::hypot(M(1, 0), M(2, 0));
  out.half_cone_rad = std::atan2(sin_a, M(0, 0));
  out.precession_phase_rad = sin_a > 1e-12 ? std::atan2(M(2, 0), M(1, 0)) : 0.0;
  const Eigen::Matrix3d X = coning_internal::RotZ(out.half_cone_rad).transpose() *
                            coning_internal::RotX(out.precession_phase_rad).transpose() * M;
  out.spin_phase_rad = std::atan2(X(2, 1), X(1, 1));  // X = Rot_x(psi0)
  return out;
}

/// Angular momentum magnitude H = w_p I_t [kg m^2/s] of a body with these inertias moving as
/// `params` (the inverse of ConingFromMomentum's w_p). Throws InputError on bad inertias.
inline double AngularMomentumMagnitude(const AxisymmetricInertia& inertia,
                                       const ConingParams<double>& params) {
  inertia.Check();
  return params.precession_rate_rad_s * inertia.transverse_kgm2;
}

/// Transverse-to-axial inertia ratio I_t / I_a = 1 + w_r / (w_p cos alpha) that the closed form
/// implies for a physical torque-free body (a plausibility check on fitted rates: a rocket has
/// a ratio >> 1). Throws ComputationError when w_p cos(alpha) is zero (ratio undefined).
inline double ImpliedInertiaRatio(const ConingParams<double>& params) {
  const double denom = params.precession_rate_rad_s * std::cos(params.half_cone_rad);
  if (denom == 0.0 || !std::isfinite(denom))
    throw ComputationError("ImpliedInertiaRatio: w_p cos(alpha) is zero, the ratio is undefined");
  return 1.0 + params.relative_spin_rate_rad_s / denom;
}

}  // namespace spinaxis
