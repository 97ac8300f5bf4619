// \brief Tests of the legacy pipeline: the roll helper against frames.h, and the whole method on
// a simulated A09.209-1 flight against its truth.
#include "estimator/legacy_method.h"

#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "estimator/evaluation.h"
#include "estimator/simulator.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

TEST(LegacyMethod, RollFromLateralFieldMatchesAxisRollFromRotation) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Matrix3d R = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
    const Eigen::Vector3d field_N(u(rng), u(rng), u(rng));
    const Eigen::Vector3d h_B = BodyFromNeu(R, field_N);
    if (std::hypot(h_B(1), h_B(2)) < 1e-3) continue;
    const AxisRoll truth = AxisRollFromRotation(R);
    const double roll = RollFromLateralField(truth.el_rad, truth.az_rad, field_N, 3.0 * h_B(1), 3.0 * h_B(2));
    EXPECT_NEAR(WrapPi(roll - truth.roll_rad), 0.0, 1e-9);
  }
  EXPECT_THROW(RollFromLateralField(0.3, 0.2, UnitNFromElAz(0.3, 0.2), 0.0, 0.0), ComputationError);
}

TEST(LegacyMethod, OptionsCheck) {
  LegacyOptions o;
  EXPECT_NO_THROW(o.Check());
  o.txl_angle_step_deg = 0.0;
  EXPECT_THROW(o.Check(), InputError);
  o = LegacyOptions{};
  o.t_begin_s = 100.0;
  o.t_end_s = 90.0;
  EXPECT_THROW(o.Check(), InputError);
}

// Whole flight, seed 1: measured 1.86 deg RMS (p95 2.68) on the well-behaved segment (90.2-330 s),
// 1.89-2.04 deg on seeds 2-5 (docs/legacy.md). Bound: 3x the largest measured RMS, ~6 deg.
TEST(LegacyMethod, SimulatedA09WellBehavedSegmentWithinBound) {
  const SimulationResult sim =
      SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/a09_209_1.yaml", 1);
  const LegacySolution sol = SolveLegacy(sim.bundle, LegacyOptions{});
  ASSERT_FALSE(sol.attitude.rows.empty());
  EXPECT_NEAR(sol.attitude.rows.front().attitude.t_s, 51.0, 1e-9);
  EXPECT_NEAR(sol.attitude.rows.back().attitude.t_s, 376.0, 1e-6);
  EXPECT_TRUE(std::isnan(sol.attitude.rows.front().sigma_axis_rad));
  const Evaluation ev = EvaluateAttitude(sim.bundle, sol.attitude);
  ASSERT_EQ(ev.segments.size(), 4u);
  const ErrorStats& wb = ev.segments[2];
  EXPECT_NEAR(wb.t_begin_s, 90.2, 1e-6);
  EXPECT_LT(wb.axis_rms_deg, 6.0);
  EXPECT_LT(wb.axis_p95_deg, 9.0);
  EXPECT_LT(wb.lunar_pitch_rms_deg, 4.0);  // measured 1.10
  // The summary carries the report's stated accuracy and the chosen pair.
  const JsonValue* acc = sol.summary.Find("stated_accuracy_deg");
  ASSERT_NE(acc, nullptr);
  EXPECT_NE(sol.summary.Find("txl"), nullptr);
  EXPECT_NE(sol.txl_table.find("  * "), std::string::npos);
}

}  // namespace
}  // namespace spinaxis
