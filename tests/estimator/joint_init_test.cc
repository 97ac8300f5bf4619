// Tests of the joint estimator's initialisation (estimator/joint_init.h) on simulated flights.
// The initialiser sees only the bundle (volts, readout times, config) and the environment; the
// truth (SimulationResult::truth, ConingFromState at the window's middle) is used only to check.
#include "estimator/joint_init.h"

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "estimator/simulation_config.h"
#include "estimator/simulator.h"
#include "models/coning.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

const std::string kSimDir = std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/";

struct SimSetup {
  std::string preset = "clean_cone.yaml";
  double t0_s = 120.0, t1_s = 160.0;
  std::optional<std::uint64_t> seed;
  double noise_sigma_V = -1.0;  ///< < 0: the preset's
  bool motor = false;           ///< switch the motor line on (clean cone only)
  double mag_rate_hz = 0.0;     ///< > 0: the magnetometer telemetered at this rate instead
};

SimulationResult RunSim(const SimSetup& s) {
  SimulationConfig c = LoadSimulationConfig(kSimDir + s.preset);
  c.span = {s.t0_s, s.t1_s};
  c.photometers.enabled = false;
  if (s.noise_sigma_V >= 0.0) c.magnetometer.noise_sigma_V = s.noise_sigma_V;
  if (s.motor) c.magnetometer.motor_enabled = true;
  // The brief's bounds are for the geometry alone: the nominal lunar mounting and clock (the
  // estimator's priors absorb their per-flight errors later, not the initialisation).
  c.lunar_sensor.mu_error_sigma_rad = 0.0;
  c.lunar_sensor.clock_offset_sigma_s = 0.0;
  FlightConfig flight = LoadFlightConfig(c.FlightPath());
  if (s.mag_rate_hz > 0.0) flight.magnetometer.sample_rate_hz = s.mag_rate_hz;
  return Simulate(c, flight, s.seed);
}

/// The truth's closed form at t_s (from the truth state, only for checking).
ConingParams<double> TruthConing(const SimulationResult& r, double t_s) {
  const AxisymmetricInertia axi{r.inertia_B_kgm2(0, 0), r.inertia_B_kgm2(1, 1)};
  return ConingFromState(axi, r.truth->RotationNedFromBody(t_s), r.truth->BodyRate_B(t_s), t_s);
}

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

struct Errors {
  double spin_rel, precession_rel, alpha_deg, beta_deg, axis_max_deg, axis_rms_deg, lateral_rel;
  double seconds;
  size_t n_hyp;
};

/// Runs the initialiser on the simulated window and compares its best hypothesis with the truth.
Errors Evaluate(const SimulationResult& r, double t0, double t1, const std::string& name) {
  const JointInitResult init = InitialiseSegment(r.bundle, *r.environment, t0, t1);
  EXPECT_FALSE(init.hypotheses.empty());
  const double tm = init.diagnostics.t_ref_s;
  const ConingParams<double> truth = TruthConing(r, tm);
  const InitHypothesis& best = init.hypotheses.front();
  const ConingParams<double> est =
      ConingFromBlocks(best.segment.L_NED.data(), best.segment.motion.data(), best.segment.t_ref_s);
  const Eigen::Vector3d h_NED = NedFromNeu<double>(r.environment->At(tm).field_N_mG).normalized();
  Errors e{};
  e.spin_rel = std::abs(est.relative_spin_rate_rad_s / truth.relative_spin_rate_rad_s - 1.0);
  e.precession_rel = std::abs(est.precession_rate_rad_s / truth.precession_rate_rad_s - 1.0);
  e.alpha_deg = RadToDeg(std::abs(est.half_cone_rad - truth.half_cone_rad));
  e.beta_deg = RadToDeg(std::abs(best.beta_H_rad - Angle(h_NED, truth.L_NED)));
  const double lat_truth = MeanLateralPhaseRate(truth.half_cone_rad, Angle(h_NED, truth.L_NED),
                                                truth.precession_rate_rad_s, truth.relative_spin_rate_rad_s);
  e.lateral_rel = std::abs(init.diagnostics.lateral.rate_rad_s / lat_truth - 1.0);
  double ss = 0.0;
  int count = 0;
  for (double tk = t0; tk <= t1 + 1e-9; tk += 0.25, ++count) {
    const double a = RadToDeg(Angle(AxisNed(est, tk), r.truth->RotationNedFromBody(tk).col(0)));
    e.axis_max_deg = std::max(e.axis_max_deg, a);
    ss += a * a;
  }
  e.axis_rms_deg = std::sqrt(ss / count);
  e.seconds = init.diagnostics.seconds;
  e.n_hyp = init.hypotheses.size();
  std::printf(
      "[%s] spin w_r rel err %.2e (w_r est %.6f truth %.6f rad/s), lateral-rate rel err %.2e, precession rel "
      "err %.2e, alpha err %.3f deg, beta_H err %.3f deg, axis err max %.3f rms %.3f deg, %zu hyps, "
      "best score %.3g (mag rms %.2f mG, lunar rms %.4f rad, %zu readouts), next score %.3g, %.1f ms\n",
      name.c_str(), e.spin_rel, est.relative_spin_rate_rad_s, truth.relative_spin_rate_rad_s, e.lateral_rel,
      e.precession_rel, e.alpha_deg, e.beta_deg, e.axis_max_deg, e.axis_rms_deg, e.n_hyp, best.score,
      best.magnetometer_rms_mG, best.lunar_phase_rms_rad, best.n_readouts,
      init.hypotheses.size() > 1 ? init.hypotheses[1].score : -1.0, 1e3 * e.seconds);
  for (const InitHypothesis& h : init.hypotheses)
    std::printf("    %-60s score %10.3g mag %8.2f mG lunar %.4f rad line %.4f rad\n", h.label.c_str(), h.score,
                h.magnetometer_rms_mG, h.lunar_phase_rms_rad, h.line_fit_rms_rad);
  return e;
}

void ExpectWithinBrief(const Errors& e, double axis_deg) {
  EXPECT_LT(e.spin_rel, 1e-3);
  EXPECT_LT(e.precession_rel, 0.02);
  EXPECT_LT(e.alpha_deg, 2.0);
  EXPECT_LT(e.beta_deg, 2.0);
  EXPECT_LT(e.axis_max_deg, axis_deg);
}

TEST(JointInit, MeanLateralRateMatchesClosedForm) {
  // Unwrapped atan2(h_Bz, h_By) of the closed form over 10 precession cycles vs the formula,
  // for fields inside and outside the cone, with alpha below and above 90 deg.
  struct Case {
    double alpha_deg, beta_deg;
  };
  const Case cases[] = {{12, 156}, {26, 146}, {26, 160}, {30, 20}, {30, 40}, {120, 80}, {150, 20}};
  for (const Case& c : cases) {
    ConingParams<double> p;
    p.L_NED = Eigen::Vector3d(0.3, -0.4, -0.8).normalized();
    p.half_cone_rad = DegToRad(c.alpha_deg);
    p.precession_rate_rad_s = 2.0 * kPi / 8.7;
    p.relative_spin_rate_rad_s = 2.0 * kPi / 0.175 - p.precession_rate_rad_s * std::cos(p.half_cone_rad);
    p.precession_phase_rad = 0.3;
    p.spin_phase_rad = -1.1;
    const Eigen::Matrix3d C = ConingReferenceFrame<double>(p.L_NED);
    const double b = DegToRad(c.beta_deg);
    const Eigen::Vector3d h_NED = C * Eigen::Vector3d(std::cos(b), std::sin(b) * std::cos(0.7), std::sin(b) * std::sin(0.7));
    const double T = 10 * 8.7;
    std::vector<double> ts, ph;
    for (double tk = 0.0; tk <= T + 1e-12; tk += 0.002) {
      const Eigen::Vector3d hB = RotationNedFromBody(p, tk).transpose() * h_NED;
      ts.push_back(tk);
      ph.push_back(std::atan2(hB(2), hB(1)));
    }
    const std::vector<double> un = UnwrapPhasePredicted(ts, ph);
    const double mean_rate = (un.back() - un.front()) / T;
    const double formula = MeanLateralPhaseRate(p.half_cone_rad, b, p.precession_rate_rad_s, p.relative_spin_rate_rad_s);
    // The phase over whole precession cycles is exact up to the oscillation of chi (< 2 pi).
    EXPECT_NEAR(mean_rate, formula, 2.0 * kPi / T) << "alpha " << c.alpha_deg << " beta " << c.beta_deg;
    // The other case's formula is off by w_p (so the test separates inside from outside).
    const double sign_ca = std::cos(p.half_cone_rad) >= 0.0 ? 1.0 : -1.0;
    const bool outside = std::abs(formula + p.relative_spin_rate_rad_s) > 1e-12;
    const double other = outside ? -p.relative_spin_rate_rad_s
                                 : -p.relative_spin_rate_rad_s - sign_ca * p.precession_rate_rad_s;
    EXPECT_GT(std::abs(mean_rate - other), 0.5 * p.precession_rate_rad_s) << c.alpha_deg << " " << c.beta_deg;
  }
}

TEST(JointInit, AxialSinusoidFitRecoversFrequencyAndEnvelope) {
  std::vector<double> ts, u;
  const double w = 2.0 * kPi / 8.671, c = -0.6, amp = 0.3, t_max = 141.0;
  for (double tk = 120.0; tk <= 160.0; tk += 0.03) {
    ts.push_back(tk);
    u.push_back(c + amp * std::cos(w * (tk - t_max)));
  }
  const AxialFit f = FitAxialSinusoid(ts, u, 1.0, 80.0, 140.0);
  EXPECT_NEAR(f.precession_rate_rad_s, w, 1e-7);
  EXPECT_NEAR(f.mean, c, 1e-8);
  EXPECT_NEAR(f.amplitude, amp, 1e-8);
  EXPECT_NEAR(std::remainder(f.t_max_s - t_max, 8.671), 0.0, 1e-5);
  EXPECT_THROW(FitAxialSinusoid(ts, u, 5.0, 2.0, 140.0), InputError);
}

TEST(JointInit, CleanCone) {
  const SimulationResult r = RunSim({});
  const Errors e = Evaluate(r, 120.0, 160.0, "clean cone");
  ExpectWithinBrief(e, 1.0);
  EXPECT_LT(e.seconds, 2.0);
}

TEST(JointInit, CleanConeNoiseMotorOtherSeed) {
  SimSetup s;
  s.seed = 7;
  s.noise_sigma_V = 0.01;  // 2.5 mG white noise (5x the A09.209-1 preset)
  s.motor = true;
  const SimulationResult r = RunSim(s);
  const Errors e = Evaluate(r, 120.0, 160.0, "clean cone, noise 0.01 V, motor, seed 7");
  ExpectWithinBrief(e, 2.0);
}

TEST(JointInit, A09Preset) {
  SimSetup s;
  s.preset = "a09_209_1.yaml";
  const SimulationResult r = RunSim(s);
  const Errors e = Evaluate(r, 120.0, 160.0, "A09.209-1 preset, seed 1");
  ExpectWithinBrief(e, 3.0);
  // A 10 s sub-window (1.15 precession periods, 57 readouts) of the same flight.
  const Errors e10 = Evaluate(r, 130.0, 140.0, "A09.209-1 preset, seed 1, 130-140 s");
  ExpectWithinBrief(e10, 3.0);
}

TEST(JointInit, A09PresetOtherSeedMoreNoise) {
  SimSetup s;
  s.preset = "a09_209_1.yaml";
  s.seed = 12345;
  s.noise_sigma_V = 0.006;
  const SimulationResult r = RunSim(s);
  const Errors e = Evaluate(r, 120.0, 160.0, "A09.209-1 preset, noise 0.006 V, seed 12345");
  ExpectWithinBrief(e, 3.0);
}

// Telemetry at other rates than the 333/s the initialisation's decimation was measured on: at
// 100/s it keeps every low-passed sample (at least 5 per period of its 20 Hz cutoff), at 1000/s
// every 10th.
TEST(JointInit, A09PresetAtOtherTelemetryRates) {
  for (double rate : {100.0, 1000.0}) {
    SimSetup s;
    s.preset = "a09_209_1.yaml";
    s.mag_rate_hz = rate;
    const SimulationResult r = RunSim(s);
    ASSERT_NEAR(static_cast<double>(r.bundle.magnetometer.t_s.size()) / 40.0, rate, 0.02 * rate);
    const Errors e = Evaluate(r, 120.0, 160.0, "A09.209-1 preset at " + std::to_string(rate) + " samples/s");
    ExpectWithinBrief(e, 3.0);
  }
}

TEST(JointInit, RejectsBadInput) {
  const SimulationResult r = RunSim({});
  JointInitOptions bad;
  bad.lateral_poly_degree = 0;
  EXPECT_THROW(InitialiseSegment(r.bundle, *r.environment, 120.0, 160.0, bad), InputError);
  EXPECT_THROW(InitialiseSegment(r.bundle, *r.environment, 150.0, 140.0), InputError);
  EXPECT_THROW(InitialiseSegment(r.bundle, *r.environment, 130.0, 130.1), InputError);  // 33 samples
}

}  // namespace
}  // namespace spinaxis
