// \brief Tests of the non-rolling-frame spin dynamics (models/spin_dynamics.h) against independent
// implementations: the torque-free closed form (models/coning.h), the full rigid-body propagator
// with the aero torque (models/rigid_body.h, models/aero_torque.h) along a ballistic trajectory
// (models/trajectory.h), central differences for the ceres::Jet derivatives, and a fine-grid track
// for the Hermite interpolation.
#include "models/spin_dynamics.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>
#include <vector>

#include "models/aero_torque.h"
#include "models/coning.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/rigid_body.h"
#include "models/trajectory.h"

namespace spinaxis {
namespace {

constexpr double kSpinRate_rad_s = 2.0 * kPi / 0.175;  // body spin omega_x [rad/s]

// Rotation angle [rad] between two attitudes (body -> NED).
double AngleBetween(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  return Eigen::AngleAxisd(R_a.transpose() * R_b).angle();
}

// Angle [rad] between two unit vectors (atan2 form: accurate for small angles).
double VectorAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

SpinAeroSample NoFlow(double /*t_s*/) { return SpinAeroSample{}; }  // speed_factor 0: no torque

// ---- 1. Torque-free: the closed form of models/coning.h. ----

// L at el 70 deg, az 106 deg (NEU), half cone 26 deg, precession period 8.671 s, body spin
// period 0.175 s (w_r = omega_x - w_p cos alpha), t_ref 200 s.
ConingParams<double> TorqueFreeParams() {
  ConingParams<double> p;
  p.L_NED = NedFromNeu<double>(UnitNFromElAz(DegToRad(70.0), DegToRad(106.0)));
  p.half_cone_rad = DegToRad(26.0);
  p.precession_rate_rad_s = 2.0 * kPi / 8.671;
  p.relative_spin_rate_rad_s =
      kSpinRate_rad_s - p.precession_rate_rad_s * std::cos(p.half_cone_rad);
  p.precession_phase_rad = 0.4;
  p.spin_phase_rad = 1.1;
  p.t_ref_s = 200.0;
  return p;
}

// Worst attitude error [rad] of a torque-free track against the closed form over [t_a, t_b],
// sampled every 0.0137 s (not commensurate with the 0.05 s grid: most samples fall between
// grid points) plus both ends.
double WorstTorqueFreeError(const SpinTrack<double>& track, const ConingParams<double>& params,
                            double t_a, double t_b, double* worst_rate_error = nullptr) {
  std::vector<double> times;
  for (double t = t_a; t < t_b; t += 0.0137) times.push_back(t);
  times.push_back(t_b);
  double worst = 0.0, worst_rate = 0.0;
  for (double t : times) {
    worst = std::max(worst, AngleBetween(track.RotationAt(t), RotationNedFromBody(params, t)));
    const SpinState<double> s = track.StateAt(t);
    // h = w_p L is the angular momentum / I_t of the closed form; de/dt = h x e.
    worst_rate = std::max(worst_rate,
                          (s.h - params.precession_rate_rad_s * params.L_NED.normalized()).norm());
    worst = std::max(worst, VectorAngle(s.e, AxisNed(params, t)));
  }
  if (worst_rate_error != nullptr) *worst_rate_error = worst_rate;
  return worst;
}

TEST(SpinDynamicsTorqueFree, ForwardTrackMatchesClosedForm) {
  const ConingParams<double> params = TorqueFreeParams();
  double q[kSpinNodeQSize], rate[kSpinNodeRateSize];
  NodeFromConing(params, 200.0, q, rate);
  // The node's spin rate is the closed form's total axial rate omega_x.
  EXPECT_NEAR(rate[3], BodyAngularVelocity_B(params, 200.0)(0), 1e-12);
  EXPECT_NEAR(rate[3], kSpinRate_rad_s, 1e-12);
  const SpinGrid grid = SpinGrid::Make(200.0, 230.0, 0.05, NoFlow);
  EXPECT_EQ(grid.steps, 600);
  EXPECT_DOUBLE_EQ(grid.EndTime(), 230.0);
  const double aero[kSpinAeroSize] = {0.0, 0.0, 0.0};
  const SpinTrack<double> track(grid, SpinStateFromNode(q, rate), rate[3], aero);
  for (double t : {200.0, 211.3, 230.0})
    EXPECT_DOUBLE_EQ(track.spin_rate(), BodyAngularVelocity_B(params, t)(0));
  double worst_rate = 0.0;
  const double worst = WorstTorqueFreeError(track, params, 200.0, 230.0, &worst_rate);
  // Measured: 1.45e-7 rad over 30 s (the RK4 global error over 600 steps; the Hermite adds
  // only ~(w_p h)^4 / 384 = 4e-9 rad between grid points).
  std::printf("torque-free forward 30 s, step 0.05 s: worst attitude error %.3g rad\n", worst);
  EXPECT_LT(worst, 1e-6) << "worst attitude error [rad] against the closed form over 30 s";
  EXPECT_LT(worst_rate, 1e-12) << "h must stay w_p L exactly without torque";
}

TEST(SpinDynamicsTorqueFree, BackwardTrackMatchesClosedForm) {
  const ConingParams<double> params = TorqueFreeParams();
  double q[kSpinNodeQSize], rate[kSpinNodeRateSize];
  NodeFromConing(params, 200.0, q, rate);
  const SpinGrid grid = SpinGrid::Make(200.0, 170.0, 0.05, NoFlow);
  EXPECT_LT(grid.step_s, 0.0);
  EXPECT_EQ(grid.steps, 600);
  const double aero[kSpinAeroSize] = {0.0, 0.0, 0.0};
  const SpinTrack<double> track(grid, SpinStateFromNode(q, rate), rate[3], aero);
  const double worst = WorstTorqueFreeError(track, params, 170.0, 200.0);
  EXPECT_LT(worst, 1e-6) << "worst attitude error [rad] of the backward track over 30 s";
}

// NodeFromConing and NodeFromTrack agree on the torque-free motion (the conversions both ways).
TEST(SpinDynamicsTorqueFree, NodeFromTrackMatchesNodeFromConing) {
  const ConingParams<double> params = TorqueFreeParams();
  double q0[kSpinNodeQSize], rate0[kSpinNodeRateSize];
  NodeFromConing(params, 200.0, q0, rate0);
  const SpinGrid grid = SpinGrid::Make(200.0, 220.0, 0.05, NoFlow);
  const double aero[kSpinAeroSize] = {0.0, 0.0, 0.0};
  const SpinTrack<double> track(grid, SpinStateFromNode(q0, rate0), rate0[3], aero);
  for (double t : {200.0, 207.123, 215.0, 220.0}) {
    double q_track[kSpinNodeQSize], rate_track[kSpinNodeRateSize];
    double q_cf[kSpinNodeQSize], rate_cf[kSpinNodeRateSize];
    NodeFromTrack(track, t, q_track, rate_track);
    NodeFromConing(params, t, q_cf, rate_cf);
    const Eigen::Quaterniond Q_track(q_track[3], q_track[0], q_track[1], q_track[2]);
    const Eigen::Quaterniond Q_cf(q_cf[3], q_cf[0], q_cf[1], q_cf[2]);
    EXPECT_NEAR(Q_track.norm(), 1.0, 1e-12);
    EXPECT_LT(Q_track.angularDistance(Q_cf), 1e-6) << "t = " << t;
    for (int i = 0; i < kSpinNodeRateSize; ++i) EXPECT_NEAR(rate_track[i], rate_cf[i], 1e-12);
    // A track restarted from that node continues the same closed-form motion (psi0 = 0 there).
    const SpinGrid g2 = SpinGrid::Make(t, t + 5.0, 0.05, NoFlow);
    const SpinTrack<double> restarted(g2, SpinStateFromNode(q_track, rate_track), rate_track[3],
                                      aero);
    EXPECT_LT(WorstTorqueFreeError(restarted, params, t, t + 5.0), 1e-6) << "t = " << t;
  }
}

// ---- 1b. The transverse inertia asymmetry's wobble (WobbledRotation) against the rigid body. ----

// Torque-free rigid body with I = diag(I_a, I_t (1 + a), I_t (1 - a)) (body +y the larger: c =
// (a, 0)), or with I_yy = I_zz = I_t and the product I_yz = a I_t (the principal axes at 45 deg:
// c = (0, a)); H_perp / I_t 0.3 rad/s at 45 deg between the principal transverse axes (where the
// axial rate's oscillation passes its mean, so that omega_x(t0) is the mean n), over 5 s at 1 ms; the
// axisymmetric track starts from the truth turned back by the wobble there. The mean motions
// part at order a^2 (the precession rate: 3e-5 rad/s at a = 0.01, 4x less at half of it, which a
// fit absorbs in h), so the comparison is of the fast part: each error's departure from its mean
// over one wobble period (2 pi / Phi'). Returns the RMS of that part, of the axis direction's
// error and of the attitude's (rotation vector, roll included) [rad], for the track alone and
// with the wobble.
struct WobbleComparison {
  double axis_plain = 0.0, axis_wobbled = 0.0, attitude_plain = 0.0, attitude_wobbled = 0.0;
};
WobbleComparison CompareWobble(double a, double I_a_kgm2, bool product = false) {
  const double I_t = 75.0;
  Eigen::Matrix3d inertia_B = Eigen::Vector3d(I_a_kgm2, I_t * (1.0 + a), I_t * (1.0 - a)).asDiagonal();
  if (product) {
    inertia_B(1, 1) = inertia_B(2, 2) = I_t;
    inertia_B(1, 2) = inertia_B(2, 1) = a * I_t;
  }
  RigidBodyOptions options;
  options.method = RigidBodyMethod::kDormandPrince45;
  options.rel_tol = options.abs_tol = 1e-13;
  const RigidBodyPropagator propagator(inertia_B, options, nullptr);
  RigidBodyState s0;
  s0.t_s = 100.0;
  s0.q_NED_B = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.5, 1.0).normalized()));
  const double A = 0.3;  // |h_perp| [rad/s]: H_perp / I_t at 45 deg in the body
  // H_perp = I_t A along the bisector of the principal axes: at 45 deg between body +y and +z,
  // or along body +y when they are at 45 deg.
  const Eigen::Vector3d H_B = product ? Eigen::Vector3d(0.0, I_t * A, 0.0)
                                      : Eigen::Vector3d(0.0, I_t * A / std::sqrt(2.0), I_t * A / std::sqrt(2.0));
  s0.omega_B_rad_s(0) = kSpinRate_rad_s;
  s0.omega_B_rad_s.tail<2>() = inertia_B.bottomRightCorner<2, 2>().inverse() * H_B.tail<2>();
  const double dt = 1e-3;
  std::vector<double> times;
  for (int k = 0; k <= 5000; ++k) times.push_back(100.0 + k * dt);
  const std::vector<RigidBodyState> truth = propagator.Propagate(s0, times);

  const double c[kSpinWobbleSize] = {product ? 0.0 : a, product ? a : 0.0};
  const Eigen::Matrix3d R0 = s0.q_NED_B.toRotationMatrix();
  const Eigen::Vector3d h0 = R0 * inertia_B * s0.omega_B_rad_s / I_t;
  const SpinState<double> st0{R0.col(0), R0.col(1), h0};
  const Eigen::Vector3d d0 = SpinWobbleBasis(st0, 0.0, s0.omega_B_rad_s(0)) * Eigen::Vector2d(c[0], c[1]);
  const Eigen::Matrix3d R_sym0 = Eigen::AngleAxisd(-d0.norm(), d0.normalized()).toRotationMatrix() * R0;
  const Eigen::Quaterniond Q(R_sym0);
  const double q[kSpinNodeQSize] = {Q.x(), Q.y(), Q.z(), Q.w()};
  const double rate[kSpinNodeRateSize] = {h0(0), h0(1), h0(2), s0.omega_B_rad_s(0), 0.0};
  const SpinGrid grid = SpinGrid::Make(100.0, 105.0, 0.025, NoFlow);
  const double aero[kSpinAeroSize] = {0.0, 0.0, 0.0, 0.0};
  const SpinTrack<double> track(grid, q, rate, aero);
  // Errors (NED): the axis's difference, and the rotation vector of R_model^T R_true in NED.
  std::vector<Eigen::Vector3d> axis_plain, axis_wob, att_plain, att_wob;
  const auto rotvec = [](const Eigen::Matrix3d& R_model, const Eigen::Matrix3d& R_true) {
    const Eigen::AngleAxisd aa(R_true * R_model.transpose());
    return Eigen::Vector3d(aa.axis() * aa.angle());
  };
  for (size_t i = 0; i < times.size(); ++i) {
    const Eigen::Matrix3d R_true = truth[i].q_NED_B.toRotationMatrix();
    const Eigen::Matrix3d R_plain = track.RotationAt(times[i]);
    const Eigen::Matrix3d R_wob = track.RotationAt(times[i], c);
    axis_plain.push_back(R_true.col(0) - R_plain.col(0));
    axis_wob.push_back(R_true.col(0) - R_wob.col(0));
    att_plain.push_back(rotvec(R_plain, R_true));
    att_wob.push_back(rotvec(R_wob, R_true));
  }
  const double wobble_rate = 2.0 * s0.omega_B_rad_s(0) - st0.e.dot(h0);
  const int half = static_cast<int>(std::lround(kPi / wobble_rate / dt));
  const auto fast_rms = [&](const std::vector<Eigen::Vector3d>& v) {
    double sum = 0.0;
    int count = 0;
    for (int k = half; k + half < static_cast<int>(v.size()); ++k) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int j = -half; j <= half; ++j) mean += v[static_cast<size_t>(k + j)];
      sum += (v[static_cast<size_t>(k)] - mean / (2 * half + 1)).squaredNorm();
      ++count;
    }
    return std::sqrt(sum / count);
  };
  WobbleComparison out{fast_rms(axis_plain), fast_rms(axis_wob), fast_rms(att_plain), fast_rms(att_wob)};
  std::printf("wobble a %.3f%s, I_t/I_a %.0f: fast part of the axis error %.3g -> %.3g rad, attitude %.3g -> %.3g rad\n",
              a, product ? " (product I_yz)" : "", I_t / I_a_kgm2, out.axis_plain, out.axis_wobbled, out.attitude_plain, out.attitude_wobbled);
  return out;
}

TEST(SpinDynamicsWobble, FollowsTheAsymmetricRigidBody) {
  // I_t / I_a 50 and 10, and the fraction of the fast error left: measured 0.010 and 0.053, the
  // neglected terms of order I_a / I_t.
  for (const auto& [I_a, left] : {std::pair{1.5, 0.02}, std::pair{7.5, 0.1}}) {
    const WobbleComparison w = CompareWobble(0.01, I_a);
    // The axisymmetric track misses the wobble, a |h_perp| / Phi' = 4.2e-5 rad in the axis.
    EXPECT_GT(w.axis_plain, 3.5e-5);
    EXPECT_LT(w.axis_wobbled, left * w.axis_plain);
    EXPECT_LT(w.attitude_wobbled, left * w.attitude_plain);
  }
  // The principal axes at 45 deg (c2): the same.
  const WobbleComparison rotated = CompareWobble(0.01, 1.5, true);
  EXPECT_GT(rotated.axis_plain, 3.5e-5);
  EXPECT_LT(rotated.axis_wobbled, 0.02 * rotated.axis_plain);
  EXPECT_LT(rotated.attitude_wobbled, 0.02 * rotated.attitude_plain);
  // No asymmetry: the wobble is zero and the track is the rigid body's.
  const WobbleComparison none = CompareWobble(0.0, 1.5);
  EXPECT_LT(none.axis_plain, 1e-8);
  EXPECT_EQ(none.axis_plain, none.axis_wobbled);
}

// The wobble's basis vanishes where the spin is slow.
TEST(SpinDynamicsWobble, VanishesWithoutSpin) {
  const SpinState<double> s{Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d(0.1, 0.3, 0.0)};
  EXPECT_TRUE(SpinWobbleBasis(s, 0.3, 0.2).isZero());
  EXPECT_FALSE(SpinWobbleBasis(s, 0.3, 30.0).isZero());
}

// ---- 2. Against the full rigid-body propagator with the aero torque. ----

constexpr double kAxialInertia_kgm2 = 1.5;
constexpr double kTransverseInertia_kgm2 = 75.0;
constexpr double kRestoring_Nm_per_Pa_rad = 0.2;
constexpr double kAltRef_m = 50000.0;

// A sounding-rocket-like ballistic trajectory; the segment starts where the altitude passes
// 44 km on the way up (speed ~1.7 km/s, kappa = k q / I_t ~ 6 1/s^2, falling to ~0.01 1/s^2
// after 20 s at ~75 km).
BallisticTrajectory MakeTrajectory() {
  Geodetic launcher;
  launcher.lat_rad = DegToRad(37.84);
  launcher.lon_rad = DegToRad(-75.48);
  launcher.alt_m = 10.0;
  BallisticParams p;
  p.launch_elevation_rad = DegToRad(80.0);
  p.launch_azimuth_rad = DegToRad(110.0);
  p.burnout_velocity_mps = 1800.0;
  p.apogee_m = 200000.0;
  p.end_time_s = 200.0;
  return BallisticTrajectory(launcher, p);
}

// First time [s] on the way up at which the altitude is alt_m (bisection).
double TimeAtAltitude(const Trajectory& trajectory, double alt_m) {
  double lo = trajectory.StartTime(), hi = 120.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (trajectory.At(mid).position.alt_m < alt_m ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The SpinTrack flow of a trajectory: NED velocity direction, (|v| / 1000 m/s)^2 and
// x = (alt - alt_ref) / 10 km.
SpinAeroSample FlowOf(const Trajectory& trajectory, double t_s) {
  const TrajectoryState st = trajectory.At(t_s);
  const Eigen::Vector3d v_NED = NedFromNeu<double>(st.velocity_N_mps);
  SpinAeroSample s;
  s.v_hat_NED = v_NED.normalized();
  s.speed_factor = std::pow(v_NED.norm() / 1000.0, 2);
  s.damping_factor = 1000.0 / v_NED.norm();
  s.x = (st.position.alt_m - kAltRef_m) / 10000.0;
  return s;
}

// The aero coefficients that reproduce k q / I_t of the exponential atmosphere exactly:
// kappa = exp(a0 - exp(a1) x) s = (k / I_t) 1.225 exp(-alt_ref / 7200) exp(-(alt - alt_ref) / 7200)
//         * 0.5 * 1e6 * (|v| / 1000)^2 = (k / I_t) * 0.5 * rho(alt) |v|^2 = k q / I_t.
std::array<double, kSpinAeroSize> ExponentialAero() {
  return {std::log(kRestoring_Nm_per_Pa_rad / kTransverseInertia_kgm2 * 1.225 * 0.5 * 1e6 *
                   std::exp(-kAltRef_m / 7200.0)),
          std::log(10000.0 / 7200.0), 0.0};
}

TEST(SpinDynamicsAero, TorqueRateEqualsRestoringTorqueOverTransverseInertia) {
  const BallisticTrajectory trajectory = MakeTrajectory();
  const std::array<double, kSpinAeroSize> aero = ExponentialAero();
  AeroTorqueParams ap;
  ap.restoring_Nm_per_Pa_per_rad = kRestoring_Nm_per_Pa_rad;
  // A body whose axis is 90 deg from the flow: |tau| = k q exactly.
  for (double t : {30.0, 45.0, 60.0, 80.0}) {
    const TrajectoryState st = trajectory.At(t);
    const Eigen::Vector3d v_NED = NedFromNeu<double>(st.velocity_N_mps);
    const Eigen::Vector3d axis_NED = v_NED.unitOrthogonal();
    const Eigen::Quaterniond q_NED_B(
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), axis_NED));
    const double tau_Nm =
        AeroTorque_B_Nm(ap, q_NED_B, Eigen::Vector3d::Zero(), v_NED, st.position.alt_m).norm();
    const double kappa = SpinTorqueRate(aero.data(), FlowOf(trajectory, t));
    EXPECT_NEAR(kappa, tau_Nm / kTransverseInertia_kgm2, 1e-12 * kappa) << "t = " << t;
  }
}

struct AeroComparison {
  std::vector<double> worst_attitude_rad;     // SpinTrack vs rigid body, one per step
  double torque_free_departure_rad = 0.0;     // rigid-body axis vs the torque-free closed form
  double kappa_start = 0.0, kappa_end = 0.0;  // k q / I_t at both ends [1/s^2]
  double undamped_worst_rad = 0.0;            // the same SpinTrack with a3 = 0 (last step)
};

// One DP45 rigid-body truth over 20 s from 48 km up, compared with a SpinTrack for each step.
// damping_a3_s: the pitch damping of models/spin_dynamics.h, given to the rigid body as its
// transverse damping k a3 (1000 m/s / |v|) [N m s / (Pa rad)] at each time.
AeroComparison CompareWithRigidBody(const std::vector<double>& steps_s, double damping_a3_s = 0.0) {
  const BallisticTrajectory trajectory = MakeTrajectory();
  const double t0 = TimeAtAltitude(trajectory, 48000.0), t1 = t0 + 20.0;

  // Initial attitude: axis 15 deg off the flow, some roll; body rate: the spin plus a
  // transverse rate of 0.3 rad/s.
  const SpinAeroSample f0 = FlowOf(trajectory, t0);
  const Eigen::Vector3d perp = f0.v_hat_NED.unitOrthogonal();
  const Eigen::Vector3d axis_NED =
      std::cos(DegToRad(15.0)) * f0.v_hat_NED + std::sin(DegToRad(15.0)) * perp;
  const ElAz axis = ElAzFromN(NeuFromNed<double>(axis_NED));
  RigidBodyState s0;
  s0.t_s = t0;
  s0.q_NED_B = Eigen::Quaterniond(RotationNedFromAxisRoll(axis.el_rad, axis.az_rad, 0.8));
  s0.omega_B_rad_s = Eigen::Vector3d(kSpinRate_rad_s, 0.3 * std::cos(2.0), 0.3 * std::sin(2.0));

  const Eigen::Matrix3d inertia_B =
      Eigen::Vector3d(kAxialInertia_kgm2, kTransverseInertia_kgm2, kTransverseInertia_kgm2)
          .asDiagonal();
  RigidBodyOptions options;
  options.method = RigidBodyMethod::kDormandPrince45;
  options.rel_tol = options.abs_tol = 1e-13;
  AeroTorqueParams ap;
  ap.restoring_Nm_per_Pa_per_rad = kRestoring_Nm_per_Pa_rad;
  const TorqueFunction torque = [&](double t_s, const Eigen::Quaterniond& q_NED_B, const Eigen::Vector3d& omega_B) {
    const TrajectoryState st = trajectory.At(t_s);
    const Eigen::Vector3d v_NED = NedFromNeu<double>(st.velocity_N_mps);
    AeroTorqueParams at = ap;
    at.transverse_damping_Nm_s_per_Pa_rad = kRestoring_Nm_per_Pa_rad * damping_a3_s * 1000.0 / v_NED.norm();
    return AeroTorque_B_Nm(at, q_NED_B, omega_B, v_NED, st.position.alt_m);
  };
  const RigidBodyPropagator propagator(inertia_B, options, torque);
  std::vector<double> times;
  for (double t = t0; t < t1; t += 0.0371) times.push_back(t);  // mostly between grid points
  times.push_back(t1);
  const std::vector<RigidBodyState> truth = propagator.Propagate(s0, times);

  AeroComparison out;
  const AxisymmetricInertia inertia{kAxialInertia_kgm2, kTransverseInertia_kgm2};
  const ConingParams<double> torque_free =
      ConingFromState(inertia, s0.q_NED_B.toRotationMatrix(), s0.omega_B_rad_s, t0);
  for (size_t i = 0; i < times.size(); ++i)
    out.torque_free_departure_rad = std::max(
        out.torque_free_departure_rad,
        VectorAngle(truth[i].q_NED_B.toRotationMatrix().col(0), AxisNed(torque_free, times[i])));

  // Node from the propagator's initial state: h = R_NED_B I omega_B / I_t, n = omega_x.
  const double q[kSpinNodeQSize] = {s0.q_NED_B.x(), s0.q_NED_B.y(), s0.q_NED_B.z(), s0.q_NED_B.w()};
  const Eigen::Vector3d h_NED =
      s0.q_NED_B.toRotationMatrix() * inertia_B * s0.omega_B_rad_s / kTransverseInertia_kgm2;
  const double rate[kSpinNodeRateSize] = {h_NED(0), h_NED(1), h_NED(2), s0.omega_B_rad_s(0)};
  std::array<double, kSpinAeroSize> aero = ExponentialAero();
  aero[3] = damping_a3_s;
  std::array<double, kSpinAeroSize> undamped = aero;
  undamped[3] = 0.0;
  for (double step_s : steps_s) {
    const SpinGrid grid =
        SpinGrid::Make(t0, t1, step_s, [&](double t) { return FlowOf(trajectory, t); });
    const SpinTrack<double> track(grid, SpinStateFromNode(q, rate), rate[3], aero.data());
    double worst = 0.0;
    for (size_t i = 0; i < times.size(); ++i)
      worst = std::max(
          worst, AngleBetween(track.RotationAt(times[i]), truth[i].q_NED_B.toRotationMatrix()));
    out.worst_attitude_rad.push_back(worst);
    const SpinTrack<double> undamped_track(grid, SpinStateFromNode(q, rate), rate[3], undamped.data());
    out.undamped_worst_rad = 0.0;
    for (size_t i = 0; i < times.size(); ++i)
      out.undamped_worst_rad = std::max(
          out.undamped_worst_rad, AngleBetween(undamped_track.RotationAt(times[i]), truth[i].q_NED_B.toRotationMatrix()));
    out.kappa_start = SpinTorqueRate(aero.data(), grid.aero.front());
    out.kappa_end = SpinTorqueRate(aero.data(), grid.aero.back());
  }
  return out;
}

// Worst attitude error over 20 s (axis ~15 deg off the flow at 48 km, 1.7 km/s, kappa 6.2 ->
// 0.06 1/s^2, I_a = 1.5, I_t = 75 kg m^2, spin 35.9 rad/s) against the DP45 rigid body
// (tolerance 1e-13), measured:
//   step 0.1 s: 6.4e-5 rad   0.05 s: 4.2e-6 rad   0.025 s: 2.7e-7 rad   0.02 s: 1.1e-7 rad
// (~ step^4: RK4 dominates, the weathervane mode swings the axis at ~2.5 rad/s at the start).
// The torque turns the axis up to 65 deg away from the torque-free cone of the initial state.
TEST(SpinDynamicsAero, MatchesRigidBodyPropagatorWithAeroTorque) {
  const AeroComparison c = CompareWithRigidBody({0.05, 0.02});
  std::printf(
      "aero 20 s: worst attitude error %.3g rad (step 0.05 s), %.3g rad (0.02 s); departure "
      "from torque-free %.1f deg; kappa %.3g -> %.3g 1/s^2\n",
      c.worst_attitude_rad[0], c.worst_attitude_rad[1], RadToDeg(c.torque_free_departure_rad),
      c.kappa_start, c.kappa_end);
  // The test is meaningful: the torque turns the axis far from the torque-free cone...
  EXPECT_GT(c.torque_free_departure_rad, DegToRad(30.0));
  EXPECT_GT(c.kappa_start, 1.0);
  EXPECT_LT(c.kappa_start, 10.0);
  // ...and the non-rolling integration follows the full rigid body (spin included), converging
  // like step^4 (ratio (0.05 / 0.02)^4 = 39).
  EXPECT_LT(c.worst_attitude_rad[0], 1e-5);
  EXPECT_LT(c.worst_attitude_rad[1], 5e-7);
  EXPECT_GT(c.worst_attitude_rad[0] / c.worst_attitude_rad[1], 15.0);
}

// The pitch damping against the rigid body with the same damping moment (a3 = 0.02 s: the
// transverse rate decays at kappa delta ~ 0.07 1/s at the start): the same step^4 agreement,
// and the undamped track misses the damped body by far more.
TEST(SpinDynamicsAero, PitchDampingMatchesTheRigidBodyWithTheSameDampingMoment) {
  const AeroComparison c = CompareWithRigidBody({0.05, 0.02}, 0.02);
  std::printf("damped 20 s: worst attitude error %.3g rad (0.05 s), %.3g rad (0.02 s); undamped track %.3g rad\n",
              c.worst_attitude_rad[0], c.worst_attitude_rad[1], c.undamped_worst_rad);
  EXPECT_GT(c.undamped_worst_rad, 1e-2);
  EXPECT_LT(c.worst_attitude_rad[0], 1e-5);
  EXPECT_LT(c.worst_attitude_rad[1], 5e-7);
  EXPECT_GT(c.worst_attitude_rad[0] / c.worst_attitude_rad[1], 15.0);
}

// ---- 3. Derivatives through the integration (ceres::Jet). ----

constexpr int kParamCount = kSpinNodeQSize + kSpinNodeRateSize + kSpinAeroSize;  // 13
using JetP = ceres::Jet<double, kParamCount>;
using Jet1 = ceres::Jet<double, 1>;

// A synthetic torqued flow over [100, 105] s: slowly turning direction, falling speed factor,
// x from -0.3 to 0.2 (so a1 and a2 matter); kappa ~ 4-8 1/s^2 with kSyntheticAero.
SpinAeroSample SyntheticFlow(double t_s) {
  const double dt = t_s - 100.0;
  SpinAeroSample s;
  s.v_hat_NED = Eigen::Vector3d(0.3 + 0.04 * dt, 0.2 - 0.03 * dt, -1.0).normalized();
  s.speed_factor = 2.0 - 0.05 * dt;
  s.damping_factor = 1.0 / std::sqrt(s.speed_factor);
  s.x = -0.3 + 0.1 * dt;
  return s;
}
constexpr std::array<double, kSpinAeroSize> kSyntheticAero = {1.1, -1.4, 0.3, 0.04};  // kappa delta ~ 0.2-0.4 1/s

// Node parameters [q_x, q_y, q_z, q_w, h_N, h_E, h_D, n, d, a0, a1, a2, a3]: axis ~20 deg from the flow.
std::array<double, kParamCount> SyntheticNode() {
  const Eigen::Vector3d v = SyntheticFlow(100.0).v_hat_NED;
  const Eigen::Vector3d perp = v.unitOrthogonal();
  const Eigen::Vector3d e = std::cos(0.35) * v + std::sin(0.35) * perp;
  const Eigen::Quaterniond Q = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), e) *
                               Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()));
  const Eigen::Vector3d h = 0.7 * e + 0.5 * e.cross(perp).normalized();
  std::array<double, kParamCount> p = {Q.x(), Q.y(), Q.z(), Q.w(), h(0), h(1), h(2)};
  p[7] = kSpinRate_rad_s;
  p[kSpinNodeQSize + 4] = 0.0;  // log torque offset: the model's torque (its derivative is checked)
  for (int i = 0; i < kSpinAeroSize; ++i) p[kSpinNodeQSize + kSpinNodeRateSize + i] = kSyntheticAero[i];
  return p;
}

// Outputs at t_s: axis e (3), h (3) and body +y in NED (3), for parameters of scalar T.
template <typename T>
Eigen::Matrix<T, 9, 1> TrackOutputs(const SpinGrid& grid, const T* params, const T& t_s) {
  const SpinTrack<T> track(grid, SpinStateFromNode(params, params + kSpinNodeQSize),
                           params[kSpinNodeQSize + 3], params + kSpinNodeQSize + kSpinNodeRateSize,
                           params[kSpinNodeQSize + 4]);
  const SpinState<T> s = track.StateAt(t_s);
  const Eigen::Matrix<T, 3, 3> R = track.RotationAt(t_s);
  Eigen::Matrix<T, 9, 1> out;
  out << s.e, s.h, R.col(1);
  return out;
}

TEST(SpinDynamicsJet, ParameterDerivativesMatchCentralDifferences) {
  const SpinGrid grid = SpinGrid::Make(100.0, 105.0, 0.05, SyntheticFlow);
  const std::array<double, kParamCount> p = SyntheticNode();
  const double t_end = 104.97;  // between the last two grid points
  std::array<JetP, kParamCount> pj;
  for (int i = 0; i < kParamCount; ++i) pj[i] = JetP(p[i], i);
  const Eigen::Matrix<JetP, 9, 1> out_j = TrackOutputs<JetP>(grid, pj.data(), JetP(t_end));
  const Eigen::Matrix<double, 9, 1> out_d = TrackOutputs<double>(grid, p.data(), t_end);
  double worst_rel = 0.0;
  for (int r = 0; r < 9; ++r) {
    ASSERT_TRUE(std::isfinite(out_j(r).a) && out_j(r).v.allFinite());
    EXPECT_NEAR(out_j(r).a, out_d(r), 1e-14);
  }
  for (int i = 0; i < kParamCount; ++i) {
    const double delta = 1e-6 * std::max(1.0, std::abs(p[i]));
    std::array<double, kParamCount> plus = p, minus = p;
    plus[i] += delta;
    minus[i] -= delta;
    const Eigen::Matrix<double, 9, 1> fd = (TrackOutputs<double>(grid, plus.data(), t_end) -
                                            TrackOutputs<double>(grid, minus.data(), t_end)) /
                                           (2.0 * delta);
    Eigen::Matrix<double, 9, 1> jet;
    for (int r = 0; r < 9; ++r) jet(r) = out_j(r).v(i);
    const double rel = (jet - fd).norm() / fd.norm();
    worst_rel = std::max(worst_rel, rel);
    EXPECT_GT(fd.norm(), 1e-3) << "parameter " << i << " must influence the outputs";
    EXPECT_LT(rel, 1e-5) << "parameter " << i << ": jet " << jet.transpose() << " vs fd "
                         << fd.transpose();
  }
  std::printf("jet vs central differences (11 parameters, 5 s): worst relative error %.3g\n",
              worst_rel);
}

TEST(SpinDynamicsJet, TimeDerivativeMatchesCentralDifferences) {
  const SpinGrid grid = SpinGrid::Make(100.0, 105.0, 0.05, SyntheticFlow);
  const std::array<double, kParamCount> p = SyntheticNode();
  std::array<Jet1, kParamCount> pj;
  for (int i = 0; i < kParamCount; ++i) pj[i] = Jet1(p[i]);  // constants
  for (double t : {100.013, 102.51, 104.99}) {
    const Eigen::Matrix<Jet1, 9, 1> out_j = TrackOutputs<Jet1>(grid, pj.data(), Jet1(t, 0));
    const double delta = 1e-6;
    const Eigen::Matrix<double, 9, 1> fd = (TrackOutputs<double>(grid, p.data(), t + delta) -
                                            TrackOutputs<double>(grid, p.data(), t - delta)) /
                                           (2.0 * delta);
    Eigen::Matrix<double, 9, 1> jet;
    for (int r = 0; r < 9; ++r) jet(r) = out_j(r).v(0);
    EXPECT_LT((jet - fd).norm(), 1e-6 * fd.norm()) << "t = " << t;
    // Body +y turns with the spin: |d y_B / dt| is about n = 35.9 rad/s.
    EXPECT_NEAR(jet.tail<3>().norm(), kSpinRate_rad_s, 0.05 * kSpinRate_rad_s);
    // The interpolated axis rate is the physical one, de/dt = h x e, to the accuracy of the
    // Hermite's derivative, O((w h)^3): measured 1.0e-4 relative (w ~ 3 rad/s, h = 0.05 s).
    const Eigen::Vector3d e(out_j(0).a, out_j(1).a, out_j(2).a);
    const Eigen::Vector3d h(out_j(3).a, out_j(4).a, out_j(5).a);
    EXPECT_LT((jet.head<3>() - h.cross(e)).norm(), 1e-3 * h.cross(e).norm()) << "t = " << t;
  }
}

// ---- 4. Grid input checks. ----

TEST(SpinDynamicsGrid, MakeRejectsBadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(SpinGrid::Make(10.0, 10.0, 0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(nan, 10.0, 0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, nan, 0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(-inf, 10.0, 0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, inf, 0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, 10.0, 0.0, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, 10.0, -0.05, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, 10.0, nan, NoFlow), InputError);
  EXPECT_THROW(SpinGrid::Make(0.0, 10.0, inf, NoFlow), InputError);
}

TEST(SpinDynamicsGrid, MakeSplitsTheSpanEvenly) {
  std::vector<double> sampled;
  const SpinGrid g = SpinGrid::Make(3.0, 1.0, 0.3, [&](double t) {
    sampled.push_back(t);
    return SpinAeroSample{};
  });
  EXPECT_EQ(g.steps, 7);  // ceil(2 / 0.3)
  EXPECT_NEAR(g.step_s, -2.0 / 7.0, 1e-15);
  EXPECT_NEAR(g.EndTime(), 1.0, 1e-14);
  ASSERT_EQ(g.aero.size(), 15u);
  ASSERT_EQ(sampled.size(), 15u);
  for (size_t k = 0; k < sampled.size(); ++k)
    EXPECT_NEAR(sampled[k], 3.0 - static_cast<double>(k) / 7.0, 1e-14);
  // An exact multiple does not gain a step from rounding; a span below one step takes one.
  EXPECT_EQ(SpinGrid::Make(0.0, 30.0, 0.05, NoFlow).steps, 600);
  EXPECT_EQ(SpinGrid::Make(0.0, 0.01, 0.05, NoFlow).steps, 1);
}

TEST(SpinDynamicsGrid, StepsRoundUpToAMultipleAndCoarsenKeepsEveryFactorthFlowSample) {
  int calls = 0;
  const auto flow = [&](double t) {
    ++calls;
    SpinAeroSample a;
    a.x = t;  // the sample's own time, to check which ones the coarse grid keeps
    return a;
  };
  EXPECT_EQ(SpinGrid::StepsFor(3.0, 1.0, 0.3), 7);
  EXPECT_EQ(SpinGrid::StepsFor(3.0, 1.0, 0.3, 2), 8);
  EXPECT_EQ(SpinGrid::StepsFor(3.0, 1.0, 0.3, 7), 7);
  EXPECT_EQ(SpinGrid::StepsFor(0.0, 0.01, 0.05, 3), 3);
  const SpinGrid g = SpinGrid::Make(3.0, 1.0, 0.3, flow, 2);
  ASSERT_EQ(g.steps, 8);
  EXPECT_EQ(calls, 17);
  EXPECT_NEAR(g.step_s, -0.25, 1e-15);
  const SpinGrid c = g.Coarsened(2);
  EXPECT_EQ(c.steps, 4);
  EXPECT_NEAR(c.step_s, -0.5, 1e-15);
  EXPECT_EQ(c.t0_s, g.t0_s);
  EXPECT_NEAR(c.EndTime(), 1.0, 1e-14);
  ASSERT_EQ(c.aero.size(), 9u);
  for (size_t m = 0; m < c.aero.size(); ++m) EXPECT_NEAR(c.aero[m].x, 3.0 - 0.25 * static_cast<double>(m), 1e-14);
  EXPECT_EQ(g.Coarsened(1).steps, 8);
  EXPECT_THROW(g.Coarsened(3), InputError);
  EXPECT_THROW(g.Coarsened(0), InputError);
  EXPECT_THROW(SpinGrid::Make(3.0, 1.0, 0.3, flow, 0), InputError);
}

// ---- 5. Interpolation. ----

SpinTrack<double> SyntheticTrack(const SpinGrid& grid) {
  const std::array<double, kParamCount> p = SyntheticNode();
  return SpinTrack<double>(grid, SpinStateFromNode(p.data(), p.data() + kSpinNodeQSize),
                           p[kSpinNodeQSize + 3], p.data() + kSpinNodeQSize + kSpinNodeRateSize, p[kSpinNodeQSize + 4]);
}

double StateDistance(const SpinState<double>& a, const SpinState<double>& b) {
  return std::max({(a.e - b.e).norm(), (a.y - b.y).norm(), (a.h - b.h).norm()});
}

TEST(SpinDynamicsInterpolation, GridPointsReturnTheIntegratedStates) {
  const SpinGrid grid = SpinGrid::Make(100.0, 105.0, 0.05, SyntheticFlow);
  const SpinTrack<double> track = SyntheticTrack(grid);
  // At t0 the node state itself (orthonormalised).
  const std::array<double, kParamCount> p = SyntheticNode();
  SpinState<double> s0 = SpinStateFromNode(p.data(), p.data() + kSpinNodeQSize);
  s0.Orthonormalise();
  EXPECT_LT(StateDistance(track.StateAt(100.0), s0), 1e-15);
  EXPECT_LT(AngleBetween(track.RotationAt(100.0),
                         Eigen::Quaterniond(p[3], p[0], p[1], p[2]).toRotationMatrix()),
            1e-14);
  // At grid point k the state a shorter track (same steps) ends with.
  for (int k : {1, 2, 37, 99}) {
    const SpinGrid shorter = SpinGrid::Make(100.0, grid.TimeAt(k), 0.05, SyntheticFlow);
    ASSERT_EQ(shorter.steps, k);
    const SpinTrack<double> short_track = SyntheticTrack(shorter);
    EXPECT_LT(StateDistance(track.StateAt(grid.TimeAt(k)), short_track.FinalState()), 1e-12)
        << "k = " << k;
  }
  EXPECT_LT(StateDistance(track.StateAt(grid.EndTime()), track.FinalState()), 1e-14);
}

TEST(SpinDynamicsInterpolation, HermiteBetweenGridPointsMatchesFineTrack) {
  const SpinGrid coarse = SpinGrid::Make(100.0, 105.0, 0.05, SyntheticFlow);
  const SpinTrack<double> coarse_track = SyntheticTrack(coarse);
  const double* aero = kSyntheticAero.data();
  const double n = coarse_track.spin_rate();
  double worst_e = 0.0, worst_y = 0.0, worst_h = 0.0, worst_step_end = 0.0;
  double fastest_axis_rate = 0.0, kappa_max = 0.0;
  for (int k = 0; k < coarse.steps; ++k) {
    // A fine track (step / 20) over this one step from the coarse state at its start: what
    // remains is the Hermite's error plus one coarse RK4 step's local error.
    const double t_k = coarse.TimeAt(k), t_k1 = coarse.TimeAt(k + 1);
    const SpinGrid local = SpinGrid::Make(t_k, t_k1, 0.0025, SyntheticFlow);
    const SpinTrack<double> local_track(local, coarse_track.StateAt(t_k), n, aero);
    for (double u : {0.2, 0.5, 0.8}) {
      const double t = t_k + u * coarse.step_s;
      const SpinState<double> ref = local_track.StateAt(t), got = coarse_track.StateAt(t);
      worst_e = std::max(worst_e, VectorAngle(got.e, ref.e));
      worst_y = std::max(worst_y, VectorAngle(got.y, ref.y));
      worst_h = std::max(worst_h, (got.h - ref.h).norm());
      fastest_axis_rate = std::max(fastest_axis_rate, ref.h.cross(ref.e).norm());
    }
    worst_step_end = std::max(worst_step_end,
                              StateDistance(coarse_track.StateAt(t_k1), local_track.FinalState()));
    kappa_max = std::max(kappa_max, SpinTorqueRate(aero, coarse.aero[static_cast<size_t>(2 * k)]));
  }
  // The whole track against a fine (step 0.0025 s) one: the RK4 global error, at grid points.
  const SpinGrid fine = SpinGrid::Make(100.0, 105.0, 0.0025, SyntheticFlow);
  const SpinTrack<double> fine_track = SyntheticTrack(fine);
  double worst_global = 0.0;
  for (int k = 0; k <= coarse.steps; ++k) {
    const double t = coarse.TimeAt(k);
    worst_global =
        std::max(worst_global, AngleBetween(coarse_track.RotationAt(t), fine_track.RotationAt(t)));
  }
  // Measured (kappa up to 9.4 1/s^2 with h . e = 0.7 rad/s: modes at +3.4 and -2.7 rad/s, axis
  // speed |h x e| up to 1.2 rad/s), step 0.05 s, within a step: axis 6.4e-7 rad, y 5.1e-7 rad,
  // h 1.7e-6 rad/s, of which one RK4 step's own error at the step end is 6.8e-7; consistent with
  // the file comment's (w h)^4 / 384 = 2.3e-6 for w = 3.4 rad/s. The RK4 global error after 5 s
  // (100 steps) is larger: 1.5e-5 rad.
  std::printf(
      "hermite step 0.05 s: kappa <= %.2f 1/s^2, |de/dt| <= %.2f rad/s; within a step: e %.3g "
      "rad, y %.3g rad, h %.3g rad/s (RK4 step end %.3g); global (RK4) after 5 s %.3g rad\n",
      kappa_max, fastest_axis_rate, worst_e, worst_y, worst_h, worst_step_end, worst_global);
  EXPECT_GT(kappa_max, 5.0);  // a demanding case
  EXPECT_GT(fastest_axis_rate, 1.0);
  EXPECT_LT(worst_e, 2e-6);
  EXPECT_LT(worst_y, 2e-6);
  EXPECT_LT(worst_h, 5e-6);
  EXPECT_LT(worst_global, 5e-5);
  // Up to one step past the end the end step is extrapolated (error grows, but stays small).
  const SpinGrid longer = SpinGrid::Make(100.0, 105.05, 0.05, SyntheticFlow);
  const SpinTrack<double> longer_track = SyntheticTrack(longer);
  EXPECT_LT(AngleBetween(coarse_track.RotationAt(105.03), longer_track.RotationAt(105.03)), 1e-4);
}

}  // namespace
}  // namespace spinaxis
