// \brief Rigid-body attitude propagation (conventions and accuracy in rigid_body.h).
#include "models/rigid_body.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

using State7 = Eigen::Matrix<double, 7, 1>;  // [qw, qx, qy, qz, wx, wy, wz]

State7 Pack(const Eigen::Quaterniond& q_NED_B, const Eigen::Vector3d& omega_B) {
  State7 y;
  y << q_NED_B.w(), q_NED_B.x(), q_NED_B.y(), q_NED_B.z(), omega_B;
  return y;
}

Eigen::Quaterniond QuaternionOf(const State7& y) {
  return Eigen::Quaterniond(y(0), y(1), y(2), y(3));  // (w, x, y, z)
}

void Renormalise(State7& y) { y.head<4>() /= y.head<4>().norm(); }

std::string Num(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}

void RequirePositiveFinite(double value, const char* name) {
  if (!(std::isfinite(value) && value > 0.0))
    throw InputError(std::string("rigid body options: ") + name + " = " + Num(value) +
                     " must be finite and > 0");
}

// One impulsive event, merged from the two option lists.
struct Event {
  double t_s;
  bool is_despin;
  double axial_rate_after_rad_s;
  Eigen::Vector2d delta_transverse_rad_s;
};

void ApplyEvent(const Event& e, State7& y) {
  if (e.is_despin) {
    y(4) = e.axial_rate_after_rad_s;
  } else {
    y(5) += e.delta_transverse_rad_s(0);
    y(6) += e.delta_transverse_rad_s(1);
  }
}

// Dormand-Prince 5(4) coefficients (Dormand & Prince 1980; dense output from Hairer, Norsett &
// Wanner, "Solving ODEs I", routine DOPRI5).
constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
constexpr double a21 = 1.0 / 5;
constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                 a54 = -212.0 / 729;
constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                 a65 = -5103.0 / 18656;
constexpr double a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784,
                 a76 = 11.0 / 84;
constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                 e6 = 22.0 / 525, e7 = -1.0 / 40;
constexpr double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                 d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                 d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;

}  // namespace

void RigidBodyOptions::Check() const {
  RequirePositiveFinite(step_s, "step_s [s]");
  RequirePositiveFinite(rel_tol, "rel_tol");
  RequirePositiveFinite(abs_tol, "abs_tol");
  RequirePositiveFinite(initial_step_s, "initial_step_s [s]");
  RequirePositiveFinite(max_step_s, "max_step_s [s]");
  RequirePositiveFinite(min_step_s, "min_step_s [s]");
  if (!(min_step_s <= initial_step_s && initial_step_s <= max_step_s))
    throw InputError("rigid body options: need min_step_s <= initial_step_s <= max_step_s, got " +
                     Num(min_step_s) + ", " + Num(initial_step_s) + ", " + Num(max_step_s) +
                     " [s]");
  if (max_steps <= 0)
    throw InputError("rigid body options: max_steps = " + std::to_string(max_steps) +
                     " must be > 0");
  for (size_t i = 0; i < despins.size(); ++i) {
    if (!std::isfinite(despins[i].t_s) || !std::isfinite(despins[i].axial_rate_after_rad_s))
      throw InputError("rigid body options: despins[" + std::to_string(i) +
                       "] has a non-finite time or rate");
  }
  for (size_t i = 0; i < nutation_kicks.size(); ++i) {
    if (!std::isfinite(nutation_kicks[i].t_s) ||
        !nutation_kicks[i].delta_transverse_rate_B_rad_s.allFinite())
      throw InputError("rigid body options: nutation_kicks[" + std::to_string(i) +
                       "] has a non-finite time or rate change");
  }
}

RigidBodyPropagator::RigidBodyPropagator(const Eigen::Matrix3d& inertia_B_kgm2,
                                         RigidBodyOptions options, TorqueFunction torque_B_Nm)
    : inertia_(inertia_B_kgm2), options_(std::move(options)), torque_(std::move(torque_B_Nm)) {
  options_.Check();
  if (!inertia_.allFinite()) throw InputError("rigid body: inertia tensor has non-finite entries");
  const double scale = inertia_.cwiseAbs().maxCoeff();
  if (!(scale > 0.0)) throw InputError("rigid body: inertia tensor is zero");
  if ((inertia_ - inertia_.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw InputError("rigid body: inertia tensor is not symmetric (to 1e-9 relative)");
  inertia_ = 0.5 * (inertia_ + inertia_.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(inertia_);
  const Eigen::Vector3d m = eig.eigenvalues();  // ascending
  if (!(m(0) > 0.0))
    throw InputError(
        "rigid body: inertia tensor is not positive definite (smallest principal "
        "moment " +
        Num(m(0)) + " kg m^2)");
  if (m(2) > (m(0) + m(1)) * (1.0 + 1e-12))
    throw InputError("rigid body: principal moments " + Num(m(0)) + ", " + Num(m(1)) + ", " +
                     Num(m(2)) +
                     " kg m^2 violate the triangle inequality (no rigid body has them)");
  inertia_inv_ = inertia_.inverse();
}

Eigen::Matrix<double, 7, 1> RigidBodyPropagator::Derivative(double t_s, const State7& y) const {
  const Eigen::Vector3d w = y.tail<3>();
  Eigen::Vector3d tau = -w.cross(inertia_ * w);
  if (torque_) {
    const Eigen::Quaterniond q_unit = QuaternionOf(y).normalized();
    tau += torque_(t_s, q_unit, w);
  }
  State7 dy;
  // 0.5 q (x) (0, w): scalar -0.5 v.w, vector 0.5 (s w + v x w)
  const double s = y(0);
  const Eigen::Vector3d v = y.segment<3>(1);
  dy(0) = -0.5 * v.dot(w);
  dy.segment<3>(1) = 0.5 * (s * w + v.cross(w));
  dy.tail<3>() = inertia_inv_ * tau;
  return dy;
}

std::vector<RigidBodyState> RigidBodyPropagator::Propagate(const RigidBodyState& initial,
                                                           const std::vector<double>& times_s,
                                                           PropagationStats* stats) const {
  // ---- Validate. ----
  if (!std::isfinite(initial.t_s) || !initial.q_NED_B.coeffs().allFinite() ||
      !initial.omega_B_rad_s.allFinite())
    throw InputError("rigid body: initial state has non-finite entries");
  const double qn = initial.q_NED_B.norm();
  if (std::abs(qn - 1.0) > 1e-6)
    throw InputError("rigid body: initial q_NED_B has norm " + Num(qn) +
                     ", must be unit (to 1e-6)");
  double prev = initial.t_s;
  for (size_t i = 0; i < times_s.size(); ++i) {
    if (!std::isfinite(times_s[i]) || times_s[i] < prev)
      throw InputError("rigid body: requested time [" + std::to_string(i) +
                       "] = " + Num(times_s[i]) + " s is not finite or is before " + Num(prev) +
                       " s (times must be non-decreasing and >= the initial time)");
    prev = times_s[i];
  }

  std::vector<Event> events;
  for (const auto& d : options_.despins)
    if (d.t_s >= initial.t_s)
      events.push_back({d.t_s, true, d.axial_rate_after_rad_s, Eigen::Vector2d::Zero()});
  for (const auto& k : options_.nutation_kicks)
    if (k.t_s >= initial.t_s)
      events.push_back({k.t_s, false, 0.0, k.delta_transverse_rate_B_rad_s});
  std::stable_sort(events.begin(), events.end(),
                   [](const Event& a, const Event& b) { return a.t_s < b.t_s; });

  PropagationStats local_stats;
  PropagationStats& st = stats ? *stats : local_stats;
  st = PropagationStats{};

  State7 y = Pack(initial.q_NED_B, initial.omega_B_rad_s);
  Renormalise(y);
  double t = initial.t_s;
  size_t next_event = 0;

  auto check_finite = [&](const State7& s, double at) {
    if (!s.allFinite())
      throw ComputationError("rigid body: state became non-finite at t = " + Num(at) +
                             " s (torque too large or step too long?)");
  };
  auto count_step = [&]() {
    if (++st.steps_accepted + st.steps_rejected > options_.max_steps)
      throw ComputationError(
          "rigid body: more than max_steps = " + std::to_string(options_.max_steps) +
          " steps; raise max_steps, "
          "loosen the tolerance or lengthen the step");
  };

  // ---- RK4: integrate [t, t_end] in n equal steps <= step_s. ----
  auto rk4_to = [&](double t_end) {
    const double span = t_end - t;
    if (span <= 0.0) return;
    const long n = std::max(1L, static_cast<long>(std::ceil(span / options_.step_s - 1e-9)));
    const double h = span / static_cast<double>(n);
    const double t0 = t;
    for (long i = 0; i < n; ++i) {
      const double ti = t0 + h * static_cast<double>(i);
      const State7 k1 = Derivative(ti, y);
      const State7 k2 = Derivative(ti + 0.5 * h, y + (0.5 * h) * k1);
      const State7 k3 = Derivative(ti + 0.5 * h, y + (0.5 * h) * k2);
      const State7 k4 = Derivative(ti + h, y + h * k3);
      y += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      Renormalise(y);
      st.derivative_evaluations += 4;
      count_step();
      check_finite(y, ti + h);
    }
    t = t_end;
  };

  // ---- DP45 with dense output. ----
  double h_dp = options_.initial_step_s;
  bool have_k1 = false;
  State7 k1_dp;
  // Dense output of the last accepted step [t_prev, t].
  double dense_t0 = t, dense_h = 0.0;
  State7 r1, r2, r3, r4, r5;
  bool have_dense = false;

  auto dp_error_norm = [&](const State7& y0, const State7& y1, const State7& err) {
    double sum = 0.0;
    for (int i = 0; i < 7; ++i) {
      const double sc =
          options_.abs_tol + options_.rel_tol * std::max(std::abs(y0(i)), std::abs(y1(i)));
      sum += (err(i) / sc) * (err(i) / sc);
    }
    return std::sqrt(sum / 7.0);
  };

  // One accepted DP45 step from t, not past t_stop; fills the dense output.
  auto dp_step = [&](double t_stop) {
    if (!have_k1) {
      k1_dp = Derivative(t, y);
      ++st.derivative_evaluations;
      have_k1 = true;
    }
    while (true) {
      bool hits_stop = false;
      double h = std::min(h_dp, options_.max_step_s);
      if (t + h >= t_stop || t_stop - (t + h) < 1e-12 * std::max(1.0, std::abs(t_stop))) {
        h = t_stop - t;
        hits_stop = true;
      }
      const State7& k1 = k1_dp;
      const State7 k2 = Derivative(t + c2 * h, y + h * (a21 * k1));
      const State7 k3 = Derivative(t + c3 * h, y + h * (a31 * k1 + a32 * k2));
      const State7 k4 = Derivative(t + c4 * h, y + h * (a41 * k1 + a42 * k2 + a43 * k3));
      const State7 k5 = Derivative(t + c5 * h, y + h * (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4));
      const State7 k6 =
          Derivative(t + h, y + h * (a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5));
      const State7 y5 = y + h * (a71 * k1 + a73 * k3 + a74 * k4 + a75 * k5 + a76 * k6);
      const State7 k7 = Derivative(t + h, y5);
      st.derivative_evaluations += 6;
      const State7 err = h * (e1 * k1 + e3 * k3 + e4 * k4 + e5 * k5 + e6 * k6 + e7 * k7);
      const double en = y5.allFinite() ? dp_error_norm(y, y5, err) : 1e300;
      if (en <= 1.0) {
        // Dense output (Hairer's CONTD5), built before renormalising the endpoint.
        r1 = y;
        r2 = y5 - y;
        r3 = h * k1 - r2;
        r4 = r2 - h * k7 - r3;
        r5 = h * (d1 * k1 + d3 * k3 + d4 * k4 + d5 * k5 + d6 * k6 + d7 * k7);
        dense_t0 = t;
        dense_h = h;
        have_dense = true;
        y = y5;
        Renormalise(y);
        t = hits_stop ? t_stop : t + h;
        // FSAL: k7 is f at the endpoint before renormalisation, which changes |q| only by
        // ~tol (the torque always sees a unit quaternion), so it is reused as the next k1.
        k1_dp = k7;
        count_step();
        check_finite(y, t);
        const double fac = en > 0.0 ? 0.9 * std::pow(en, -0.2) : 5.0;
        const double new_h = h * std::clamp(fac, 0.2, 5.0);
        // Do not let a short step forced by a stop shrink the next one.
        h_dp = hits_stop ? std::max(h_dp, new_h) : new_h;
        return;
      }
      ++st.steps_rejected;
      if (st.steps_accepted + st.steps_rejected > options_.max_steps)
        throw ComputationError("rigid body: more than max_steps = " +
                               std::to_string(options_.max_steps) + " DP45 steps");
      h_dp = h * std::clamp(0.9 * std::pow(en, -0.2), 0.2, 1.0);
      if (h_dp < options_.min_step_s)
        throw ComputationError("rigid body: DP45 step " + Num(h_dp) +
                               " s below min_step_s at t = " + Num(t) +
                               " s (tolerance too tight or torque too stiff)");
    }
  };

  auto dense_at = [&](double ts) {
    const double th = (ts - dense_t0) / dense_h;
    const double th1 = 1.0 - th;
    State7 out = r1 + th * (r2 + th1 * (r3 + th * (r4 + th1 * r5)));
    Renormalise(out);
    return out;
  };

  std::vector<RigidBodyState> out;
  out.reserve(times_s.size());
  auto emit_state = [&](double ts, const State7& s) {
    RigidBodyState r;
    r.t_s = ts;
    r.q_NED_B = QuaternionOf(s);
    r.omega_B_rad_s = s.tail<3>();
    out.push_back(r);
  };
  size_t next_sample = 0;

  // DP45: advance to exactly `stop`, emitting the samples strictly before `stop` from the
  // dense output of the steps that pass them.
  auto dp_to = [&](double stop) {
    while (t < stop) {
      dp_step(stop);
      while (have_dense && next_sample < times_s.size() && times_s[next_sample] < stop &&
             times_s[next_sample] <= t) {
        emit_state(times_s[next_sample], dense_at(times_s[next_sample]));
        ++next_sample;
      }
    }
  };

  auto apply_events_at_t = [&]() {
    while (next_event < events.size() && events[next_event].t_s <= t) {
      ApplyEvent(events[next_event], y);
      ++next_event;
      have_k1 = false;     // the derivative jumps
      have_dense = false;  // no interpolation across an event
    }
  };
  apply_events_at_t();

  while (next_sample < times_s.size()) {
    const double event_t = next_event < events.size() ? events[next_event].t_s
                                                      : std::numeric_limits<double>::infinity();
    if (options_.method == RigidBodyMethod::kRk4Fixed) {
      rk4_to(std::min(event_t, times_s[next_sample]));
    } else {
      dp_to(std::min(event_t, times_s.back()));
    }
    apply_events_at_t();  // right-continuous: a sample at an event time sees the new state
    while (next_sample < times_s.size() && times_s[next_sample] == t) {
      emit_state(t, y);
      ++next_sample;
    }
  }
  return out;
}

Eigen::Vector3d AngularMomentumNed(const Eigen::Matrix3d& inertia_B_kgm2,
                                   const RigidBodyState& state) {
  return state.q_NED_B.normalized().toRotationMatrix() * (inertia_B_kgm2 * state.omega_B_rad_s);
}

double RotationalKineticEnergy(const Eigen::Matrix3d& inertia_B_kgm2, const RigidBodyState& state) {
  return 0.5 * state.omega_B_rad_s.dot(inertia_B_kgm2 * state.omega_B_rad_s);
}

}  // namespace spinaxis
