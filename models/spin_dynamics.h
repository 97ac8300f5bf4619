// \brief Axisymmetric spinning rocket under a restoring aerodynamic torque, integrated in a
// non-rolling frame so that the fast spin never enters the integration step.
//
// Body axes: +x the rocket axis; inertia diag(I_a, I_t, I_t) (axisymmetric). With e the axis
// (unit, NED components), n = omega_x the spin rate about it [rad/s] and H the angular momentum:
//   H   = I_a n e + I_t (e x de/dt)            (the transverse body rate is e x de/dt)
// Divided by I_t, with h = H / I_t [rad/s]:
//   de/dt = h x e                              (e x h = -de/dt since de/dt is normal to e)
//   dh/dt = kappa(t) (e x v_hat(t))            restoring torque / I_t (models/aero_torque.h's
//                                              k q (e_x x v_hat), here in NED components)
//           - kappa(t) delta(t) (h - e (e . h))  pitch damping / I_t: against the transverse
//                                              body rate, which is h's part normal to e
//   dn/dt = 0                                  (the restoring torque is normal to e; no roll torque)
// The roll is measured from a non-rolling transverse reference y (unit, normal to e), carried by
// the axis's own transverse rotation Omega = e x de/dt (no component along e):
//   dy/dt = Omega x y = -e (y . de/dt)
// so that the body's roll angle from y grows exactly as psi(t) = psi0 + n (t - t0). The body
// attitude is R_NED_B = [e, y_B, e x y_B] (columns), y_B = cos(psi) y + sin(psi) (e x y).
// I_a / I_t never appears: h . e = (I_a / I_t) n is conserved and carried by h itself.
//
// Torque-free (kappa = 0): h is constant, e cones about h at |h| rad/s: the closed form of
// models/coning.h with L = h / |h|, precession rate w_p = |h| (signed: h = w_p L), and
// n = w_p cos(alpha) + w_r. NodeFromConing converts; the test checks both ways.
//
// Torque model: kappa(t) = exp(a0 - exp(a1) g(x)) s [1/s^2], x = (altitude - alt_ref) / 10 km,
// s = (|v| / 1000 m/s)^2, g(x) = (exp(a2 x) - 1) / a2 (g = x at a2 = 0): k q / I_t of an
// atmosphere whose log-density slope -exp(a1) exp(a2 x) per 10 km is always negative and changes
// exponentially with height (a2 = 0: one scale height, exp(a1) = 10 km / H). The density thus
// falls monotonically however the three are fitted (a quadratic in x, tried first, turned the
// torque back up above 150 km on a layered atmosphere and the integration diverged). kappa > 0: a
// statically stable rocket. Pitch damping: delta(t) = a3 (1000 m/s / |v|) [s], the ratio of the
// damping moment per transverse rate to the restoring moment per radian, in the standard
// aerodynamic form C_mq (q S l) (l / 2|v|) against C_m_alpha (q S l): a3 = (C_mq / C_m_alpha)
// (l / 2) / (1000 m/s). Its decay rate of the transverse rate is kappa delta; a3 = 0: undamped.
// A track's torque (both terms) may be scaled by exp(log_torque): the joint estimator's per-node
// departure from this form (a layered atmosphere, Mach-dependent coefficients). The trajectory
// enters only through SpinAeroSample, tabulated at every half step of a SpinGrid.
//
// Integration: classical RK4 on (e, y, h) with the fixed step of a SpinGrid (signed: backward
// grids integrate backward), e and y re-orthonormalised after every step; between grid points the
// cubic Hermite through the two states and their rates. Measured against a DP45 rigid-body
// integration (tests/models/spin_dynamics_test.cc, kappa 6 -> 0.06 1/s^2, modes ~3.4 rad/s, 20 s):
// 6.4e-5 / 4.2e-6 / 2.7e-7 rad at steps 0.1 / 0.05 / 0.025 s (RK4's h^4; the interpolation alone is
// ~6e-7 rad at 0.05 s). Every function is templated on the scalar (double or ceres::Jet), so
// residuals differentiate through the integration.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "models/coning.h"
#include "models/errors.h"

namespace spinaxis {

inline constexpr int kSpinAeroSize = 4;     ///< a0, a1, a2 of kappa, a3 of delta (file comment)
inline constexpr int kSpinNodeQSize = 4;    ///< q_NED_B, Eigen order [x, y, z, w]
/// h_NED [rad/s] (3), n [rad/s], the node's log torque offset [-] (SpinTrack's log_torque)
inline constexpr int kSpinNodeRateSize = 5;
inline constexpr int kSpinNodeRateN = 3;          ///< n's index in a node's rate block
inline constexpr int kSpinNodeRateLogTorque = 4;  ///< the log torque offset's index there

/// The air-relative flow at one propagation time (constant data).
struct SpinAeroSample {
  Eigen::Vector3d v_hat_NED = Eigen::Vector3d::UnitX();  ///< velocity direction, NED, unit
  double speed_factor = 0.0;  ///< (|v| / 1000 m/s)^2 [-]
  double x = 0.0;             ///< (altitude - alt_ref) / 10 km [-]
  double damping_factor = 0.0;  ///< 1000 m/s / |v| [-] (0 where |v| = 0: no torque there)
};

/// kappa [1/s^2] at one sample for aero = (a0, a1, a2).
template <typename T>
T SpinTorqueRate(const T* aero, const SpinAeroSample& s) {
  using std::abs;
  using std::exp;
  const T& b = aero[2];
  const T bx = b * s.x;
  // g(x) = (exp(b x) - 1) / b, by its series where b x is small (no 0 / 0 at b = 0).
  const T g = abs(bx) < 1e-4 ? T(s.x) * (1.0 + bx * (0.5 + bx / 6.0)) : (exp(bx) - 1.0) / b;
  return exp(aero[0] - exp(aero[1]) * g) * s.speed_factor;
}

/// kappa delta [1/s] at one sample for aero = (a0 .. a3) and its kappa [1/s^2].
template <typename T>
T SpinDampingRate(const T* aero, const SpinAeroSample& s, const T& kappa) {
  return kappa * aero[3] * s.damping_factor;
}

/// The torque terms of one flow sample: kappa [1/s^2] and kappa delta [1/s].
template <typename T>
struct SpinTorque {
  T kappa, damping;
  SpinTorque(const T* aero, const SpinAeroSample& s)
      : kappa(SpinTorqueRate(aero, s)), damping(SpinDampingRate(aero, s, kappa)) {}
};

/// Integrated part of the state.
template <typename T>
struct SpinState {
  using Vec3 = Eigen::Matrix<T, 3, 1>;
  Vec3 e = Vec3(T(1), T(0), T(0));  ///< rocket axis, NED, unit
  Vec3 y = Vec3(T(0), T(1), T(0));  ///< non-rolling transverse reference, NED, unit, normal to e
  Vec3 h = Vec3(T(0), T(0), T(0));  ///< angular momentum / I_t, NED [rad/s]

  // (Aggregate initialisation throughout: a default-constructed state first fills its members
  // with the unit axes, which for 14-slot Jets was 3-6% of a reprocess in perf.)
  SpinState Plus(const SpinState& d, const T& scale) const {
    return SpinState{e + d.e * scale, y + d.y * scale, h + d.h * scale};
  }
  /// e unit; y made normal to e, unit.
  void Orthonormalise() {
    e.normalize();
    y = y - e * e.dot(y);
    y.normalize();
  }
};

/// d(state)/dt for the torque terms and the flow direction v_hat (NED, unit).
template <typename T>
SpinState<T> SpinRates(const SpinState<T>& s, const SpinTorque<T>& torque, const Eigen::Vector3d& v_hat_NED) {
  using Vec3 = Eigen::Matrix<T, 3, 1>;
  const Vec3 de = s.h.cross(s.e);
  return SpinState<T>{de, -s.e * s.y.dot(de),
                      s.e.cross(v_hat_NED.template cast<T>()) * torque.kappa -
                          (s.h - s.e * s.e.dot(s.h)) * torque.damping};
}

/// A fixed integration grid t_k = t0 + k step, k = 0..steps, and the flow at every half step.
struct SpinGrid {
  double t0_s = 0.0;
  double step_s = 0.05;  ///< signed [s]: < 0 integrates backward
  int steps = 0;
  std::vector<SpinAeroSample> aero;  ///< 2 steps + 1 samples, at t0 + k step / 2

  double TimeAt(int k) const { return t0_s + k * step_s; }
  double EndTime() const { return TimeAt(steps); }

  /// The number of equal steps Make takes from t0 to t1 with |step| <= max_step_s (> 0): the
  /// fewest, rounded up to a multiple of steps_multiple (>= 1).
  static int StepsFor(double t0_s, double t1_s, double max_step_s, int steps_multiple = 1) {
    const int m = std::max(1, steps_multiple);
    const int fewest = std::max(1, static_cast<int>(std::ceil(std::abs(t1_s - t0_s) / max_step_s - 1e-9)));
    return (fewest + m - 1) / m * m;
  }

  /// A grid from t0 to t1 (either order) with |step| <= max_step_s and a number of steps that is a
  /// multiple of steps_multiple (so that Coarsened(steps_multiple) exists), the flow from `flow(t)`.
  /// Throws InputError on non-finite times, t0 == t1, max_step_s <= 0 or steps_multiple < 1.
  static SpinGrid Make(double t0_s, double t1_s, double max_step_s,
                       const std::function<SpinAeroSample(double)>& flow, int steps_multiple = 1) {
    if (!std::isfinite(t0_s) || !std::isfinite(t1_s) || t0_s == t1_s)
      throw InputError("spin dynamics: the grid needs two different finite times");
    if (!(max_step_s > 0.0 && std::isfinite(max_step_s)))
      throw InputError("spin dynamics: the grid step must be finite and > 0 s");
    if (steps_multiple < 1 || steps_multiple > 1000)
      throw InputError("spin dynamics: the grid's steps multiple must be in [1, 1000]");
    if (std::abs(t1_s - t0_s) / max_step_s > 1e7)
      throw InputError("spin dynamics: more than 1e7 integration steps asked for");
    SpinGrid g;
    g.t0_s = t0_s;
    g.steps = StepsFor(t0_s, t1_s, max_step_s, steps_multiple);
    g.step_s = (t1_s - t0_s) / g.steps;
    g.aero.reserve(static_cast<size_t>(2 * g.steps + 1));
    for (int k = 0; k <= 2 * g.steps; ++k) g.aero.push_back(flow(t0_s + 0.5 * k * g.step_s));
    return g;
  }

  /// The grid over the same times with `factor` times the step (its flow samples are this grid's
  /// every factor-th). Throws InputError unless factor >= 1 divides steps.
  SpinGrid Coarsened(int factor) const {
    if (factor < 1 || steps % factor != 0 || aero.size() != static_cast<size_t>(2 * steps + 1))
      throw InputError("spin dynamics: a grid of " + std::to_string(steps) + " steps cannot be coarsened by " +
                       std::to_string(factor));
    SpinGrid g;
    g.t0_s = t0_s;
    g.step_s = step_s * factor;
    g.steps = steps / factor;
    g.aero.reserve(static_cast<size_t>(2 * g.steps + 1));
    for (int m = 0; m <= 2 * g.steps; ++m) g.aero.push_back(aero[static_cast<size_t>(m * factor)]);
    return g;
  }
};

/// The integrated state of a node from its blocks: q_NED_B [x, y, z, w] (normalised on use) and
/// rate = (h_NED [rad/s], n [rad/s], log torque offset [-], not part of the state). The node's own
/// roll is in q: y = body +y, psi0 = 0.
template <typename T>
SpinState<T> SpinStateFromNode(const T* q, const T* rate) {
  const Eigen::Quaternion<T> Q = Eigen::Quaternion<T>(q[3], q[0], q[1], q[2]).normalized();
  const Eigen::Matrix<T, 3, 3> R = Q.toRotationMatrix();
  return SpinState<T>{R.col(0), R.col(1), Eigen::Matrix<T, 3, 1>(rate[0], rate[1], rate[2])};
}

/// The integrated motion from a node state over a grid (see the file comment).
template <typename T>
class SpinTrack {
 public:
  using Vec3 = Eigen::Matrix<T, 3, 1>;
  using Mat3 = Eigen::Matrix<T, 3, 3>;

  /// Integrates from s0 at grid.t0_s; n: spin rate [rad/s]; aero: kSpinAeroSize values;
  /// log_torque: this track's torque (restoring and damping) scaled by exp(log_torque) [-] (a node's
  /// own departure from the torque model). The grid is held by reference (it must outlive the
  /// track). Throws InputError on a grid without steps or with the wrong number of flow samples.
  SpinTrack(const SpinGrid& grid, const SpinState<T>& s0, const T& n, const T* aero_model,
            const T& log_torque = T(0.0))
      : grid_(grid), n_(n), log_torque_(log_torque) {
    T aero[kSpinAeroSize];
    for (int k = 0; k < kSpinAeroSize; ++k) aero[k] = aero_model[k];
    aero[0] += log_torque;
    if (grid.steps < 1 || grid.aero.size() != static_cast<size_t>(2 * grid.steps + 1))
      throw InputError("spin dynamics: a grid needs >= 1 step and 2 steps + 1 flow samples");
    const size_t m = static_cast<size_t>(grid.steps) + 1;
    states_.reserve(m);
    rates_.reserve(m);
    const T h(grid.step_s);
    const T half = h * 0.5, sixth = h / 6.0;
    SpinState<T> s = s0;
    s.Orthonormalise();
    SpinTorque<T> torque0(aero, grid.aero[0]);
    for (int k = 0; k < grid.steps; ++k) {
      const SpinAeroSample& a0 = grid.aero[static_cast<size_t>(2 * k)];
      const SpinAeroSample& am = grid.aero[static_cast<size_t>(2 * k + 1)];
      const SpinAeroSample& a1 = grid.aero[static_cast<size_t>(2 * k + 2)];
      const SpinTorque<T> torque_m(aero, am);
      const SpinTorque<T> torque1(aero, a1);
      const SpinState<T> k1 = SpinRates(s, torque0, a0.v_hat_NED);
      const SpinState<T> k2 = SpinRates(s.Plus(k1, half), torque_m, am.v_hat_NED);
      const SpinState<T> k3 = SpinRates(s.Plus(k2, half), torque_m, am.v_hat_NED);
      const SpinState<T> k4 = SpinRates(s.Plus(k3, h), torque1, a1.v_hat_NED);
      states_.push_back(s);
      rates_.push_back(k1);
      SpinState<T> next{s.e + (k1.e + (k2.e + k3.e) * 2.0 + k4.e) * sixth,
                        s.y + (k1.y + (k2.y + k3.y) * 2.0 + k4.y) * sixth,
                        s.h + (k1.h + (k2.h + k3.h) * 2.0 + k4.h) * sixth};
      next.Orthonormalise();
      s = next;
      torque0 = torque1;
    }
    states_.push_back(s);
    rates_.push_back(SpinRates(s, torque0, grid.aero.back().v_hat_NED));
  }

  /// True when StateAt(t_s) is defined: t_s finite and at most one step outside the grid.
  bool Covers(double t_s) const {
    const double u = (t_s - grid_.t0_s) / grid_.step_s;
    return std::isfinite(u) && u >= -1.0 && u <= grid_.steps + 1.0;
  }

  /// The state at t [s] (T: the time may carry derivatives, e.g. a clock offset): the cubic
  /// Hermite of its step; up to one step outside the grid it extrapolates the end step.
  /// Throws InputError for a time that is not finite or more than one step outside the grid.
  SpinState<T> StateAt(const T& t) const {
    const double t_d = ScalarOf(t);
    const double u_d = (t_d - grid_.t0_s) / grid_.step_s;
    if (!std::isfinite(u_d) || u_d < -1.0 || u_d > grid_.steps + 1.0)
      throw InputError("spin dynamics: time " + std::to_string(t_d) + " s outside the grid [" +
                       std::to_string(grid_.t0_s) + ", " + std::to_string(grid_.EndTime()) + "] s");
    const int k = std::clamp(static_cast<int>(std::floor(u_d)), 0, grid_.steps - 1);
    const T u = (t - grid_.TimeAt(k)) / grid_.step_s;
    const T u2 = u * u, u3 = u2 * u;
    const T h00 = 2.0 * u3 - 3.0 * u2 + 1.0, h10 = u3 - 2.0 * u2 + u;
    const T h01 = -2.0 * u3 + 3.0 * u2, h11 = u3 - u2;
    const SpinState<T>& p0 = states_[static_cast<size_t>(k)];
    const SpinState<T>& p1 = states_[static_cast<size_t>(k + 1)];
    const SpinState<T>& m0 = rates_[static_cast<size_t>(k)];
    const SpinState<T>& m1 = rates_[static_cast<size_t>(k + 1)];
    const double h = grid_.step_s;
    SpinState<T> s{p0.e * h00 + m0.e * (h10 * h) + p1.e * h01 + m1.e * (h11 * h),
                   p0.y * h00 + m0.y * (h10 * h) + p1.y * h01 + m1.y * (h11 * h),
                   p0.h * h00 + m0.h * (h10 * h) + p1.h * h01 + m1.h * (h11 * h)};
    s.Orthonormalise();
    return s;
  }

  /// A temporary grid would dangle (the track holds a reference).
  SpinTrack(SpinGrid&&, const SpinState<T>&, const T&, const T*, const T& = T(0.0)) = delete;

  /// The track of a node's blocks (q [x, y, z, w], rate [kSpinNodeRateSize]) under aero: its
  /// state, spin rate and log torque offset from them.
  SpinTrack(const SpinGrid& grid, const T* node_q, const T* node_rate, const T* aero)
      : SpinTrack(grid, SpinStateFromNode(node_q, node_rate), node_rate[kSpinNodeRateN], aero,
                  node_rate[kSpinNodeRateLogTorque]) {}
  SpinTrack(SpinGrid&&, const T*, const T*, const T*) = delete;

  /// Body -> NED rotation at t [s].
  Mat3 RotationAt(const T& t) const { return Rotation(StateAt(t), n_ * (t - grid_.t0_s)); }
  /// The same with the inertia asymmetry's wobble c [kSpinWobbleSize] (WobbledRotation).
  template <typename C>
  Mat3 RotationAt(const T& t, const C* wobble) const;

  /// R_NED_B from a state and the roll psi [rad] of body +y from its reference y.
  static Mat3 Rotation(const SpinState<T>& s, const T& psi) {
    using std::cos;
    using std::sin;
    const Vec3 z_ref = s.e.cross(s.y);
    const Vec3 y_b = s.y * cos(psi) + z_ref * sin(psi);
    Mat3 R;
    R.col(0) = s.e;
    R.col(1) = y_b;
    R.col(2) = s.e.cross(y_b);
    return R;
  }

  const T& spin_rate() const { return n_; }
  const T& log_torque() const { return log_torque_; }
  const SpinGrid& grid() const { return grid_; }
  const SpinState<T>& FinalState() const { return states_.back(); }
  /// False when the integration left the finite numbers (a step too long for the torque, an
  /// implausible node): a NaN or an infinity, once reached, stays to the final state.
  bool Finite() const {
    const SpinState<T>& s = states_.back();
    for (int a = 0; a < 3; ++a)
      if (!FiniteOf(s.e(a)) || !FiniteOf(s.y(a)) || !FiniteOf(s.h(a))) return false;
    return FiniteOf(n_) && FiniteOf(log_torque_);
  }
  /// The integrated state at grid point k in [0, grid().steps] (no bounds check beyond assert).
  const SpinState<T>& GridState(int k) const { return states_[static_cast<size_t>(k)]; }

 private:
  static double ScalarOf(const double& v) { return v; }
  template <typename J>
  static double ScalarOf(const J& v) {
    return v.a;
  }
  static bool FiniteOf(const double& v) { return std::isfinite(v); }
  template <typename J>
  static bool FiniteOf(const J& v) {
    return std::isfinite(v.a) && v.v.allFinite();
  }

  const SpinGrid& grid_;
  T n_, log_torque_;
  std::vector<SpinState<T>> states_;
  std::vector<SpinState<T>> rates_;
};

/// The transverse inertia asymmetry's wobble, to first order (the estimator's body is otherwise
/// axisymmetric). With principal transverse inertias I_t (1 +- a), the larger along u1 at phi0
/// from body +y towards +z, the transverse body rate is H's part over each inertia,
///   omega_perp = h_perp - a Refl_u1(h_perp)  (h_perp = h - e (e . h), Refl_u(v) = 2 (v . u) u - v),
/// so that de/dt gains a e x Refl_u1(h_perp). Refl_u1(h_perp) turns at
///   Phi' = 2 n - e . h  [rad/s]
/// in the non-rolling frame (twice the roll, less h_perp's own turn there at e . h): integrated
/// over a turn at a nearly constant h, the axis shifts by
///   de = [c1 Refl + c2 (e x Refl)] / Phi',  Refl = Refl_yB(h_perp),  c = a (cos 2 phi0, sin 2 phi0)
/// a bounded oscillation at Phi' (no secular term: the mean axis is the axisymmetric model's).
/// The roll oscillates too: I_a domega_x/dt = 2 a I_t omega_1 omega_2 (Euler), whose double
/// integral over the turn of h_perp against body +y, at Theta' = 2 n - 2 e . h, is
///   dpsi = (I_t / I_a) [c1 (-2 h_y h_z) + c2 (h_y^2 - h_z^2)] / Theta'^2,
/// h_y, h_z the body-axis components of h_perp and I_t / I_a = n / (e . h) (the model's h carries
/// it). The body turns by the rotation vector (NED)
///   dtheta = e x de + e dpsi = [c1 (e x Refl) - c2 Refl] / Phi' + e dpsi.
/// Both are the mean motion's departures: the axisymmetric model's n and psi are the means.
/// Neglected: de's turn with the frame (|de/dt| / Phi', ~0.5% on A09.209-1), terms of order a^2
/// and the slow part of H's body ellipse (order a I_a / I_t). A09.209-1's 0.8%
/// (configs/sim/a09_209_1_mismatch.yaml): |h_perp| 0.31 rad/s, Phi' 70 rad/s: the axis 3.6e-5
/// rad (0.002 deg) at 11 Hz, the roll about half that; tests/models/spin_dynamics_test.cc checks
/// both against the rigid body.
inline constexpr int kSpinWobbleSize = 2;  ///< c1, c2 (file comment above SpinWobbleBasis)
/// Below this |Phi'| [rad/s] the wobble is not a fast oscillation and the model leaves it out.
inline constexpr double kSpinWobbleMinRate_rad_s = 1.0;

/// The 3 x 2 matrix D with dtheta = D c (NED, per unit c) at state s and roll psi [rad] of body +y
/// from s.y, spin rate n [rad/s]. The axis part is zero where |Phi'| < kSpinWobbleMinRate_rad_s,
/// the roll part where |Theta'| is, or where e . h is not of n's sign (no axial inertia to turn).
/// The same from the body axes: the axis e and body +y y_b (NED, the columns of R_NED_B), h and n.
template <typename T>
Eigen::Matrix<T, 3, kSpinWobbleSize> SpinWobbleBasis(const Eigen::Matrix<T, 3, 1>& e, const Eigen::Matrix<T, 3, 1>& y_b,
                                                     const Eigen::Matrix<T, 3, 1>& h, const T& n) {
  using std::abs;
  using Vec3 = Eigen::Matrix<T, 3, 1>;
  Eigen::Matrix<T, 3, kSpinWobbleSize> D = Eigen::Matrix<T, 3, kSpinWobbleSize>::Zero();
  const T eh = e.dot(h);
  const T rate = 2.0 * n - eh;
  if (!(abs(rate) >= kSpinWobbleMinRate_rad_s)) return D;
  const Vec3 h_perp = h - e * eh;
  const T hy = h_perp.dot(y_b);
  const Vec3 refl = y_b * (2.0 * hy) - h_perp;
  const Vec3 e_refl = e.cross(refl);
  D.col(0) = e_refl / rate;
  D.col(1) = -refl / rate;
  const T roll_rate = 2.0 * (n - eh);
  if (abs(roll_rate) >= kSpinWobbleMinRate_rad_s && eh * n > 0.0) {
    const T hz = h_perp.dot(e.cross(y_b));
    const T k = (n / eh) / (roll_rate * roll_rate);
    D.col(0) += e * (k * (-2.0 * hy * hz));
    D.col(1) += e * (k * (hy * hy - hz * hz));
  }
  return D;
}
template <typename T>
Eigen::Matrix<T, 3, kSpinWobbleSize> SpinWobbleBasis(const SpinState<T>& s, const T& psi, const T& n) {
  using std::cos;
  using std::sin;
  return SpinWobbleBasis<T>(s.e, Eigen::Matrix<T, 3, 1>(s.y * cos(psi) + s.e.cross(s.y) * sin(psi)), s.h, n);
}

/// A vector (NED) turned by the small rotation vector d (NED) [rad], as (I + [d]x + [d]x^2 / 2) v
/// (its length kept to |d|^3, ~1e-13 for the wobble).
template <typename T>
Eigen::Matrix<T, 3, 1> TurnedVector(const Eigen::Matrix<T, 3, 1>& v, const Eigen::Matrix<T, 3, 1>& d) {
  Eigen::Matrix<T, 3, 3> K;
  K << T(0.0), -d(2), d(1), d(2), T(0.0), -d(0), -d(1), d(0), T(0.0);
  return v + K * v + (K * (K * v)) * 0.5;
}

/// R turned by the same rotation, column by column (orthonormal to |d|^3): TurnedBy(R, d).col(k) =
/// TurnedVector(R.col(k), d), so that a body axis alone can be turned without the roll's
/// trigonometry.
template <typename T>
Eigen::Matrix<T, 3, 3> TurnedBy(const Eigen::Matrix<T, 3, 3>& R, const Eigen::Matrix<T, 3, 1>& d) {
  Eigen::Matrix<T, 3, 3> out;
  for (int k = 0; k < 3; ++k) out.col(k) = TurnedVector(Eigen::Matrix<T, 3, 1>(R.col(k)), d);
  return out;
}

/// R_NED_B of the asymmetric body: the axisymmetric R (from s and psi) turned by dtheta = D c.
/// (R = Rotation(s, psi): its columns are the body axes SpinWobbleBasis needs.)
template <typename T, typename C>
Eigen::Matrix<T, 3, 3> WobbledRotation(const Eigen::Matrix<T, 3, 3>& R, const SpinState<T>& s, const T& n,
                                       const C* c) {
  return TurnedBy(R, Eigen::Matrix<T, 3, 1>(SpinWobbleBasis<T>(R.col(0), R.col(1), s.h, n) *
                                           Eigen::Matrix<T, kSpinWobbleSize, 1>(T(c[0]), T(c[1]))));
}

template <typename T>
template <typename C>
typename SpinTrack<T>::Mat3 SpinTrack<T>::RotationAt(const T& t, const C* wobble) const {
  const SpinState<T> s = StateAt(t);
  return WobbledRotation(Rotation(s, n_ * (t - grid_.t0_s)), s, n_, wobble);
}

/// A node (q [x, y, z, w], rate [h_NED, n, log torque offset 0]) at time t [s] on the torque-free
/// closed form.
inline void NodeFromConing(const ConingParams<double>& params, double t_s, double* q, double* rate) {
  const Eigen::Matrix3d R = RotationNedFromBody(params, t_s);
  const Eigen::Quaterniond Q(R);
  q[0] = Q.x();
  q[1] = Q.y();
  q[2] = Q.z();
  q[3] = Q.w();
  const Eigen::Vector3d L = params.L_NED.normalized();
  const Eigen::Vector3d h = params.precession_rate_rad_s * L;
  rate[0] = h(0);
  rate[1] = h(1);
  rate[2] = h(2);
  rate[kSpinNodeRateN] = params.precession_rate_rad_s * std::cos(params.half_cone_rad) +
                         params.relative_spin_rate_rad_s;
  rate[kSpinNodeRateLogTorque] = 0.0;
}

/// A node (q, rate) from a track's state at t [s] (double): the body attitude there becomes the
/// node's roll reference.
inline void NodeFromTrack(const SpinTrack<double>& track, double t_s, double* q, double* rate) {
  const SpinState<double> s = track.StateAt(t_s);
  const Eigen::Matrix3d R = track.RotationAt(t_s);
  const Eigen::Quaterniond Q(R);
  q[0] = Q.x();
  q[1] = Q.y();
  q[2] = Q.z();
  q[3] = Q.w();
  rate[0] = s.h(0);
  rate[1] = s.h(1);
  rate[2] = s.h(2);
  rate[kSpinNodeRateN] = track.spin_rate();
  rate[kSpinNodeRateLogTorque] = track.log_torque();
}

}  // namespace spinaxis
