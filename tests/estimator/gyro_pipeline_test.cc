// Tests of estimator/gyro_pipeline.h on simulated MIDAS flights (configs/sim/gyro_flight_drift.yaml,
// drift and faults removed where the test needs an exact truth): the attitude against the
// simulator's truth, the sigma columns against the analytic sqrt(1 + cos^2 yaw) sigma, the
// refinement fits against the simulated precession, the conversion report, the solution folder,
// and the errors a user can hit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "estimator/bundle.h"
#include "estimator/gyro_pipeline.h"
#include "estimator/simulation_config.h"
#include "estimator/simulator.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;
const std::string kSimDir = std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim";

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The drift experiment with its gyro errors replaced: `drift` e.g. "[0, 0, 0]", noise [deg].
SimulationResult SimulateVariant(const std::string& drift, const std::string& noise, bool faults) {
  std::string text = ReadAll(kSimDir + "/gyro_flight_drift.yaml");
  auto replace_line = [&](const std::string& key, const std::string& value) {
    const size_t a = text.find(key);
    EXPECT_NE(a, std::string::npos) << key;
    const size_t b = text.find('\n', a);
    text = text.substr(0, a) + key + " " + value + text.substr(b);
  };
  replace_line("drift_deg_s:", drift);
  replace_line("angle_noise_sigma_deg:", noise);
  if (!faults) {
    const size_t a = text.find("  faults:");
    const size_t b = text.find("\ntruth:");
    text = text.substr(0, a) + text.substr(b + 1);
  }
  const SimulationConfig c = ParseSimulationConfig(text, "gyro_variant.yaml", kSimDir);
  return Simulate(c, LoadFlightConfig(c.FlightPath()));
}

double AxisErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return RadToDeg(std::acos(std::clamp(AxisN(a).dot(AxisN(b)), -1.0, 1.0)));
}

TEST(GyroPipeline, NoDriftAttitudeMatchesTruth) {
  const SimulationResult sim = SimulateVariant("[0, 0, 0]", "0.0", false);
  ASSERT_TRUE(sim.bundle.truth.has_value());
  GyroPipelineOptions o;
  o.refine = false;
  o.vehicle_study = false;
  const GyroPipelineResult r = RunGyroPipeline(sim.bundle, o);
  EXPECT_EQ(r.platform, GyroPlatform::kMidas);
  ASSERT_GT(r.attitude.rows.size(), 2000u);  // 60 s at 50 Hz
  double worst = 0.0, s2 = 0.0;
  for (const SolutionAttitudeRow& row : r.attitude.rows) {
    const double e = AxisErrorDeg(row.attitude.q_NED_B.toRotationMatrix(),
                                  InterpolateAttitude(*sim.bundle.truth, row.attitude.t_s));
    worst = std::max(worst, e);
    s2 += e * e;
  }
  // MIDAS quantisation: +-0.176 deg per angle (1 count = 0.35 deg), so the axis is within
  // sqrt(2) * 0.176 = 0.25 deg of the truth, RMS about 0.35 / sqrt(12) * sqrt(2) = 0.14 deg.
  EXPECT_LT(worst, 0.26);
  EXPECT_LT(std::sqrt(s2 / r.attitude.rows.size()), 0.16);
  // Every roll turn is a MIDAS wrap: 2 Hz spin over 60 s = 120 turns (+-1).
  EXPECT_NEAR(static_cast<double>(r.channels[0].swaps), 120.0, 1.0);
  EXPECT_EQ(r.channels[0].spikes, 0u);
  EXPECT_TRUE(std::isnan(r.attitude.rows[0].sigma_axis_rad));
}

TEST(GyroPipeline, SigmaFromAngleNoise) {
  const SimulationResult sim = SimulateVariant("[0, 0, 0]", "0.0", false);
  GyroPipelineOptions o;
  o.refine = false;
  o.vehicle_study = false;
  o.angle_noise_sigma_deg = 0.1;
  const GyroPipelineResult r = RunGyroPipeline(sim.bundle, o);
  for (size_t i = 0; i < r.attitude.rows.size(); i += 500) {
    const double yaw = DegToRad(r.attitude.extra_values[2][i]);
    // |d e_r / d pitch| = cos(yaw), |d e_r / d yaw| = 1, orthogonal.
    const double expected = DegToRad(0.1) * std::sqrt(1.0 + std::cos(yaw) * std::cos(yaw));
    EXPECT_NEAR(r.attitude.rows[i].sigma_axis_rad, expected, 1e-4 * expected);
  }
}

TEST(GyroPipeline, FitsFindThePrecessionAndFolderIsWritten) {
  const SimulationResult sim = SimulateFile(kSimDir + "/gyro_flight_drift.yaml");
  GyroPipelineOptions o;
  const GyroPipelineResult r = RunGyroPipeline(sim.bundle, o);
  ASSERT_EQ(r.fits.size(), 2u);
  for (const GyroChannelFits& f : r.fits) {
    // Pitch and yaw of a coning rocket oscillate at the inertial precession rate: the simulated
    // 14 s period (attitude.initial.precession_period_s) near apogee.
    EXPECT_NEAR(2 * kPi / f.fourier.omega_rad_s, 14.0, 0.5) << f.name;
    EXPECT_TRUE(f.fourier.omega_from_spectrum);
    ASSERT_EQ(f.polynomials.size(), 1u);  // the window holds no segment boundary
    EXPECT_LE(f.polynomials[0].bic_degree, f.polynomials[0].min_rms_degree);
    EXPECT_FALSE(f.decision.prefer_linear) << f.decision.reason;
  }
  ASSERT_TRUE(r.vehicle_study.has_value()) << r.vehicle_study_note;
  const fs::path out = fs::temp_directory_path() / "spinaxis_gyro_pipeline_test";
  fs::remove_all(out);
  WriteGyroSolution(sim.bundle, r, o, 1, out.string());
  const AttitudeSolution back = ReadAttitudeCsv((out / "attitude.csv").string());
  EXPECT_EQ(back.rows.size(), r.attitude.rows.size());
  EXPECT_TRUE(fs::exists(out / "angles.csv"));
  EXPECT_TRUE(fs::exists(out / "vehicle_study.csv"));
  const std::string summary = ReadAll((out / "summary.json").string());
  EXPECT_NE(summary.find("\"platform\": \"midas\""), std::string::npos);
  EXPECT_NE(summary.find("\"min_rms_degree\""), std::string::npos);
  EXPECT_NE(summary.find("\"vehicle_study\""), std::string::npos);
  fs::remove_all(out);
}

TEST(GyroPipeline, ErrorsAUserCanAct) {
  SimulationResult sim = SimulateFile(kSimDir + "/gyro_flight_drift.yaml");
  GyroPipelineOptions o;
  o.t_begin_s = 400.0;
  o.t_end_s = 410.0;
  EXPECT_THROW(RunGyroPipeline(sim.bundle, o), InputError);
  o = GyroPipelineOptions{};
  o.max_poly_degree = 21;
  EXPECT_THROW(RunGyroPipeline(sim.bundle, o), InputError);
  o = GyroPipelineOptions{};
  sim.bundle.gyro.reset();
  try {
    RunGyroPipeline(sim.bundle, o);
    ADD_FAILURE() << "no error without gyro.csv";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gyro.csv"), std::string::npos) << e.what();
  }
  sim.bundle.config.gyro.reset();
  EXPECT_THROW(RunGyroPipeline(sim.bundle, o), InputError);
}

}  // namespace
}  // namespace spinaxis
