// \brief End-to-end tests of the joint estimator on simulated flights (truth never fed in).
#include "estimator/joint_estimator.h"

#include <filesystem>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "estimator/evaluation.h"
#include "estimator/simulator.h"
#include "models/errors.h"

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

TEST(JointEstimator, BadOptionsAreInputErrors) {
  JointOptions o;
  o.decimation = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = JointOptions();
  o.t_begin_s = 200;
  o.t_end_s = 100;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace spinaxis
