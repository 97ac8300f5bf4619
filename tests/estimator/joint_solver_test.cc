// \brief Tests of joint_detail::RunJointSolver's stopping rules (estimator/joint_data.h) on a
// nonlinear curve fit whose optimum Ceres's own tolerances find: a stop by min_cost_change or by
// min_extrapolated_change ends in fewer iterations, within the rule's tolerance of that optimum's
// cost.
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "estimator/joint_data.h"

namespace spinaxis {
namespace {

using joint_detail::JointSolverControl;
using joint_detail::RunJointSolver;

// y = c exp(-a t) sin(b t + d) with unit-sigma noise: mildly nonlinear, so Levenberg-Marquardt
// from a start near the optimum takes steps that its linear model predicts better and better.
struct DampedSine {
  DampedSine(double t, double y) : t(t), y(y) {}
  template <typename T>
  bool operator()(const T* p, T* r) const {
    r[0] = p[2] * exp(-p[0] * t) * sin(p[1] * t + p[3]) - y;
    return true;
  }
  double t, y;
};

struct Fit {
  ceres::Solver::Summary summary;
  std::array<double, 4> p;
};

Fit SolveDampedSine(const JointSolverControl& control) {
  const std::array<double, 4> truth = {0.3, 2.0, 50.0, 0.4};
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  Fit fit;
  fit.p = {0.45, 2.2, 30.0, 0.0};  // tens of percent off: rejected steps, then ~9 accepted  // a few percent off
  ceres::Problem problem;
  for (int k = 0; k < 2000; ++k) {
    const double t = 0.005 * k;
    const double y = truth[2] * std::exp(-truth[0] * t) * std::sin(truth[1] * t + truth[3]) + noise(rng);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DampedSine, 1, 4>(new DampedSine(t, y)), nullptr,
                             fit.p.data());
  }
  fit.summary = RunJointSolver(&problem, 50, false, control);
  return fit;
}

size_t SuccessfulSteps(const ceres::Solver::Summary& s) {
  size_t n = 0;
  for (const ceres::IterationSummary& it : s.iterations) n += it.iteration > 0 && it.step_is_successful;
  return n;
}

TEST(RunJointSolver, ExtrapolatedStopEndsEarlyWithinItsToleranceOfTheOptimum) {
  JointSolverControl plain;  // Ceres's tolerances only
  const Fit reference = SolveDampedSine(plain);
  ASSERT_EQ(reference.summary.termination_type, ceres::CONVERGENCE) << reference.summary.message;
  ASSERT_GE(SuccessfulSteps(reference.summary), 5u) << "the test needs a fit of several steps";

  for (const double tol : {1e-2, 1.0}) {
    JointSolverControl control = plain;
    control.min_extrapolated_change = tol;
    const Fit fit = SolveDampedSine(control);
    EXPECT_EQ(fit.summary.termination_type, ceres::CONVERGENCE) << fit.summary.message;
    EXPECT_NE(fit.summary.message.find("min_extrapolated_change"), std::string::npos) << fit.summary.message;
    EXPECT_LT(SuccessfulSteps(fit.summary), SuccessfulSteps(reference.summary)) << "tolerance " << tol;
    // The steps not taken would have lowered the cost by less than the tolerance.
    EXPECT_GE(fit.summary.final_cost, reference.summary.final_cost - 1e-9);
    EXPECT_LT(fit.summary.final_cost - reference.summary.final_cost, tol) << "tolerance " << tol;
    // It ended at the first accepted step whose extrapolation was below the tolerance.
    std::vector<double> changes;
    for (const ceres::IterationSummary& it : fit.summary.iterations)
      if (it.iteration > 0 && it.step_is_successful) changes.push_back(it.cost_change);
    ASSERT_GE(changes.size(), 2u);
    for (size_t k = 1; k < changes.size(); ++k)
      EXPECT_EQ(changes[k] * changes[k] < tol * changes[k - 1], k + 1 == changes.size()) << "step " << k;
  }
}

TEST(RunJointSolver, MinCostChangeStopIsReportedAsConvergence) {
  JointSolverControl control;
  control.initial_radius = 1e10;
  control.min_cost_change = 1e-3;
  const Fit fit = SolveDampedSine(control);
  EXPECT_EQ(fit.summary.termination_type, ceres::CONVERGENCE) << fit.summary.message;
  EXPECT_NE(fit.summary.message.find("min_cost_change"), std::string::npos) << fit.summary.message;
  const ceres::IterationSummary& last = fit.summary.iterations.back();
  EXPECT_TRUE(!last.step_is_successful || last.cost_change < 1e-3);
}

// The damped sine plus an error the Jacobian does not see: a_w sin(K sum(p)) on every residual,
// a cost rougher than the linear model below a few 1e-2 (as the dynamic stage's all-sample solves
// on Jacobians from a coarser integration).
class RoughDampedSine final : public ceres::SizedCostFunction<1, 4> {
 public:
  RoughDampedSine(double t, double y) : t_(t), y_(y) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    const double* q = p[0];
    const double e = std::exp(-q[0] * t_), s = std::sin(q[1] * t_ + q[3]), c = std::cos(q[1] * t_ + q[3]);
    r[0] = q[2] * e * s - y_ + kWiggle * std::sin(kFrequency * (q[0] + q[1] + q[2] + q[3]));
    if (J && J[0]) {
      J[0][0] = -t_ * q[2] * e * s;
      J[0][1] = t_ * q[2] * e * c;
      J[0][2] = e * s;
      J[0][3] = q[2] * e * c;
    }
    return true;
  }
  static constexpr double kWiggle = 3e-3, kFrequency = 1e5;

 private:
  double t_, y_;
};

Fit SolveRoughDampedSine(const JointSolverControl& control) {
  const std::array<double, 4> truth = {0.3, 2.0, 50.0, 0.4};
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  Fit fit;
  fit.p = {0.33, 2.05, 45.0, 0.35};
  ceres::Problem problem;
  for (int k = 0; k < 2000; ++k) {
    const double t = 0.005 * k;
    const double y = truth[2] * std::exp(-truth[0] * t) * std::sin(truth[1] * t + truth[3]) + noise(rng);
    problem.AddResidualBlock(new RoughDampedSine(t, y), nullptr, fit.p.data());
  }
  fit.summary = RunJointSolver(&problem, 50, false, control);
  return fit;
}

TEST(RunJointSolver, SettledPredictionStopsAtTheFirstRejectedGaussNewtonStepPredictingLittle) {
  JointSolverControl plain;
  plain.initial_radius = 1e10;  // the dynamic stage's global solves': Gauss-Newton steps
  const Fit reference = SolveRoughDampedSine(plain);
  // The premise: at its end the plain solve rejects several steps in a row (the roughness).
  size_t trailing_rejected = 0;
  for (auto it = reference.summary.iterations.rbegin();
       it != reference.summary.iterations.rend() && !it->step_is_successful && it->iteration > 0; ++it)
    ++trailing_rejected;
  ASSERT_GE(trailing_rejected, 2u) << reference.summary.FullReport();

  JointSolverControl control = plain;
  control.settled_prediction = 0.05;
  const Fit fit = SolveRoughDampedSine(control);
  EXPECT_EQ(fit.summary.termination_type, ceres::CONVERGENCE) << fit.summary.message;
  EXPECT_NE(fit.summary.message.find("settled_prediction"), std::string::npos) << fit.summary.message;
  EXPECT_LT(fit.summary.iterations.size(), reference.summary.iterations.size());
  // It ended at a rejected step that predicted less than the tolerance, the first such.
  for (const ceres::IterationSummary& it : fit.summary.iterations) {
    if (it.iteration == 0) continue;
    const double predicted = it.cost_change / it.relative_decrease;
    const bool last = &it == &fit.summary.iterations.back();
    EXPECT_EQ(!it.step_is_successful && std::abs(predicted) < 0.05, last) << "iteration " << it.iteration;
  }
  // Where it stopped, the plain solve's further steps gained at most the tolerance (and the
  // roughness).
  EXPECT_LT(fit.summary.final_cost - reference.summary.final_cost, 0.05 + 0.1);
  std::printf("[ measured ] plain: %zu iterations, final cost %.6f; settled at %zu, %.6f\n",
              reference.summary.iterations.size(), reference.summary.final_cost, fit.summary.iterations.size(),
              fit.summary.final_cost);
}

}  // namespace
}  // namespace spinaxis
