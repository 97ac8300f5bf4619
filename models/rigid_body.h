// \brief Rigid-body attitude propagation (Euler's equations + quaternion kinematics) for truth.
//
// State: q_NED_B (Eigen::Quaterniond, body -> NED; Eigen STORES it [x, y, z, w], construct it
// with Eigen::Quaterniond(w, x, y, z); files write it scalar first qw,qx,qy,qz) and the body
// rate omega_B [rad/s]. Equations of motion, body components, full 3x3 inertia tensor I_B:
//   I_B domega_B/dt = -omega_B x (I_B omega_B) + tau_B(t, q_NED_B, omega_B)     (Euler)
//   dq_NED_B/dt     = 0.5 q_NED_B (x) (0, omega_B)                              (kinematics)
// Integrators: fixed-step RK4 (default, step 1e-4 s) or adaptive Dormand-Prince 5(4) with
// Hairer's 4th-order dense output; the quaternion is renormalised after every step.
//
// Accuracy of the defaults, measured on A09.209-1-like torque-free coning (omega_x = 2057 deg/s,
// precession period 20 s, half-cone 10 deg, I_t/I_a about 116) against the closed form of
// models/coning.h (tests/models/rigid_body_test.cc and a scratch study):
//   RK4, step 1e-4 s (default):   attitude error 1.8e-10 rad after 20 s, 3.2e-9 rad after 360 s
//                                 (about linear in time, ~ step^4: step 5e-5 s gives 1.1e-11 rad
//                                 after 20 s); over 20 s H_NED is conserved to 5e-11 relative
//                                 (DP45: 4e-12) and the energy to 1e-13, also for an
//                                 asymmetric tensor with products of inertia.
//   DP45, rel_tol = abs_tol = 1e-14 (default): 1.2e-11 rad after 20 s (4e-11 at dense-output
//                                 samples), 1.4e-9 rad after 360 s
//                                 (grows ~ t^1.7; tolerance 1e-12 gives 1.3e-9 rad after 20 s
//                                 and 2e-7 rad after 360 s; below 1e-15 roundoff dominates).
// Cost on this machine (shared 2-core VM, timings vary ~2x with load), 360 s of that motion:
// torque-free RK4 0.5-0.8 s (14.4 M derivative evaluations), DP45 0.5 s (6.1 M); with the aero
// torque of models/aero_torque.h (~100 ns per torque call, here on a trivial trajectory)
// RK4 1.4-3.3 s, DP45 0.65 s. Output sampling costs little (DP45 dense output).
//
// Events (impulsive rate changes, applied when the integration reaches their time; a sample
// requested exactly at an event time sees the state AFTER the event; events earlier than the
// initial state's time are ignored): despin (sets the axial rate omega_x) and nutation kick
// (adds a transverse rate change to omega_y, omega_z).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <vector>

namespace spinaxis {

/// Attitude and rate of the rigid body at one time.
struct RigidBodyState {
  double t_s = 0.0;  ///< time [s] after launch
  /// Body -> NED rotation (unit). Eigen storage order [x, y, z, w]; Quaterniond(w, x, y, z).
  Eigen::Quaterniond q_NED_B = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_B_rad_s = Eigen::Vector3d::Zero();  ///< body rate, body components [rad/s]
};

/// External torque about the centre of mass in body components [N m] at time t_s [s], attitude
/// q_NED_B (unit, body -> NED) and body rate omega_B [rad/s]. May throw (the exception
/// propagates out of Propagate).
using TorqueFunction = std::function<Eigen::Vector3d(double t_s, const Eigen::Quaterniond& q_NED_B,
                                                     const Eigen::Vector3d& omega_B_rad_s)>;

/// Despin: at t_s the axial rate omega_x becomes axial_rate_after_rad_s (transverse unchanged).
struct DespinEvent {
  double t_s = 0.0;                     ///< [s]
  double axial_rate_after_rad_s = 0.0;  ///< omega_x after the event [rad/s]
};

/// Nutation kick: at t_s, (omega_y, omega_z) += delta_transverse_rate_B_rad_s.
struct NutationKick {
  double t_s = 0.0;                                                         ///< [s]
  Eigen::Vector2d delta_transverse_rate_B_rad_s = Eigen::Vector2d::Zero();  ///< (dy, dz) [rad/s]
};

enum class RigidBodyMethod {
  kRk4Fixed,         ///< classical RK4 with step <= step_s (each sample interval split evenly)
  kDormandPrince45,  ///< adaptive Dormand-Prince 5(4), error per step vs rel_tol/abs_tol
};

/// Integrator settings and events.
struct RigidBodyOptions {
  RigidBodyMethod method = RigidBodyMethod::kRk4Fixed;
  double step_s = 1e-4;          ///< RK4: largest step [s]
  double rel_tol = 1e-14;        ///< DP45: relative tolerance per step (per state component)
  double abs_tol = 1e-14;        ///< DP45: absolute tolerance (quaternion [-], rate [rad/s])
  double initial_step_s = 1e-4;  ///< DP45: first trial step [s]
  double max_step_s = 0.05;      ///< DP45: largest step [s]
  double min_step_s = 1e-12;     ///< DP45: a smaller required step throws ComputationError [s]
  long max_steps = 200'000'000;  ///< either method: more steps throw ComputationError
  std::vector<DespinEvent> despins;
  std::vector<NutationKick> nutation_kicks;
  /// Throws InputError naming the bad field (steps and tolerances finite and > 0,
  /// min_step_s <= initial_step_s <= max_step_s, event times and rates finite).
  void Check() const;
};

/// Work done by one Propagate call.
struct PropagationStats {
  long steps_accepted = 0;
  long steps_rejected = 0;  ///< DP45 only
  long derivative_evaluations =
      0;  ///< calls of the equations of motion (each calls the torque once)
};

/// Rigid-body attitude propagator.
class RigidBodyPropagator {
 public:
  /// inertia_B_kgm2: inertia tensor about the centre of mass, body components [kg m^2]
  /// (symmetric to 1e-9 relative, positive definite, principal moments obeying the triangle
  /// inequality; an asymmetric-but-physical tensor is fine). torque_B_Nm may be empty
  /// (torque-free). Throws InputError on a bad tensor or bad options.
  RigidBodyPropagator(const Eigen::Matrix3d& inertia_B_kgm2, RigidBodyOptions options = {},
                      TorqueFunction torque_B_Nm = nullptr);

  /// States at each of times_s [s] (non-decreasing, all >= initial.t_s), integrating from
  /// `initial` (q_NED_B must be unit to 1e-6; it is renormalised). Returns one state per time.
  /// Throws InputError on bad times or state, ComputationError when the step count exceeds
  /// max_steps, DP45 needs a step below min_step_s, or the state becomes non-finite.
  std::vector<RigidBodyState> Propagate(const RigidBodyState& initial,
                                        const std::vector<double>& times_s,
                                        PropagationStats* stats = nullptr) const;

  /// Time derivative of (q_NED_B [w,x,y,z scalar first], omega_B) as a 7-vector, for tests.
  Eigen::Matrix<double, 7, 1> Derivative(double t_s, const Eigen::Matrix<double, 7, 1>& y) const;

  const Eigen::Matrix3d& inertia_B_kgm2() const { return inertia_; }
  const RigidBodyOptions& options() const { return options_; }

 private:
  Eigen::Matrix3d inertia_;
  Eigen::Matrix3d inertia_inv_;
  RigidBodyOptions options_;
  TorqueFunction torque_;
};

/// Angular momentum in NED components [kg m^2/s]: R_NED_B I_B omega_B.
Eigen::Vector3d AngularMomentumNed(const Eigen::Matrix3d& inertia_B_kgm2,
                                   const RigidBodyState& state);

/// Rotational kinetic energy 0.5 omega_B^T I_B omega_B [J].
double RotationalKineticEnergy(const Eigen::Matrix3d& inertia_B_kgm2, const RigidBodyState& state);

}  // namespace spinaxis
