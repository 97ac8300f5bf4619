// \brief End-to-end tests of the joint estimator on simulated flights (truth never fed in).
#include "estimator/joint_estimator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "estimator/evaluation.h"
#include "estimator/signal.h"
#include "estimator/simulator.h"
#include "models/coning.h"
#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

// Simulate, solve, write, evaluate; returns the evaluation over the fit window.
ErrorStats SolveAndEvaluate(const std::string& preset, std::uint64_t seed, double t0, double t1,
                            JointSolution* out) {
  const std::string base = (fs::temp_directory_path() /
                            ("spinaxis_joint_" + std::to_string(::getpid()) + "_" +
                             std::to_string(seed)))
                               .string();
  const SimulationResult sim =
      SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/" + preset, seed);
  WriteSimulation(sim, base + "_truth");
  JointOptions o;
  o.t_begin_s = t0;
  o.t_end_s = t1;
  *out = SolveJoint(sim.bundle, o);
  WriteJointSolution(sim.bundle, *out, o, seed, base + "_solution");
  EXPECT_TRUE(fs::exists(base + "_solution/angles.csv"));
  EXPECT_TRUE(fs::exists(base + "_solution/summary.json"));
  const Evaluation ev = EvaluateSolution(base + "_truth", base + "_solution");
  fs::remove_all(base + "_truth");
  fs::remove_all(base + "_solution");
  return ev.window;
}

TEST(JointEstimator, RecoversTheCleanConeFromTheDataAlone) {
  JointSolution sol;
  const ErrorStats e = SolveAndEvaluate("clean_cone.yaml", 3, 102.0, 128.0, &sol);
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_GT(e.epochs, 1000u);
  EXPECT_LT(e.axis_rms_deg, 0.05);
  EXPECT_LT(e.axis_max_deg, 0.1);
  EXPECT_LT(e.roll_rms_deg, 0.5);
  EXPECT_EQ(sol.observability.rank, sol.observability.tangent_size);
}

TEST(JointEstimator, A09PresetTorqueFreeWindowIsAccurateAndNotOverconfident) {
  // A 30 s window high in the flight, where the aero torque is negligible; noise, quantisation,
  // the motor line, induced fields and a drifting bias are all on in this preset. Measured here
  // (seed 1): axis RMS 0.2 deg with a predicted sigma of about 0.7 deg: the sigma is not yet
  // checked against Monte Carlo (issue 5), but it must not be overconfident on this flight.
  JointSolution sol;
  const ErrorStats e = SolveAndEvaluate("a09_209_1.yaml", 1, 130.0, 160.0, &sol);
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_LT(e.axis_rms_deg, 0.5);
  EXPECT_LT(e.lunar_pitch_rms_deg, 0.5);
  EXPECT_GT(e.sigma_rms_deg, 0.0);
  EXPECT_LT(e.error_over_sigma, 2.0);
  EXPECT_GT(e.chi2_below_95, 0.8);
}

TEST(JointEstimator, DriftingSegmentJoinsTheAnchorContinuously) {
  // Window 300-345 s: the config's boundary at 330 s splits it into the anchor (300-330 s, one
  // torque-free piece) and a drifting segment (330-345 s, 2 s pieces) where the descent's aero
  // torque starts to turn the precession axis (the preset's L moves ~1 deg by 345 s).
  const SimulationResult sim =
      SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml", 2);
  JointOptions o;
  o.dynamics = false;  // the torque-free pieces (the dynamic model has its own tests)
  o.t_begin_s = 300.0;
  o.t_end_s = 345.0;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  ASSERT_GE(sol.pieces.size(), 8u);
  EXPECT_LE(sol.pieces[static_cast<size_t>(sol.anchor_piece)].t_begin_s, 310.0);
  EXPECT_NEAR(sol.pieces.back().t_end_s, 345.0, 1e-9);
  EXPECT_EQ(sol.observability.rank, sol.observability.tangent_size);
  // The attitude is continuous across every join (within 0.05 deg), evaluated from both sides.
  for (size_t k = 0; k + 1 < sol.pieces.size(); ++k) {
    const SegmentBlocks& a = sol.pieces[k];
    const SegmentBlocks& b = sol.pieces[k + 1];
    EXPECT_NEAR(a.t_end_s, b.t_begin_s, 1e-9);
    const Eigen::Matrix3d Ra =
        RotationNedFromBody(ConingFromBlocks(a.L_NED.data(), a.motion.data(), a.t_ref_s), a.t_end_s);
    const Eigen::Matrix3d Rb =
        RotationNedFromBody(ConingFromBlocks(b.L_NED.data(), b.motion.data(), b.t_ref_s), a.t_end_s);
    EXPECT_LT(Eigen::AngleAxisd(Ra.transpose() * Rb).angle(), DegToRad(0.05)) << "join " << k;
  }
  const Evaluation ev = EvaluateAttitude(sim.bundle, sol.attitude);
  EXPECT_LT(ev.window.axis_rms_deg, 0.6);
  EXPECT_GT(ev.window.sigma_rms_deg, 0.0);
  EXPECT_LT(ev.window.error_over_sigma, 2.0);
  ASSERT_EQ(sol.piece_magnetometer_rms_v.size(), sol.pieces.size());
}

TEST(JointEstimator, AnchorShrinksWhereATorqueReachesIntoIt) {
  // Window 92-150 s, no config boundary inside: one segment. In the preset the ascent's aero
  // torque still turns L after 90 s, so the first blocks misfit the torque-free model; the
  // anchor must give them to drifting pieces.
  const SimulationResult sim =
      SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml", 1);
  JointOptions o;
  o.dynamics = false;  // the torque-free pieces (the dynamic model has its own tests)
  o.t_begin_s = 92.0;
  o.t_end_s = 150.0;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  EXPECT_GT(sol.anchor_trimmed_s[0], 0.0);
  EXPECT_GT(sol.pieces.size(), 1u);
  o.anchor_trim_factor = 0.0;  // the same without trimming: one piece, a worse fit and attitude
  const JointSolution rigid = SolveJoint(sim.bundle, o);
  EXPECT_EQ(rigid.pieces.size(), 1u);
  EXPECT_GT(rigid.magnetometer_rms_v.norm(), sol.magnetometer_rms_v.norm());
  // Measured (seed 1): 2.6 deg trimmed against 3.6 deg rigid. Neither is good: the torque lasts
  // to ~105 s in this preset, below what the block test sees (closing note of issue 5).
  const double trimmed_rms = EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg;
  const double rigid_rms = EvaluateAttitude(sim.bundle, rigid.attitude).window.axis_rms_deg;
  EXPECT_LT(trimmed_rms, rigid_rms);
}

// A parameter of the summary by name: (value, sigma); fails the test when absent.
std::pair<double, double> ParameterOf(const JointSolution& sol, const std::string& name) {
  if (const EstimatedParameter* p = FindParameter(sol, name)) return {p->value, p->sigma};
  ADD_FAILURE() << "no parameter " << name;
  return {NAN, NAN};
}

// The preset flight (configs/sim/a09_209_1.yaml) of one seed.
SimulationResult SimulatePreset(std::uint64_t seed) {
  return SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml", seed);
}

// The default options on 80-150 s: the ascent's torque at the start, the torque-free coning after.
JointOptions AscentWindow() {
  JointOptions o;
  o.t_begin_s = 80.0;
  o.t_end_s = 150.0;
  return o;
}

TEST(JointEstimator, DynamicModelFollowsTheAscentTorque) {
  // Window 80-150 s: the anchor is 90.2-150 s (trimmed where the torque reaches into it); the
  // dynamic model grows back to 80 s, where the preset's aero torque turns the axis by degrees
  // within seconds (the torque-free pieces reach 8.7 deg RMS on 62.8-90.2 s, closing note of
  // issue 5). Measured (seed 1, f378a91): 0.095 deg RMS on the window (p95 0.13, err/sigma 1.6: a
  // 70 s window sees little of the field's turn, and seed 1 is the worst of 20, whose pooled
  // err/sigma on this window is 0.63; the whole flight reaches 0.002 deg), exp(aero a1) near the
  // exponential atmosphere's 10 km / 7.2 km = 1.389.
  const SimulationResult sim = SimulatePreset(1);
  JointOptions o = AscentWindow();
  const JointSolution sol = SolveJoint(sim.bundle, o);
  ASSERT_TRUE(sol.dynamic);
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_EQ(sol.observability.rank, sol.observability.tangent_size);
  EXPECT_EQ(sol.node_times_s.size(), sol.pieces.size());
  EXPECT_NEAR(sol.node_times_s.front(), 80.0, 1e-9);
  const Evaluation ev = EvaluateAttitude(sim.bundle, sol.attitude);
  EXPECT_LT(ev.window.axis_rms_deg, 0.25);
  EXPECT_LT(ev.window.axis_p95_deg, 0.4);
  EXPECT_GT(ev.window.error_over_sigma, 0.3);
  EXPECT_LT(ev.window.error_over_sigma, 2.0);
  EXPECT_NEAR(std::exp(sol.aero[1]), 10.0 / 7.2, 0.2);  // 10 km / scale height
  // An axisymmetric body: the inertia asymmetry within 3 sigma of 0.
  for (const char* name : {"inertia.asymmetry_c1", "inertia.asymmetry_c2"}) {
    const auto [c, sigma] = ParameterOf(sol, name);
    EXPECT_GT(sigma, 0.0) << name;
    EXPECT_LT(std::abs(c), 3.0 * sigma) << name;
  }
  EXPECT_NE(JointSolutionText(sol).find("inertia asymmetry not seen"), std::string::npos) << JointSolutionText(sol);
  // The preset's motion is the model's (no torque it lacks): the process noise estimated from the
  // data narrows from its start of 1e-4 rad/s/sqrt(s) on most joins, and the photometer angles fit
  // better than their stated +-4 deg (measured on seed 1, whole window: 2e-6-1e-5, scale 0.18).
  ASSERT_EQ(sol.piece_process_noise_h.size(), sol.pieces.size());
  std::vector<double> h = sol.piece_process_noise_h;
  std::nth_element(h.begin(), h.begin() + h.size() / 2, h.end());
  EXPECT_LT(h[h.size() / 2], 0.3 * o.dynamic_h_sigma_rad_s_per_sqrt_s);
  EXPECT_GT(sol.angle_sigma_scale, 0.02);
  EXPECT_LT(sol.angle_sigma_scale, 0.8);
  // The torque-free pieces on the same window, for contrast.
  o.dynamics = false;
  const JointSolution pieces = SolveJoint(sim.bundle, o);
  EXPECT_FALSE(pieces.dynamic);
  EXPECT_LT(ev.window.axis_rms_deg, 0.25 * EvaluateAttitude(sim.bundle, pieces.attitude).window.axis_rms_deg);
}

// Median over the intervals of the attitude variance reported over the model covariance's.
double MedianInflation(const JointSolution& sol) {
  std::vector<double> f = sol.piece_covariance_inflation;
  std::nth_element(f.begin(), f.begin() + f.size() / 2, f.end());
  return f[f.size() / 2];
}

TEST(JointEstimator, CorrelatedNoiseWidensTheRobustSigmas) {
  // Noise the model does not hold: an AR(1) of 0.004 V (twice the white noise) with a 0.03 s
  // correlation time on every channel, inside the band of the attitude's signal. Weighted as
  // white, its information is overstated; the cluster-robust covariance (clusters of 0.25 s)
  // sees the correlation. Measured on seed 1, the whole window, with this noise: err/sigma 1.40
  // with the model covariance (--covariance-cluster-s 0; its variance ratio ~1), 0.99 with the
  // robust one (ratio 2.6 at the median interval); with another draw of the same noise, 1.73 and
  // 1.07. On the clean flight the two agree (median ratio 0.99). Whole window: on 80-150 s the
  // axis sigma is the lunar data's and the priors', and the magnetometer's noise barely enters.
  const SimulationResult clean = SimulatePreset(1);
  SimulationResult coloured = clean;
  MagnetometerSamples& mag = coloured.bundle.magnetometer;
  std::mt19937 gen(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (std::vector<double>* ch : {&mag.x_v, &mag.y_v, &mag.z_v}) {
    double e = 0.0;
    for (size_t k = 0; k < ch->size(); ++k) {
      const double rho = k > 0 ? std::exp(-(mag.t_s[k] - mag.t_s[k - 1]) / 0.03) : 0.0;
      e = rho * e + std::sqrt(1.0 - rho * rho) * 0.004 * unit(gen);
      (*ch)[k] += e;
    }
  }
  const JointOptions o;
  const JointSolution a = SolveJoint(clean.bundle, o), b = SolveJoint(coloured.bundle, o);
  const Evaluation eb = EvaluateAttitude(coloured.bundle, b.attitude);
  std::cout << "[ measured ] median robust / model variance: clean " << MedianInflation(a) << ", coloured "
            << MedianInflation(b) << "; coloured err/sigma " << eb.window.error_over_sigma << ", axis RMS "
            << eb.window.axis_rms_deg << " deg\n";
  EXPECT_GT(MedianInflation(a), 0.7);
  EXPECT_LT(MedianInflation(a), 1.5);
  EXPECT_GT(MedianInflation(b), 2.0);
  EXPECT_GT(eb.window.error_over_sigma, 0.7);
  EXPECT_LT(eb.window.error_over_sigma, 1.3);
  // The flight's parameters take their sigmas from the same robust covariance: wider than the
  // model covariance's on the coloured flight.
  JointOptions model = o;
  model.covariance_cluster_s = 0.0;
  const JointSolution m = SolveJoint(coloured.bundle, model);
  // Measured: bias.c0_z 0.042 against 0.019, the asymmetry's c1 0.0032 against 0.0023
  // (induced.b9 1.04x: not held by the magnetometer's noise alone).
  for (const char* name : {"bias.c0_z", "inertia.asymmetry_c1"}) {
    const double robust_sigma = ParameterOf(b, name).second, model_sigma = ParameterOf(m, name).second;
    std::cout << "[ measured ] " << name << " sigma: robust " << robust_sigma << ", model " << model_sigma << "\n";
    EXPECT_GT(robust_sigma, 1.2 * model_sigma) << name;
  }
}

TEST(JointEstimator, AdaptiveStepsGiveTheFixedStepsAttitude) {
  // Window 80-150 s: the ascent's torque at its start, the torque-free coning after. The adapted
  // steps (0.15 rad of turn at |h| + sqrt(kappa): ~0.2 s in the torque-free part, 4x the fixed
  // 0.05 s) must not move the solution by more than a small part of its error (0.13 deg RMS here)
  // or of its sigma. Measured (seed 1): at most 0.0036 deg apart, the sigma 0.061 deg RMS (0.0058
  // deg since the solves stop at an extrapolated cost change below 1e-3, session 14); on
  // the whole window 0.0016 / 0.0017 deg RMS error fixed / adapted.
  const SimulationResult sim = SimulatePreset(1);
  JointOptions o = AscentWindow();
  ASSERT_GT(o.dynamic_step_turn_rad, 0.0);  // adapted by default
  const JointSolution adapted = SolveJoint(sim.bundle, o);
  o.dynamic_step_turn_rad = 0.0;
  const JointSolution fixed = SolveJoint(sim.bundle, o);
  ASSERT_EQ(adapted.attitude.rows.size(), fixed.attitude.rows.size());
  double max_diff_rad = 0.0, sigma2 = 0.0;
  for (size_t k = 0; k < fixed.attitude.rows.size(); ++k) {
    const Eigen::Vector3d a = adapted.attitude.rows[k].attitude.q_NED_B * Eigen::Vector3d::UnitX();
    const Eigen::Vector3d f = fixed.attitude.rows[k].attitude.q_NED_B * Eigen::Vector3d::UnitX();
    max_diff_rad = std::max(max_diff_rad, std::atan2(a.cross(f).norm(), a.dot(f)));
    sigma2 += std::pow(fixed.attitude.rows[k].sigma_axis_rad, 2);
  }
  const double sigma_rms_rad = std::sqrt(sigma2 / static_cast<double>(fixed.attitude.rows.size()));
  std::cout << "[ measured ] max diff " << RadToDeg(max_diff_rad) << " deg, sigma " << RadToDeg(sigma_rms_rad) << "\n";
  EXPECT_LT(RadToDeg(max_diff_rad), 0.01);
  EXPECT_LT(max_diff_rad, 0.25 * sigma_rms_rad);
}

TEST(JointEstimator, SpikesUnderTheMotorLineAreFoundAndReplaced) {
  // 1% of the values spiked by +-0.5 V, under the preset's 50 Hz motor line (up to 0.3 V): a
  // median test does not see them (measured: 10 of ~600 found, residuals 0.022 V); the
  // motor-line-annihilating prediction does, and the fitted spikes are taken out (measured on
  // seed 1, 140-170 s: the clean flight's residuals, 0.0011-0.0017 V; before the fit of spike
  // pairs, 0.0038 V with the samples near a spike rejected).
  SimulationConfig c = LoadSimulationConfig(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml");
  c.span = {120.0, 200.0};
  c.photometers.enabled = false;
  c.faults.spike_fraction = 0.01;
  const SimulationResult sim = Simulate(c, LoadFlightConfig(c.FlightPath()), 1);
  ASSERT_GT(sim.faults.spiked_values, 500u);
  JointOptions o;
  o.t_begin_s = 140.0;
  o.t_end_s = 170.0;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  // The spikes are found over the whole series, not only the window.
  EXPECT_NEAR(static_cast<double>(sol.magnetometer_spikes) / static_cast<double>(sim.faults.spiked_values), 1.0, 0.03)
      << sol.magnetometer_spikes << " found of " << sim.faults.spiked_values << "; residuals " << sol.magnetometer_rms_v.transpose();
  EXPECT_LT(sol.magnetometer_rms_v.maxCoeff(), 0.0022);
  const Evaluation ev = EvaluateAttitude(sim.bundle, sol.attitude);
  EXPECT_LT(ev.window.axis_rms_deg, 0.6);
}

TEST(JointEstimator, LowPassedSamplesMeetTheLowPassedPrediction) {
  // White noise only (no motor line, quantisation or jitter): every channel's residual is then the
  // noise through the low-pass, sigma x sqrt(sum h^2) = 0.002 V x 0.4526. The prediction at the
  // sample time keeps the vendor curve's spin harmonics above the 35 Hz cutoff, which the filter
  // took from the data: measured on seed 1, 85-115 s, lateral residuals 0.0015 V against the axial
  // 0.0009 V; through the same filter all three are 0.0009 V.
  SimulationConfig c = LoadSimulationConfig(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml");
  c.span = {70.0, 130.0};
  c.photometers.enabled = false;
  c.magnetometer.motor_enabled = false;
  c.magnetometer.telemetry_bits = 0;
  c.magnetometer.jitter_sigma_s = 0.0;
  const SimulationResult sim = Simulate(c, LoadFlightConfig(c.FlightPath()), 1);
  JointOptions o;
  o.t_begin_s = 85.0;  // across the split at 90.2 s: the dynamic model
  o.t_end_s = 115.0;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  ASSERT_TRUE(sol.dynamic);
  EXPECT_EQ(sol.lowpass_half_taps, 100);  // auto at 333/s
  EXPECT_EQ(sol.decimation, 3);
  const std::vector<double> h = LowpassKernel(o.lowpass_cutoff_hz, 333.0, sol.lowpass_half_taps);
  double gain2 = 0.0;
  for (double v : h) gain2 += v * v;
  const double noise_V = c.magnetometer.noise_sigma_V * std::sqrt(gain2);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(sol.magnetometer_rms_v(j) / noise_V, 1.0, 0.05) << "axis " << j;
  o.lowpass_prediction = false;
  const JointSolution at_sample_time = SolveJoint(sim.bundle, o);
  EXPECT_NEAR(at_sample_time.magnetometer_rms_v(0) / noise_V, 1.0, 0.05);
  EXPECT_GT(at_sample_time.magnetometer_rms_v(1) / noise_V, 1.3);
  EXPECT_GT(at_sample_time.magnetometer_rms_v(2) / noise_V, 1.3);
}

TEST(JointEstimator, DroppedRowsAreFilledAndALongGapOnlyCostsItsReach) {
  // 2% of the magnetometer rows dropped in runs of ~10 (the bench's dropouts variant) and a
  // 0.5 s telemetry loss at 100 s. The short gaps are filled from a local fit and cost the fit
  // samples within 15 rows; the long one is bridged and costs every sample whose low-pass reaches
  // it (0.5 s plus the kernel's +-100 rows of 30 s). Against the same flight without dropouts
  // (a short window: the axis is known to ~0.3 deg only).
  SimulationConfig c = LoadSimulationConfig(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml");
  c.span = {70.0, 130.0};
  c.photometers.enabled = false;
  const SimulationResult clean = Simulate(c, LoadFlightConfig(c.FlightPath()), 1);
  c.faults.dropout_fraction = 0.02;
  SimulationResult sim = Simulate(c, LoadFlightConfig(c.FlightPath()), 1);
  MagnetometerSamples& mag = sim.bundle.magnetometer;
  MagnetometerSamples kept;
  for (size_t i = 0; i < mag.size(); ++i) {
    if (mag.t_s[i] >= 100.0 && mag.t_s[i] < 100.5) continue;
    kept.t_s.push_back(mag.t_s[i]);
    kept.x_v.push_back(mag.x_v[i]);
    kept.y_v.push_back(mag.y_v[i]);
    kept.z_v.push_back(mag.z_v[i]);
  }
  mag = kept;
  JointOptions o;
  o.t_begin_s = 85.0;
  o.t_end_s = 115.0;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  const JointSolution ref = SolveJoint(clean.bundle, o);
  EXPECT_TRUE(sol.converged) << sol.termination;
  const double total = static_cast<double>(sol.magnetometer_used + sol.magnetometer_rejected);
  const double rejected = static_cast<double>(sol.magnetometer_rejected) / total;
  const double rms = EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg;
  const double rms_ref = EvaluateAttitude(clean.bundle, ref.attitude).window.axis_rms_deg;
  // Measured: 16% rejected (33% before the filling), residuals within 0.6% of the clean flight's
  // on each axis, axis RMS 0.28 deg against 0.32 deg.
  EXPECT_GT(rejected, 0.04);
  EXPECT_LT(rejected, 0.22);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(sol.magnetometer_rms_v(j) / ref.magnetometer_rms_v(j), 1.0, 0.05) << j;
  EXPECT_LT(rms, 1.5 * rms_ref);
}

TEST(JointEstimator, PitchDampingOfAnotherFormIsFittedByTheDampingTerm) {
  // configs/sim/a09_209_1_damping.yaml: transverse aerodynamic damping in proportion to the
  // dynamic pressure (c / k = 0.01 s at every speed), where the torque model's damping is the
  // standard C_mq form, in proportion to q / |v| (models/spin_dynamics.h). Before the damping
  // term the misfit on ascent and descent dragged the whole flight: seed 1 not converged at
  // 30 deg without the interval loss, 0.28 deg with it. Measured with the term: 0.0091 deg,
  // residuals 0.0011-0.0017 V (the clean flight's), damping 0.0152 s (the simulator's ratio at
  // ~660 m/s). The whole window (~25 s here).
  const SimulationResult sim =
      SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1_damping.yaml", 1);
  const JointSolution sol = SolveJoint(sim.bundle, JointOptions());
  ASSERT_TRUE(sol.dynamic);
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_LT(sol.magnetometer_rms_v.maxCoeff(), 0.0025);
  EXPECT_LT(EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg, 0.03);
  EXPECT_GT(sol.aero[3], 0.005);
  EXPECT_LT(sol.aero[3], 0.03);
}

// The A09.209-1 preset with a smaller cone [deg] (a flight made with another geometry).
SimulationResult SmallConeFlight(double half_cone_deg, std::uint64_t seed) {
  SimulationConfig c = LoadSimulationConfig(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml");
  c.attitude.half_cone_rad = DegToRad(half_cone_deg);
  return Simulate(c, LoadFlightConfig(c.FlightPath()), seed);
}

void ExpectFollowedAndHonest(const SimulationResult& sim, const JointSolution& sol) {
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_FALSE(sol.fit_failed);
  const ErrorStats e = EvaluateAttitude(sim.bundle, sol.attitude).window;
  EXPECT_LT(e.axis_rms_deg, 0.005);
  EXPECT_GT(e.error_over_sigma, 0.5);
  EXPECT_LT(e.error_over_sigma, 1.5);
}

// The small-cone flight solved with the default options: the growth's fallback ran (its reason
// holding `reason`), and the attitude is followed and honest.
void ExpectFallbackFollows(double half_cone_deg, std::uint64_t seed, const std::string& reason) {
  const SimulationResult sim = SmallConeFlight(half_cone_deg, seed);
  const JointSolution sol = SolveJoint(sim.bundle, JointOptions());
  ASSERT_TRUE(sol.dynamic);
  EXPECT_FALSE(sol.growth_fallback.empty());
  EXPECT_NE(sol.growth_fallback.find(reason), std::string::npos) << sol.growth_fallback;
  ExpectFollowedAndHonest(sim, sol);
}

TEST(JointEstimator, GrowthFallsBackToAHeldTorqueModelWhereTheEndsPullItApart) {
  // A small cone instead of 26 deg. The growth's local solves with the torque model free fitted it
  // to each end's altitudes in turn (a0 -0.05 / 0.39 / 0.006 / 0.48 in successive steps on a 12
  // deg cone) until the integration at the other end diverged and no solve was usable ("Residual
  // and Jacobian evaluation failed", and every row of the failed blocks in Ceres's log); that try
  // now ends in the growth. With the torque model held in the local solves: 0.0015 deg, err/sigma
  // 0.75, chi2 fraction 0.978 (12 deg, seed 1). Since session 14 (no all-node solves in the free
  // growth) the 12 deg cone's seeds 1, 3 and 4 grow without the fallback; a 9 deg cone's seed 4
  // diverges as described (the fallback then 0.0013 deg, err/sigma 0.66).
  ExpectFallbackFollows(9.0, 4, "integration diverged in the growth");
}

TEST(JointEstimator, GrowthFallsBackWhereItsResidualsAreFarAboveTheAnchors) {
  // A 12 deg cone: the first try's growth ended usable but 0.28-0.38 V from the data (seed 3 until
  // session 14; the anchor's torque-free fit 0.0024-0.0029 V); it ran on through 10 noise passes
  // to 18.8 deg with sigmas of 1.7 deg, 34 s. Now the misfit after the growth ends that try. Seed 2
  // since session 14: 0.38-0.40 V after the growth, the fallback 0.0018 deg, err/sigma 0.90.
  ExpectFallbackFollows(12.0, 2, "magnetometer residuals");
}

TEST(JointEstimator, TheFallbacksGrowthSolvesAllNodesOftenEnoughForTheDescent) {
  // A 6 deg cone (seed 1): the first try ends 0.18-0.34 V from the data at the end of the growth;
  // the fallback with its all-node solves every 20 steps too, its local solves (the torque model
  // held) misfitting from ~320 s on as the descent's torque grew (it had given 17 deg with sigmas
  // of 1.8 deg, exit 0, before the misfit checks). With them every 5 steps: 0.0015 deg, err/sigma
  // 0.73.
  ExpectFallbackFollows(6.0, 1, "");
}

TEST(JointEstimator, AWindowWhoseAnchorIsNotTorqueFreeIsAFailedFitNotAnAttitude) {
  // 51-90 s: the longest segment, the anchor, is 62.8-90.2 s of ascent torque. The first try
  // misfits by ~60% of the data's spread; the fallback fits the magnetometer (0.3%) with the
  // attitude 3.4 deg off, its lunar readouts 1.9x their timing sigma out of plane (6.7 deg off,
  // with sigmas of 1.9 deg, exit 0, before fit_failed). Flagged, or a ComputationError; never a
  // plain solution.
  SimulationConfig c = LoadSimulationConfig(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml");
  c.span = {45.0, 95.0};
  const SimulationResult sim = Simulate(c, LoadFlightConfig(c.FlightPath()), 1);
  JointOptions o;
  o.t_begin_s = 51.0;
  o.t_end_s = 90.0;
  try {
    const JointSolution sol = SolveJoint(sim.bundle, o);
    EXPECT_TRUE(sol.fit_failed);
    EXPECT_GT(EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg, 0.1);  // why it is flagged
  } catch (const ComputationError&) {
    SUCCEED();
  }
}

TEST(JointEstimator, ReadoutsTheFitDoesNotUseAreNotJudged) {
  // The photometer-derived angles alone (bench/accuracy.py --variant photometer_only), clean seed
  // 11: 0.003 deg, but the clock offset, which only the readouts pin to their timing sigma, 2.3 ms
  // (2.4 sigma) off, so the unused readouts lie 5.1 deg out of plane; the readout check had made
  // that a failed fit (exit 1).
  const SimulationResult sim = SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml", 11);
  JointOptions o;
  o.use_readout_times = false;
  o.use_sensor_angles = false;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  EXPECT_EQ(sol.readouts_used, 0u);
  EXPECT_TRUE(std::isfinite(sol.readout_rms_deg));  // still reported, as a check
  EXPECT_FALSE(sol.fit_failed);
  ExpectFollowedAndHonest(sim, sol);
}

// configs/sim/a09_209_1_mismatch.yaml seed 1: a layered atmosphere (and 0.8% inertia asymmetry)
// the torque model's form does not follow. Measured on the whole window: with the nodes' log
// torque offsets 0.030 deg (err/sigma 1.08), the offsets about +2.4 on ascent and descent (with
// a0 2.5 lower: the density profile's shape) and 0 in the torque-free middle; held at 0
// (--no-log-torque) 0.093 deg (err/sigma 2.2). Each whole window takes ~30 s here.
SimulationResult MismatchFlight() {
  return SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1_mismatch.yaml", 1);
}

TEST(JointEstimator, LogTorqueOffsetsFollowAnAtmosphereTheModelsFormDoesNot) {
  const SimulationResult sim = MismatchFlight();
  const JointSolution sol = SolveJoint(sim.bundle, JointOptions());
  ASSERT_TRUE(sol.dynamic);
  EXPECT_TRUE(sol.converged) << sol.termination;
  EXPECT_LT(EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg, 0.05);
  ASSERT_EQ(sol.piece_log_torque.size(), sol.node_times_s.size());
  double ascent = 0.0, middle = 0.0;
  for (size_t i = 0; i < sol.node_times_s.size(); ++i) {
    const double t = sol.node_times_s[i];
    if (t < 62.8) ascent = std::max(ascent, sol.piece_log_torque[i]);
    if (t > 150.0 && t < 300.0) middle = std::max(middle, std::abs(sol.piece_log_torque[i]));
  }
  EXPECT_GT(ascent, 0.5);
  EXPECT_LT(middle, 0.01);
  // The body's 0.8% transverse asymmetry (I_yy = 1.008 I_t: c = (0.008, 0)) is the wobble's
  // (models/spin_dynamics.h): measured c1 0.0085 +- 0.0008, c2 0.0001 +- 0.0008. Without it the
  // axis error's part at twice the spin (0.002 deg) had put the whole window's chi2 fraction at
  // 0.800, against 0.916 with it.
  const auto [c1, s1] = ParameterOf(sol, "inertia.asymmetry_c1");
  const auto [c2, s2] = ParameterOf(sol, "inertia.asymmetry_c2");
  EXPECT_NEAR(c1, 0.008, 3.0 * s1);
  EXPECT_NEAR(c2, 0.0, 3.0 * s2);
  EXPECT_LT(s1, 0.002);
  EXPECT_GT(EvaluateAttitude(sim.bundle, sol.attitude).window.chi2_below_95, 0.85);
  // The summary says it in words: "0.85% +- 0.08%, the larger principal transverse axis at 0.3 +-
  // 3.1 deg from body +y".
  EXPECT_NE(JointSolutionText(sol).find("inertia asymmetry (I_1 - I_2) / (I_1 + I_2) 0.8"), std::string::npos)
      << JointSolutionText(sol);
}

TEST(JointEstimator, HeldLogTorqueOffsetsLeaveTheLayeredAtmospheresError) {
  const SimulationResult sim = MismatchFlight();
  JointOptions o;
  o.dynamic_log_torque = false;
  const JointSolution sol = SolveJoint(sim.bundle, o);
  ASSERT_TRUE(sol.dynamic);
  for (double d : sol.piece_log_torque) EXPECT_NEAR(d, 0.0, 1e-6);  // held by their priors
  EXPECT_GT(EvaluateAttitude(sim.bundle, sol.attitude).window.axis_rms_deg, 0.07);
}

TEST(JointEstimator, AutoLengthsFollowTheTelemetryRate) {
  // The lengths in time of 3 and 100 samples at 333/s; a set option is kept as it is.
  JointOptions o;
  const std::vector<std::array<double, 3>> rate_decimation_half = {
      {1000.0 / 3.0, 3, 100}, {333.0, 3, 100}, {100.0, 1, 30}, {1000.0, 9, 300}, {2000.0, 18, 600},
      {1e6, 9000, 10000}};
  for (const auto& [rate_hz, decimation, half] : rate_decimation_half) {
    EXPECT_EQ(EffectiveDecimation(o, rate_hz), decimation) << rate_hz;
    EXPECT_EQ(EffectiveLowpassHalfTaps(o, rate_hz), half) << rate_hz;
  }
  EXPECT_EQ(EffectiveDecimation(o, 10.0), 1);
  EXPECT_EQ(EffectiveLowpassHalfTaps(o, 1.0), 1);
  o.decimation = 5;
  o.lowpass_half_taps = 77;
  EXPECT_EQ(EffectiveDecimation(o, 2000.0), 5);
  EXPECT_EQ(EffectiveLowpassHalfTaps(o, 2000.0), 77);
}

TEST(JointEstimator, BadOptionsAreInputErrors) {
  JointOptions o;
  o.decimation = -1;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.lowpass_half_taps = 10001;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.decimation = 0;  // auto
  o.lowpass_half_taps = 0;
  EXPECT_NO_THROW(o.Check());
  o = JointOptions();
  o.t_begin_s = 200;
  o.t_end_s = 100;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.drift_piece_s = 0.1;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.anchor_trim_factor = 0.5;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.hypotheses_full = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.interval_loss_factor = -1.0;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.aero_damping_prior_sigma_s = 0.0;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.dynamic_step_turn_rad = -0.1;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.dynamic_log_torque_sigma_per_sqrt_s = 0.0;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.covariance_cluster_s = -0.1;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace spinaxis
