// Tests of estimator/gyro_fusion.h: on the simulated drifting MIDAS flight
// (configs/sim/gyro_flight_drift.yaml: 0.02, -0.015, 0.02 deg/s on roll, pitch, yaw from launch),
// the fused attitude's axis error against the truth is far below the gyro-only error, and the
// drift rates come back.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "estimator/gyro_fusion.h"
#include "estimator/gyro_pipeline.h"
#include "estimator/simulator.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

const std::string kExperiment = std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/gyro_flight_drift.yaml";

double AxisRmsDeg(const AttitudeSolution& s, const std::vector<AttitudeSample>& truth) {
  double s2 = 0.0;
  for (const SolutionAttitudeRow& r : s.rows) {
    const double c = AxisN(r.attitude.q_NED_B.toRotationMatrix()).dot(AxisN(InterpolateAttitude(truth, r.attitude.t_s)));
    const double e = RadToDeg(std::acos(std::clamp(c, -1.0, 1.0)));
    s2 += e * e;
  }
  return std::sqrt(s2 / static_cast<double>(s.rows.size()));
}

TEST(GyroFusion, FusedBeatsGyroOnlyOnADriftingPlatform) {
  const SimulationResult sim = SimulateFile(kExperiment);
  ASSERT_TRUE(sim.bundle.truth.has_value());
  GyroPipelineOptions po;
  po.refine = false;
  po.vehicle_study = false;
  const GyroPipelineResult gyro = RunGyroPipeline(sim.bundle, po);
  const GyroFusionResult fused = FuseGyroMagnetometer(sim.bundle, gyro, GyroFusionOptions{});
  EXPECT_TRUE(fused.converged) << fused.termination;
  const double gyro_rms = AxisRmsDeg(gyro.attitude, *sim.bundle.truth);
  const double fused_rms = AxisRmsDeg(fused.attitude, *sim.bundle.truth);
  // Measured (seed 1): gyro-only 3.77 deg, fused 0.16 deg.
  EXPECT_GT(gyro_rms, 3.0);
  EXPECT_LT(fused_rms, 0.3);
  EXPECT_LT(fused_rms, gyro_rms / 10.0);
  // Drift rates [deg/s] of the experiment.
  EXPECT_NEAR(RadToDeg(fused.drift[3]), 0.02, 0.002);
  EXPECT_NEAR(RadToDeg(fused.drift[4]), -0.015, 0.002);
  EXPECT_NEAR(RadToDeg(fused.drift[5]), 0.02, 0.002);
  // Magnetometer residuals at the simulated noise level (0.002 V, plus quantisation 10 bits).
  for (int c = 0; c < 3; ++c) EXPECT_LT(fused.magnetometer_rms_v(c), 0.005);
  EXPECT_EQ(fused.attitude.rows.size(), gyro.attitude.rows.size());
}

TEST(GyroFusion, BadOptions) {
  GyroFusionOptions o;
  o.knot_spacing_s = 0.0;
  EXPECT_THROW(o.Check(), InputError);
  o = GyroFusionOptions{};
  o.gyro_angle_sigma_deg = -1.0;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace spinaxis
