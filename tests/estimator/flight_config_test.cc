// FlightConfig loader: the real flight's config, strictness (every error names file, line, key),
// and the writer's exact round trip.
#include "estimator/flight_config.h"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "estimator/csv.h"

namespace spinaxis {
namespace {

const std::string kConfigPath = std::string(SPINAXIS_SOURCE_DIR) + "/configs/a09_209_1.yaml";
const std::string kName = "configs/a09_209_1.yaml";

std::string ConfigText() { return ReadTextFile(kConfigPath); }

// 1-based line of the first occurrence of `needle`.
int LineOf(const std::string& text, const std::string& needle) {
  const size_t pos = text.find(needle);
  EXPECT_NE(pos, std::string::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

// Parses `text`, expects an InputError whose message contains every needle.
void ExpectError(const std::string& text, const std::vector<std::string>& needles) {
  try {
    ParseFlightConfig(text, kName, "configs");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
  }
}

TEST(FlightConfig, RealFlightLoadsWithFigure29Readouts) {
  const FlightConfig c = LoadFlightConfig(kConfigPath);
  EXPECT_EQ(c.name, "A09.209-1");
  EXPECT_EQ(c.source_path, kConfigPath);
  EXPECT_EQ(c.yaml_text, ConfigText());
  EXPECT_NEAR(RadToDeg(c.site.lat_rad), 32.38, 1e-12);
  EXPECT_NEAR(RadToDeg(c.site.lon_rad), -106.48, 1e-12);
  const std::vector<double> t_expected = {338.02, 338.2, 338.575, 344.445, 344.625, 346.575, 347.05, 347.35};
  const std::vector<double> angle_expected_deg = {10, 5, 0, 5, 10, 10, 5, 0};
  ASSERT_EQ(c.lunar_sensor.reference_readouts.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_NEAR(c.lunar_sensor.reference_readouts[i].t_s, t_expected[i], 1e-6) << i;
    EXPECT_NEAR(RadToDeg(c.lunar_sensor.reference_readouts[i].angle_rad), angle_expected_deg[i], 1e-12);
  }
  EXPECT_NEAR(RadToDeg(c.lunar_sensor.reference_accuracy_rad), 4.0, 1e-12);
  EXPECT_NEAR(RadToDeg(c.lunar_sensor.angle_min_rad), -26.0, 1e-12);
  EXPECT_NEAR(RadToDeg(c.lunar_sensor.angle_max_rad), 70.0, 1e-12);
  // Figure 19: 25 rows, 0 mG -> 2.40 V.
  ASSERT_EQ(c.magnetometer.vendor_calibration.field_mG.size(), 25u);
  EXPECT_EQ(c.magnetometer.vendor_calibration.field_mG[12], 0.0);
  EXPECT_EQ(c.magnetometer.vendor_calibration.volts[12], 2.40);
  EXPECT_EQ(c.magnetometer.vendor_calibration.volts.front(), 0.02);
  EXPECT_EQ(c.magnetometer.vendor_calibration.volts.back(), 4.80);
  EXPECT_EQ(c.magnetometer.sample_rate_hz, 333.0);
  ASSERT_TRUE(c.magnetometer.motor_interference.has_value());
  EXPECT_EQ(c.magnetometer.motor_interference->amplitude_mG(2), 72.0);
  // Figure 1 mountings, radians inside: the Y magnetometer axis is at mu = 225 deg.
  const Eigen::Vector3d y_axis = c.instruments.magnetometer_y.AxisB();
  EXPECT_NEAR(y_axis(0), 0.0, 1e-12);
  EXPECT_NEAR(y_axis(1), -std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(y_axis(2), -std::sqrt(0.5), 1e-12);
  ASSERT_EQ(c.instruments.photometers.size(), 2u);
  EXPECT_EQ(c.instruments.photometers[0].name, "p2750");
  EXPECT_NEAR(RadToDeg(c.instruments.photometers[1].mounting.lambda_rad), 80.0, 1e-12);
  ASSERT_TRUE(c.instruments.motor.has_value());
  EXPECT_TRUE(c.instruments.probes.empty());
  EXPECT_EQ(c.trajectory.source, TrajectoryConfig::Source::kBallistic);
  EXPECT_NEAR(RadToDeg(c.trajectory.ballistic.launch_elevation_rad), 84.0, 1e-12);
  EXPECT_EQ(c.segments.boundaries_s, (std::vector<double>{62.8, 90.2, 330.0}));
  ASSERT_EQ(c.segments.bias_windows.size(), 3u);
  EXPECT_EQ(c.segments.bias_windows[2].end_s, 425.0);
  ASSERT_TRUE(c.photometers.has_value());
  EXPECT_EQ(c.ResolvePath(c.photometers->file), std::string(SPINAXIS_SOURCE_DIR) + "/configs/photometer.csv");
  EXPECT_NO_THROW(c.Check());
}

TEST(FlightConfig, RealFlightTrajectoryCoversTheWindow) {
  // The ballistic parameters must be consistent with the model (models/trajectory.h) and span
  // the analysis window; 40 km is crossed near 51 s and 376 s (section 2.5.1).
  const FlightConfig c = LoadFlightConfig(kConfigPath);
  const BallisticTrajectory trajectory(c.site, c.trajectory.ballistic);
  EXPECT_GE(trajectory.EndTime(), c.segments.window.end_s);
  const auto height_m = [&](double t) { return trajectory.At(t).position.alt_m - c.site.alt_m; };
  EXPECT_LT(height_m(50.0), 40000.0);
  EXPECT_GT(height_m(54.0), 40000.0);
  EXPECT_GT(height_m(376.0), 40000.0);
  EXPECT_LT(height_m(381.0), 40000.0);
}

TEST(FlightConfig, UnknownKeyNamesLineKeyAndSuggestion) {
  const std::string text = Replace(ConfigText(), "  sample_rate_hz: 333", "  sample_rat_hz: 333");
  const int line = LineOf(text, "sample_rat_hz");
  ExpectError(text, {kName + ":" + std::to_string(line) + ": magnetometer.sample_rat_hz: unknown key",
                     "did you mean 'sample_rate_hz'?"});
  const std::string top = ConfigText() + "simulation: {noise_mG: 1}\n";
  ExpectError(top, {kName + ":" + std::to_string(LineOf(top, "simulation:")) + ": simulation: unknown key"});
}

TEST(FlightConfig, MissingRequiredKey) {
  const std::string text = Replace(ConfigText(), "  resolution_deg: 2 ", "  # resolution removed ");
  ExpectError(text, {kName + ":" + std::to_string(LineOf(text, "lunar_sensor:               # Bayshore")) +
                         ": lunar_sensor.resolution_deg: missing required key"});
}

TEST(FlightConfig, WrongTypeNamesTheValue) {
  const std::string text = Replace(ConfigText(), "sample_rate_hz: 333", "sample_rate_hz: fast");
  ExpectError(text, {kName + ":" + std::to_string(LineOf(text, "sample_rate_hz: fast")) +
                         ": magnetometer.sample_rate_hz: expected a number > 0, got 'fast'"});
  const std::string quoted = Replace(ConfigText(), "sample_rate_hz: 333", "sample_rate_hz: \"333\"");
  ExpectError(quoted, {"magnetometer.sample_rate_hz: expected a number > 0, got the string '333'"});
  const std::string negative = Replace(ConfigText(), "sample_rate_hz: 333", "sample_rate_hz: -3");
  ExpectError(negative, {"magnetometer.sample_rate_hz: expected a number > 0, got -3"});
  const std::string trailing = Replace(ConfigText(), "altitude_m: 1200.0", "altitude_m: 1200m");
  ExpectError(trailing, {":" + std::to_string(LineOf(trailing, "1200m")) + ": site.altitude_m:", "got '1200m'"});
  const std::string inf = Replace(ConfigText(), "dut1_s: 0.0", "dut1_s: .inf");
  ExpectError(inf, {"dut1_s: expected a number in [-0.9, 0.9], got '.inf'"});
  const std::string seq = Replace(ConfigText(), "angle_range_deg: [-26, 70]", "angle_range_deg: -26");
  ExpectError(seq, {"lunar_sensor.angle_range_deg: expected a sequence", "got '-26'"});
}

TEST(FlightConfig, LatitudeAbove90) {
  const std::string text = Replace(ConfigText(), "latitude_deg: 32.38", "latitude_deg: 92.38");
  ExpectError(text, {kName + ":" + std::to_string(LineOf(text, "92.38")) +
                         ": site.latitude_deg: expected a number in [-90, 90], got 92.38"});
}

TEST(FlightConfig, BadEpoch) {
  const std::string text = Replace(ConfigText(), "\"1973-04-16T11:04:40Z\"", "\"1973-04-31T11:04:40Z\"");
  ExpectError(text, {kName + ":" + std::to_string(LineOf(text, "1973-04-31")) + ": launch_epoch_utc:",
                     "ISO 8601", "1973-04-31"});
  const std::string garbage = Replace(ConfigText(), "\"1973-04-16T11:04:40Z\"", "yesterday");
  ExpectError(garbage, {"launch_epoch_utc:", "yesterday"});
}

TEST(FlightConfig, BadValuesInsideStructures) {
  // Vendor table not monotonic: names the item.
  const std::string table = Replace(ConfigText(), "2.60, 2.80", "2.60, 2.50");
  ExpectError(table, {kName + ":" + std::to_string(LineOf(table, "2.60, 2.50")) +
                          ": magnetometer.vendor_calibration.volts[14]: voltages must increase"});
  // A readout with both or neither time keys.
  const std::string readout =
      Replace(ConfigText(), "{gmt: \"11 hrs. 10 min. 24.445 sec.\", angle_deg: 5}", "{angle_deg: 5}");
  ExpectError(readout, {kName + ":" + std::to_string(LineOf(readout, "{angle_deg: 5}")) +
                            ": lunar_sensor.reference_readouts[3]: give exactly one of 'gmt'"});
  const std::string gmt = Replace(ConfigText(), "11 hrs. 10 min. 27.05 sec.", "11 hours 10");
  ExpectError(gmt, {"lunar_sensor.reference_readouts[6].gmt:", "11 hours 10"});
  const std::string boundary = Replace(ConfigText(), "[62.8, 90.2, 330.0]", "[62.8, 30.2, 330.0]");
  ExpectError(boundary, {"segments.boundaries_s[1]: expected a number in (51, 376), got 30.2"});
  const std::string duplicate = ConfigText() + "name: again\n";
  ExpectError(duplicate, {kName + ":" + std::to_string(LineOf(duplicate, "name: again")) + ": name: duplicate key"});
  const std::string source = Replace(ConfigText(), "source: ballistic", "source: balistic");
  ExpectError(source, {"trajectory.source: expected 'ballistic' or 'file', got 'balistic'"});
  const std::string syntax = Replace(ConfigText(), "  resolution_deg: 2 ", "  resolution_deg: [2 ");
  ExpectError(syntax, {kName + ":", "YAML syntax error"});
}

TEST(FlightConfig, CollectingModeReportsEverySection) {
  std::string text = Replace(ConfigText(), "latitude_deg: 32.38", "latitude_deg: 95");
  text = Replace(text, "sample_rate_hz: 333", "sample_rate_hz: fast");
  text = Replace(text, "  window_s: [51, 376]                #", "  window_s: [376, 51]                #");
  std::vector<InputIssue> errors;
  ParseFlightConfig(text, kName, "configs", &errors);
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_EQ(errors[0].field, "site.latitude_deg");
  EXPECT_EQ(errors[1].field, "magnetometer.sample_rate_hz");
  EXPECT_EQ(errors[2].field, "segments.window_s");
  EXPECT_EQ(errors[1].line, LineOf(text, "sample_rate_hz: fast"));
}

TEST(FlightConfig, WriterRoundTripsExactly) {
  const FlightConfig a = LoadFlightConfig(kConfigPath);
  const std::string yaml = FlightConfigToYaml(a);
  const FlightConfig b = ParseFlightConfig(yaml, "written.yaml", "");
  EXPECT_EQ(b.name, a.name);
  EXPECT_EQ(b.description, a.description);
  EXPECT_EQ(b.launch_epoch.jd1, a.launch_epoch.jd1);
  EXPECT_EQ(b.launch_epoch.jd2, a.launch_epoch.jd2);
  EXPECT_EQ(b.site.lat_rad, a.site.lat_rad);
  EXPECT_EQ(b.site.lon_rad, a.site.lon_rad);
  EXPECT_EQ(b.site.alt_m, a.site.alt_m);
  EXPECT_EQ(b.trajectory.ballistic.launch_elevation_rad, a.trajectory.ballistic.launch_elevation_rad);
  EXPECT_EQ(b.trajectory.ballistic.apogee_m, a.trajectory.ballistic.apogee_m);
  EXPECT_EQ(b.instruments.magnetometer_z.mu_rad, a.instruments.magnetometer_z.mu_rad);
  EXPECT_EQ(b.instruments.photometers[1].mounting.lambda_rad, a.instruments.photometers[1].mounting.lambda_rad);
  EXPECT_EQ(b.instruments.motor->lambda_rad, a.instruments.motor->lambda_rad);
  EXPECT_EQ(b.magnetometer.vendor_calibration.volts, a.magnetometer.vendor_calibration.volts);
  EXPECT_EQ(b.magnetometer.vendor_calibration.field_mG, a.magnetometer.vendor_calibration.field_mG);
  EXPECT_EQ(b.magnetometer.motor_interference->amplitude_mG, a.magnetometer.motor_interference->amplitude_mG);
  ASSERT_EQ(b.lunar_sensor.reference_readouts.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(b.lunar_sensor.reference_readouts[i].t_s, a.lunar_sensor.reference_readouts[i].t_s);
    EXPECT_EQ(b.lunar_sensor.reference_readouts[i].gmt, a.lunar_sensor.reference_readouts[i].gmt);
  }
  EXPECT_EQ(b.lunar_sensor.angle_min_rad, a.lunar_sensor.angle_min_rad);
  EXPECT_EQ(b.photometers->window->end_s, a.photometers->window->end_s);
  EXPECT_EQ(b.segments.boundaries_s, a.segments.boundaries_s);
  EXPECT_EQ(b.segments.bias_windows[1].start_s, a.segments.bias_windows[1].start_s);
  // An arbitrary angle round-trips its radians to within an ulp (not every double is deg * pi/180).
  FlightConfig c = a;
  c.instruments.lunar_sensor.mu_rad = 0.1234567890123456789;
  c.lunar_sensor.reference_readouts[0].gmt.clear();  // written as t_s
  c.lunar_sensor.reference_readouts[0].t_s = 338.0199999999;
  const FlightConfig d = ParseFlightConfig(FlightConfigToYaml(c), "written.yaml", "");
  EXPECT_NEAR(d.instruments.lunar_sensor.mu_rad, c.instruments.lunar_sensor.mu_rad, 2e-17);
  EXPECT_EQ(d.lunar_sensor.reference_readouts[0].t_s, 338.0199999999);
}

TEST(FlightConfig, CheckRejectsBadStructValues) {
  FlightConfig c = LoadFlightConfig(kConfigPath);
  c.site.lat_rad = DegToRad(91.0);
  try {
    c.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("site.latitude_deg"), std::string::npos) << e.what();
  }
  c = LoadFlightConfig(kConfigPath);
  c.magnetometer.sample_rate_hz = 0.0;
  EXPECT_THROW(c.Check(), InputError);
  EXPECT_THROW(FlightConfigToYaml(c), InputError);
}

TEST(FlightConfig, MissingFileIsAnErrorNamingThePath) {
  try {
    LoadFlightConfig("/nonexistent/flight.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/flight.yaml"), std::string::npos);
  }
}

}  // namespace
}  // namespace spinaxis
