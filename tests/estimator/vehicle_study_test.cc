// Tests of estimator/vehicle_study.h (report section 1.4) on a simulated gyro flight: the measured
// and predicted extrema agree when the prediction uses the truth attitude, and a known time shift of
// the attitude history comes back as that offset (and as "predicted lags") on every channel.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "estimator/simulator.h"
#include "estimator/vehicle_study.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

const std::string kExperiment = std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/gyro_flight_drift.yaml";

const VehicleStudyChannel& Find(const VehicleStudy& s, const std::string& ch, ExtremumKind kind) {
  for (const VehicleStudyChannel& c : s.channels)
    if (c.channel == ch && c.kind == kind) return c;
  throw InputError("channel not found");
}

TEST(VehicleStudy, TruthAgreesAndAShiftIsMeasured) {
  const SimulationResult sim = SimulateFile(kExperiment);
  ASSERT_TRUE(sim.bundle.truth.has_value());
  const std::vector<AttitudeSample>& truth = *sim.bundle.truth;
  const VehicleStudy base = RunVehicleStudy(sim.bundle, truth, 121.0, 179.0, VehicleStudyOptions{});
  ASSERT_EQ(base.channels.size(), 6u);
  EXPECT_GT(base.samples_used, 5000u);
  // Lateral channels: 2 Hz spin, about 116 maxima in 58 s; most are paired (measured 88).
  const VehicleStudyChannel& y_max = Find(base, "y", ExtremumKind::kMaximum);
  EXPECT_GT(y_max.rows.size(), 60u);
  EXPECT_LT(std::abs(y_max.mean_offset_s), 0.003);  // 3 ms = 2 deg of spin
  const VehicleStudyChannel& x_max = Find(base, "x", ExtremumKind::kMaximum);
  EXPECT_GE(x_max.rows.size(), 2u);                  // 14 s precession: 4 maxima in 58 s
  EXPECT_LT(std::abs(x_max.mean_offset_s), 0.1);

  // The attitude history delayed by 40 ms: predicted extrema come 40 ms later.
  std::vector<AttitudeSample> late = truth;
  for (AttitudeSample& a : late) a.t_s += 0.04;
  const VehicleStudy shifted = RunVehicleStudy(sim.bundle, late, 121.0, 179.0, VehicleStudyOptions{});
  for (const char* ch : {"y", "z"}) {
    for (ExtremumKind k : {ExtremumKind::kMaximum, ExtremumKind::kMinimum}) {
      const VehicleStudyChannel& b = Find(base, ch, k);
      const VehicleStudyChannel& s = Find(shifted, ch, k);
      EXPECT_NEAR(s.mean_offset_s - b.mean_offset_s, 0.04, 0.003) << ch;
      EXPECT_EQ(s.predicted_lags, s.rows.size()) << ch;
      // chi = 0.04 / 0.5 s x 360 = 29 deg (plus the base offset).
      EXPECT_NEAR(s.mean_phase_deg - b.mean_phase_deg, 28.8, 2.5) << ch;
    }
  }
}

TEST(VehicleStudy, BadInputs) {
  const SimulationResult sim = SimulateFile(kExperiment);
  VehicleStudyOptions o;
  o.decimation = 0;
  EXPECT_THROW(RunVehicleStudy(sim.bundle, *sim.bundle.truth, 121.0, 179.0, o), InputError);
  EXPECT_THROW(RunVehicleStudy(sim.bundle, {}, 121.0, 179.0, VehicleStudyOptions{}), InputError);
  EXPECT_THROW(RunVehicleStudy(sim.bundle, *sim.bundle.truth, 150.0, 150.1, VehicleStudyOptions{}), InputError);
}

}  // namespace
}  // namespace spinaxis
