// \brief Tests of the rigid-body propagator (models/rigid_body.h) against the closed-form coning
// of models/coning.h, its conservation laws and events, and of the aero torque
// (models/aero_torque.h).
#include "models/rigid_body.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "models/aero_torque.h"
#include "models/coning.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

constexpr double kSpinRate = 2057.0 * kDegToRad;  // A09.209-1 axial rate [rad/s]
constexpr double kPrecessionPeriod = 20.0;        // [s]
constexpr double kAlpha = 10.0 * kDegToRad;       // half-cone [rad]

// I_t = I_a omega_x / (w_p cos a) gives the A09.209-1-like rates above (I_t / I_a ~ 116).
AxisymmetricInertia A09Inertia() {
  return {0.5, 0.5 * kSpinRate / (2.0 * kPi / kPrecessionPeriod * std::cos(kAlpha))};
}

// A physical initial state with that motion: axis at 75 deg elevation, transverse rate giving a
// 10 deg cone (|omega_perp| = w_p sin a).
RigidBodyState A09InitialState() {
  RigidBodyState s;
  s.t_s = 60.0;
  s.q_NED_B = Eigen::Quaterniond(RotationNedFromAxisRoll(DegToRad(75), DegToRad(250), 0.5));
  const double w_perp = 2.0 * kPi / kPrecessionPeriod * std::sin(kAlpha);
  s.omega_B_rad_s = Eigen::Vector3d(kSpinRate, w_perp * std::cos(0.7), w_perp * std::sin(0.7));
  return s;
}

std::vector<double> Times(double t0, double t1, double dt) {
  std::vector<double> t;
  for (int i = 0; t0 + i * dt <= t1 + 1e-12; ++i) t.push_back(t0 + i * dt);
  return t;
}

double AttitudeError(const Eigen::Quaterniond& q_NED_B, const Eigen::Matrix3d& R_NED_B) {
  return Eigen::AngleAxisd(q_NED_B.toRotationMatrix().transpose() * R_NED_B).angle();
}

RigidBodyOptions OptionsFor(RigidBodyMethod method) {
  RigidBodyOptions o;
  o.method = method;
  return o;
}

class RigidBodyMethods : public ::testing::TestWithParam<RigidBodyMethod> {};

TEST_P(RigidBodyMethods, TorqueFreeAxisymmetricMatchesClosedForm) {
  const AxisymmetricInertia inertia = A09Inertia();
  const RigidBodyState s0 = A09InitialState();
  const ConingParams<double> cf =
      ConingFromState(inertia, s0.q_NED_B.toRotationMatrix(), s0.omega_B_rad_s, s0.t_s);
  ASSERT_NEAR(cf.half_cone_rad, kAlpha, 1e-12);
  ASSERT_NEAR(2.0 * kPi / cf.precession_rate_rad_s, kPrecessionPeriod, 1e-9);

  const RigidBodyPropagator prop(inertia.Tensor_B(), OptionsFor(GetParam()));
  // Irregular sample spacing (3.003 ms and a few long gaps) exercises dense output / clipping.
  std::vector<double> times = Times(60.0, 61.0, 0.003003);
  for (double t : Times(61.5, 80.0, 0.5)) times.push_back(t);
  PropagationStats stats;
  const std::vector<RigidBodyState> out = prop.Propagate(s0, times, &stats);
  ASSERT_EQ(out.size(), times.size());
  double worst = 0.0, worst_rate = 0.0;
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].t_s, times[i]);
    worst = std::max(worst, AttitudeError(out[i].q_NED_B, RotationNedFromBody(cf, times[i])));
    worst_rate =
        std::max(worst_rate, (out[i].omega_B_rad_s - BodyAngularVelocity_B(cf, times[i])).norm());
  }
  EXPECT_LT(worst, 1e-9) << "worst attitude error [rad] over 20 s";
  EXPECT_LT(worst_rate, 1e-9 * kSpinRate);
  // The comparison must be sensitive: 1 us of time shift is ~3.6e-5 rad of spin phase.
  EXPECT_GT(AttitudeError(out.back().q_NED_B, RotationNedFromBody(cf, times.back() + 1e-6)), 1e-5);
  RecordProperty("worst_attitude_error_rad", std::to_string(worst));
  RecordProperty("steps", std::to_string(stats.steps_accepted));
  std::printf(
      "method %d: worst attitude error %.3g rad over 20 s, %ld steps, %ld rejected, "
      "%ld derivative evaluations\n",
      static_cast<int>(GetParam()), worst, stats.steps_accepted, stats.steps_rejected,
      stats.derivative_evaluations);
}

TEST_P(RigidBodyMethods, TorqueFreeConservesEnergyAndMomentum) {
  // Axisymmetric, and asymmetric with products of inertia (principal axes off body x).
  Eigen::Matrix3d asym;
  asym << 0.52, 0.004, -0.003,  //
      0.004, 57.0, 0.05,        //
      -0.003, 0.05, 57.3;
  for (const Eigen::Matrix3d& I : {A09Inertia().Tensor_B(), asym}) {
    const RigidBodyPropagator prop(I, OptionsFor(GetParam()));
    const RigidBodyState s0 = A09InitialState();
    const Eigen::Vector3d H0 = AngularMomentumNed(I, s0);
    const double E0 = RotationalKineticEnergy(I, s0);
    const std::vector<RigidBodyState> out = prop.Propagate(s0, Times(60.0, 80.0, 0.25));
    double worst_H = 0.0, worst_E = 0.0, worst_norm = 0.0;
    for (const auto& s : out) {
      worst_H = std::max(worst_H, (AngularMomentumNed(I, s) - H0).norm() / H0.norm());
      worst_E = std::max(worst_E, std::abs(RotationalKineticEnergy(I, s) - E0) / E0);
      worst_norm = std::max(worst_norm, std::abs(s.q_NED_B.norm() - 1.0));
    }
    EXPECT_LT(worst_H, 1e-9);
    EXPECT_LT(worst_E, 1e-9);
    EXPECT_LT(worst_norm, 1e-14);
    // The body rate really changed (the check is not of a frozen state).
    EXPECT_GT((out.back().omega_B_rad_s - s0.omega_B_rad_s).norm(), 1e-2);
  }
}

TEST_P(RigidBodyMethods, DespinAndNutationKickEvents) {
  const AxisymmetricInertia inertia = A09Inertia();
  const Eigen::Matrix3d I = inertia.Tensor_B();
  RigidBodyOptions o = OptionsFor(GetParam());
  o.despins.push_back({62.0, 0.5 * kSpinRate});
  o.nutation_kicks.push_back({63.5, Eigen::Vector2d(0.02, -0.01)});
  o.despins.push_back({10.0, 0.0});  // before the initial time: ignored
  const RigidBodyPropagator prop(I, o);
  const RigidBodyState s0 = A09InitialState();
  const std::vector<double> times = {61.0, 61.9999, 62.0, 63.0, 63.5, 65.0};
  const std::vector<RigidBodyState> out = prop.Propagate(s0, times);
  ASSERT_EQ(out.size(), times.size());
  EXPECT_NEAR(out[1].omega_B_rad_s(0), kSpinRate, 1e-9);         // before the despin
  EXPECT_NEAR(out[2].omega_B_rad_s(0), 0.5 * kSpinRate, 1e-12);  // at it: after (right-continuous)
  // After the despin, the motion is the closed form from the post-event state.
  const ConingParams<double> cf =
      ConingFromState(inertia, out[2].q_NED_B.toRotationMatrix(), out[2].omega_B_rad_s, 62.0);
  EXPECT_LT(AttitudeError(out[3].q_NED_B, RotationNedFromBody(cf, 63.0)), 1e-10);
  // The kick adds its transverse rate exactly and changes H_NED by R I d_omega.
  const Eigen::Vector3d w_before = BodyAngularVelocity_B(cf, 63.5);
  EXPECT_NEAR((out[4].omega_B_rad_s - w_before - Eigen::Vector3d(0, 0.02, -0.01)).norm(), 0.0,
              1e-9);
  const Eigen::Vector3d dH = AngularMomentumNed(I, out[5]) - AngularMomentumNed(I, out[3]);
  const Eigen::Vector3d dH_expected =
      out[4].q_NED_B.toRotationMatrix() * I * Eigen::Vector3d(0, 0.02, -0.01);
  EXPECT_NEAR((dH - dH_expected).norm(), 0.0, 1e-8 * dH_expected.norm());
  // A larger transverse rate means a larger cone after the kick.
  const ConingParams<double> after =
      ConingFromState(inertia, out[5].q_NED_B.toRotationMatrix(), out[5].omega_B_rad_s, 65.0);
  EXPECT_GT(std::abs(after.half_cone_rad - cf.half_cone_rad), 1e-3);
}

INSTANTIATE_TEST_SUITE_P(Methods, RigidBodyMethods,
                         ::testing::Values(RigidBodyMethod::kRk4Fixed,
                                           RigidBodyMethod::kDormandPrince45),
                         [](const auto& info) {
                           return info.param == RigidBodyMethod::kRk4Fixed ? std::string("Rk4")
                                                                           : std::string("Dp45");
                         });

TEST(RigidBody, Dp45DenseOutputIsAsAccurateAsTheSteps) {
  // Loose tolerance: steps (~6 ms) are much longer than the sample spacing (0.1 ms), so almost
  // every sample comes from the dense output; it must be as good as the step ends.
  const AxisymmetricInertia inertia = A09Inertia();
  const RigidBodyState s0 = A09InitialState();
  const ConingParams<double> cf =
      ConingFromState(inertia, s0.q_NED_B.toRotationMatrix(), s0.omega_B_rad_s, s0.t_s);
  RigidBodyOptions o = OptionsFor(RigidBodyMethod::kDormandPrince45);
  o.rel_tol = o.abs_tol = 1e-8;
  const RigidBodyPropagator prop(inertia.Tensor_B(), o);
  PropagationStats stats;
  const std::vector<double> fine = Times(60.0, 62.0, 1e-4);
  const std::vector<RigidBodyState> out = prop.Propagate(s0, fine, &stats);
  EXPECT_LT(stats.steps_accepted, 1000);  // i.e. steps > 2 ms: the dense output is exercised
  const double end_error =
      AttitudeError(prop.Propagate(s0, {62.0})[0].q_NED_B, RotationNedFromBody(cf, 62.0));
  double worst = 0.0;
  for (size_t i = 0; i < fine.size(); ++i)
    worst = std::max(worst, AttitudeError(out[i].q_NED_B, RotationNedFromBody(cf, fine[i])));
  EXPECT_GT(end_error, 1e-8);  // loose enough to see
  EXPECT_LT(worst, 3.0 * end_error);
}

TEST(RigidBody, TorqueIsAppliedInBodyComponents) {
  // A constant body torque about +z on a body at rest: omega_z = tau t / I_zz exactly at small
  // angle; and the derivative matches Euler's equation with gyroscopic term.
  Eigen::Matrix3d I = Eigen::Vector3d(1.0, 2.0, 2.5).asDiagonal();
  const TorqueFunction tau = [](double, const Eigen::Quaterniond&, const Eigen::Vector3d&) {
    return Eigen::Vector3d(0, 0, 0.5);
  };
  const RigidBodyPropagator prop(I, {}, tau);
  RigidBodyState s0;
  const std::vector<RigidBodyState> out = prop.Propagate(s0, {2.0});
  EXPECT_NEAR(out[0].omega_B_rad_s(2), 0.5 * 2.0 / 2.5, 1e-12);
  // Rotation about +z by 0.5 a t^2 / 2 = 0.4 rad (right-handed: body x turns toward NED y).
  EXPECT_NEAR(AttitudeError(out[0].q_NED_B,
                            RotationAbout<double>(Eigen::Vector3d::UnitZ(), 0.5 * 0.2 * 4.0)),
              0.0, 1e-10);
  Eigen::Matrix<double, 7, 1> y;
  y << 1, 0, 0, 0, 1.0, 2.0, 3.0;
  const Eigen::Vector3d w(1, 2, 3);
  const Eigen::Vector3d expected = I.inverse() * (Eigen::Vector3d(0, 0, 0.5) - w.cross(I * w));
  EXPECT_NEAR((prop.Derivative(0.0, y).tail<3>() - expected).norm(), 0.0, 1e-14);
  EXPECT_NEAR((prop.Derivative(0.0, y).segment<3>(1) - 0.5 * w).norm(), 0.0, 1e-14);
}

TEST(RigidBody, BadInputsThrow) {
  Eigen::Matrix3d nonsym = Eigen::Matrix3d::Identity();
  nonsym(0, 1) = 0.1;
  EXPECT_THROW(RigidBodyPropagator{nonsym}, InputError);
  EXPECT_THROW(RigidBodyPropagator{Eigen::Matrix3d(Eigen::Vector3d(1, -1, 1).asDiagonal())},
               InputError);
  EXPECT_THROW(RigidBodyPropagator{Eigen::Matrix3d(Eigen::Vector3d(1, 1, 3).asDiagonal())},
               InputError);  // triangle inequality
  RigidBodyOptions bad;
  bad.step_s = 0.0;
  EXPECT_THROW((RigidBodyPropagator{Eigen::Matrix3d::Identity(), bad}), InputError);
  const RigidBodyPropagator prop(Eigen::Matrix3d::Identity());
  RigidBodyState s;
  s.t_s = 5.0;
  EXPECT_THROW(prop.Propagate(s, {4.0}), InputError);       // before the initial time
  EXPECT_THROW(prop.Propagate(s, {6.0, 5.5}), InputError);  // decreasing
  s.q_NED_B.coeffs() *= 1.1;
  EXPECT_THROW(prop.Propagate(s, {6.0}), InputError);  // not unit
  // A torque blowing up the rate is a ComputationError, not a crash.
  const RigidBodyPropagator wild(Eigen::Matrix3d::Identity(), {},
                                 [](double, const Eigen::Quaterniond&, const Eigen::Vector3d& w) {
                                   return Eigen::Vector3d(1e30 * w.squaredNorm(), 0, 0);
                                 });
  RigidBodyState spin;
  spin.omega_B_rad_s = Eigen::Vector3d(1, 0, 0);
  EXPECT_THROW(wild.Propagate(spin, {1.0}), ComputationError);
}

// ---- Aero torque ----

// A straight, constant-velocity "trajectory" at a fixed altitude (velocity in launcher NEU).
class ConstantVelocityTrajectory final : public Trajectory {
 public:
  ConstantVelocityTrajectory(const Eigen::Vector3d& velocity_N_mps, double alt_m)
      : v_(velocity_N_mps), alt_(alt_m) {}
  TrajectoryState At(double t_s) const override {
    TrajectoryState s;
    s.t_s = t_s;
    s.position.alt_m = alt_;
    s.velocity_N_mps = v_;
    return s;
  }
  double StartTime() const override { return 0.0; }
  double EndTime() const override { return 1e9; }

 private:
  Eigen::Vector3d v_;
  double alt_;
};

TEST(AeroTorque, TurnsARestingTiltedBodyTowardTheVelocity) {
  const Eigen::Vector3d v_N(300.0, 200.0, 1500.0);  // mostly up, toward the north-east
  const ConstantVelocityTrajectory traj(v_N, 20000.0);
  AeroTorqueParams params;
  params.restoring_Nm_per_Pa_per_rad = 0.05;
  const Eigen::Vector3d v_hat_NED = NedFromNeu<double>(v_N).normalized();
  // Nose tilted 8 deg away from the velocity, in two different planes.
  for (double tilt_az : {0.0, 2.0}) {
    const Eigen::Vector3d perp = v_hat_NED.unitOrthogonal();
    const Eigen::Vector3d tilt_axis = RotationAbout<double>(v_hat_NED, tilt_az) * perp;
    const Eigen::Vector3d x_NED = RotationAbout<double>(tilt_axis, DegToRad(8.0)) * v_hat_NED;
    const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(ElAzFromN(NeuFromNed(x_NED)).el_rad,
                                                       ElAzFromN(NeuFromNed(x_NED)).az_rad, 0.3);
    RigidBodyState s0;
    s0.q_NED_B = Eigen::Quaterniond(R0);
    const Eigen::Matrix3d I = A09Inertia().Tensor_B();
    // The torque itself points along +(e_x x v_hat_B).
    const Eigen::Vector3d tau = AeroTorque_B_Nm(params, s0.q_NED_B, Eigen::Vector3d::Zero(),
                                                NedFromNeu<double>(v_N), 20000.0);
    const Eigen::Vector3d v_hat_B = R0.transpose() * v_hat_NED;
    EXPECT_GT(tau.dot(Eigen::Vector3d::UnitX().cross(v_hat_B)), 0.0);
    const double q_Pa = DynamicPressure_Pa(AirDensity_kg_m3(20000.0), v_N.norm());
    EXPECT_NEAR(tau.norm(), 0.05 * q_Pa * std::sin(DegToRad(8.0)), 1e-9 * tau.norm());

    const RigidBodyPropagator prop(I, {}, MakeAeroTorqueFunction(params, traj));
    // Weathervane period ~0.7 s here: watch the first quarter swing.
    const std::vector<RigidBodyState> out = prop.Propagate(s0, {0.03, 0.06, 0.09, 0.12});
    double previous = DegToRad(8.0);
    for (const auto& s : out) {
      const double angle =
          std::acos(std::clamp(s.q_NED_B.toRotationMatrix().col(0).dot(v_hat_NED), -1.0, 1.0));
      EXPECT_LT(angle, previous - 1e-4) << "t = " << s.t_s;
      previous = angle;
    }
  }
}

TEST(AeroTorque, DampingOpposesTheRateAndTorqueVanishesAbove150km) {
  AeroTorqueParams params;
  params.restoring_Nm_per_Pa_per_rad = 0.05;
  params.transverse_damping_Nm_s_per_Pa_rad = 0.01;
  params.roll_damping_Nm_s_per_Pa_rad = 0.001;
  const Eigen::Quaterniond q = Eigen::Quaterniond(RotationNedFromAxisRoll(1.2, 0.3, 0.0));
  const Eigen::Vector3d w(30.0, 0.2, -0.1);
  const Eigen::Vector3d v_NED(0.0, 0.0, -1800.0);
  const Eigen::Vector3d tau_damp = AeroTorque_B_Nm(params, q, w, v_NED, 30000.0) -
                                   AeroTorque_B_Nm(params, q, 0 * w, v_NED, 30000.0);
  EXPECT_LT(tau_damp.dot(w), 0.0);
  EXPECT_LT(tau_damp(0) * w(0), 0.0);
  for (AtmosphereModel model :
       {AtmosphereModel::kExponential7200, AtmosphereModel::kPiecewiseExponential}) {
    params.atmosphere = model;
    const double low = AeroTorque_B_Nm(params, q, w, v_NED, 20000.0).norm();
    const double high = AeroTorque_B_Nm(params, q, w, v_NED, 150000.0).norm();
    EXPECT_GT(low, 1.0);
    EXPECT_LT(high, 1e-7 * low);
    EXPECT_LT(DynamicPressure_Pa(AirDensity_kg_m3(150000.0, model), 2000.0), 1e-2);
  }
  EXPECT_THROW(AeroTorque_B_Nm(params, q, w, v_NED, NAN), InputError);
  params.restoring_Nm_per_Pa_per_rad = -1.0;
  EXPECT_THROW(params.Check(), InputError);
}

TEST(AeroTorque, AtmosphereValues) {
  EXPECT_DOUBLE_EQ(AirDensity_kg_m3(0.0), 1.225);
  EXPECT_NEAR(AirDensity_kg_m3(7200.0), 1.225 / std::exp(1.0), 1e-15);
  // US Standard Atmosphere 1976: 50 km 1.027e-3, 100 km 5.60e-7 kg/m^3 (piecewise within 5%,
  // the single exponential within a factor 2.5).
  const auto pw = AtmosphereModel::kPiecewiseExponential;
  EXPECT_NEAR(AirDensity_kg_m3(50000.0, pw) / 1.027e-3, 1.0, 0.05);
  EXPECT_NEAR(AirDensity_kg_m3(100000.0, pw) / 5.60e-7, 1.0, 0.07);
  EXPECT_NEAR(AirDensity_kg_m3(50000.0) / 1.027e-3, 1.0, 0.6);
  // Continuous across the layer boundaries (the table's base densities chain to 0.5%).
  for (double km : {25.0, 30.0, 40.0, 90.0, 150.0, 180.0, 300.0, 500.0}) {
    const double below = AirDensity_kg_m3(km * 1000.0 - 1e-6, pw);
    const double above = AirDensity_kg_m3(km * 1000.0, pw);
    EXPECT_NEAR(below / above, 1.0, 5e-3) << km << " km";
  }
}

TEST(RigidBody, A09LikeFlight360sDefaultDp45MatchesClosedForm) {
  // 360 s of A09.209-1-like torque-free motion sampled at 333 Hz with the default DP45
  // tolerance; reports the wall time (the RK4 and aero-torque costs are in rigid_body.h).
  const AxisymmetricInertia inertia = A09Inertia();
  RigidBodyState s0 = A09InitialState();
  s0.t_s = 0.0;
  const ConingParams<double> cf =
      ConingFromState(inertia, s0.q_NED_B.toRotationMatrix(), s0.omega_B_rad_s, s0.t_s);
  const std::vector<double> times = Times(0.0, 360.0, 1.0 / 333.0);
  const RigidBodyPropagator prop(inertia.Tensor_B(), OptionsFor(RigidBodyMethod::kDormandPrince45));
  PropagationStats stats;
  const auto start = std::chrono::steady_clock::now();
  const std::vector<RigidBodyState> out = prop.Propagate(s0, times, &stats);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  double worst = 0.0;
  for (size_t i = 0; i < times.size(); ++i)
    worst = std::max(worst, AttitudeError(out[i].q_NED_B, RotationNedFromBody(cf, times[i])));
  std::printf(
      "360 s at 333 samples/s, DP45 default: %.3f s wall, %ld steps, %ld derivative "
      "evaluations, worst attitude error %.3g rad\n",
      wall, stats.steps_accepted, stats.derivative_evaluations, worst);
  RecordProperty("dp45_360s_wall_s", std::to_string(wall));
  EXPECT_LT(worst, 5e-9);
}

}  // namespace
}  // namespace spinaxis
