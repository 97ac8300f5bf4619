// `spinaxis check` analysis: all errors of bad bundles, and the summary of a good one (counts,
// rate, gaps, saturation), as text and JSON.
#include "estimator/bundle_check.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace spinaxis {
namespace {

const std::string kBundles = std::string(SPINAXIS_TEST_DATA_DIR) + "/bundles";

bool HasIssue(const std::vector<InputIssue>& issues, const std::string& needle) {
  return std::any_of(issues.begin(), issues.end(),
                     [&](const InputIssue& i) { return i.Format().find(needle) != std::string::npos; });
}

std::string All(const std::vector<InputIssue>& issues) {
  std::string out;
  for (const auto& i : issues) out += i.Format() + "\n";
  return out;
}

TEST(BundleCheck, TimingStatisticsOfASeriesWithGaps) {
  // 10 ms sampling with one 30 ms and one 20 ms hole.
  const SeriesTiming t = ComputeTiming({0.00, 0.01, 0.02, 0.05, 0.06, 0.08, 0.09});
  EXPECT_EQ(t.count, 7u);
  EXPECT_NEAR(t.median_dt_s, 0.01, 1e-12);
  EXPECT_NEAR(t.rate_hz, 100.0, 1e-6);
  EXPECT_EQ(t.gap_count, 2u);
  EXPECT_NEAR(t.largest_gap_s, 0.03, 1e-12);
  EXPECT_NEAR(t.largest_gap_start_s, 0.02, 1e-12);
  EXPECT_NEAR(t.max_dt_s, 0.03, 1e-12);
  EXPECT_NEAR(t.min_dt_s, 0.01, 1e-12);
  EXPECT_NEAR(t.dt_robust_sigma_s, 0.0, 1e-12);
  EXPECT_EQ(ComputeTiming({5.0}).rate_hz, 0.0);
}

TEST(BundleCheck, GoodBundleSummary) {
  const BundleReport r = CheckBundle(kBundles + "/good");
  ASSERT_TRUE(r.valid()) << All(r.errors);
  EXPECT_TRUE(r.warnings.empty()) << All(r.warnings);
  ASSERT_TRUE(r.summary.has_value());
  const BundleSummary& s = *r.summary;
  EXPECT_EQ(s.flight_name, "TEST.001");
  // 60 slots at 3 ms with slots 30-32 and 45 missing.
  EXPECT_EQ(s.magnetometer.count, 56u);
  EXPECT_EQ(s.magnetometer.t_first_s, 100.0);
  EXPECT_EQ(s.magnetometer.t_last_s, 100.177);
  EXPECT_NEAR(s.magnetometer.median_dt_s, 0.003, 1e-9);
  EXPECT_NEAR(s.magnetometer.rate_hz, 1000.0 / 3.0, 1e-4);
  EXPECT_EQ(s.magnetometer.gap_count, 2u);
  EXPECT_NEAR(s.magnetometer.largest_gap_s, 0.012, 1e-9);
  EXPECT_NEAR(s.magnetometer.largest_gap_start_s, 100.087, 1e-9);
  EXPECT_EQ(s.configured_rate_hz, 333.0);
  // Saturation: x has 5.0 and 0.0 (telemetry edges, also beyond the vendor table 0.02..4.80),
  // y has 4.85 and z 0.01 (inside the telemetry range, beyond the vendor table).
  ASSERT_EQ(s.channels.size(), 3u);
  EXPECT_EQ(s.channels[0].name, "x_v");
  EXPECT_EQ(s.channels[0].at_telemetry_edge, 2u);
  EXPECT_EQ(s.channels[0].outside_vendor_table, 2u);
  EXPECT_EQ(s.channels[0].flagged, 2u);
  EXPECT_EQ(s.channels[0].max_v, 5.0);
  EXPECT_EQ(s.channels[0].min_v, 0.0);
  EXPECT_EQ(s.channels[1].at_telemetry_edge, 0u);
  EXPECT_EQ(s.channels[1].outside_vendor_table, 1u);
  EXPECT_EQ(s.channels[1].max_v, 4.85);
  EXPECT_EQ(s.channels[2].outside_vendor_table, 1u);
  EXPECT_EQ(s.channels[2].flagged, 1u);
  EXPECT_EQ(s.vendor_min_v, 0.02);
  EXPECT_EQ(s.vendor_max_v, 4.80);
  EXPECT_EQ(s.lunar_readouts, 5u);
  EXPECT_EQ(s.lunar_readouts_with_angle, 2u);
  ASSERT_TRUE(s.lunar_angles.has_value());
  EXPECT_EQ(*s.lunar_angles, 2u);
  ASSERT_TRUE(s.photometer.has_value());
  EXPECT_EQ(s.photometer->channels, (std::vector<std::string>{"p2750", "p2600"}));
  EXPECT_EQ(s.photometer->timing.count, 18u);
  EXPECT_NEAR(s.photometer->timing.rate_hz, 100.0, 1e-6);
  EXPECT_EQ(s.trajectory_source, "ballistic");
  EXPECT_FALSE(s.truth_samples.has_value());

  const std::string text = FormatBundleReportText(r);
  EXPECT_NE(text.find("status: valid"), std::string::npos) << text;
  EXPECT_NE(text.find("56 samples"), std::string::npos) << text;
  EXPECT_NE(text.find("2 gaps (dt > 1.5 x median), largest 0.012 s after t = 100.087 s"), std::string::npos) << text;
  EXPECT_NE(text.find("x_v: 0 .. 5 V; 2 at the telemetry edges"), std::string::npos) << text;
  EXPECT_NE(text.find("5 readouts, 2 with angles"), std::string::npos) << text;
  const std::string json = BundleReportJson(r).Dump(-1);
  EXPECT_NE(json.find("\"valid\":true"), std::string::npos) << json;
  EXPECT_NE(json.find("\"gap_count\":2"), std::string::npos) << json;
  EXPECT_NE(json.find("\"readouts\":5,\"with_angle\":2"), std::string::npos) << json;
}

TEST(BundleCheck, BadValuesReportsEveryError) {
  const BundleReport r = CheckBundle(kBundles + "/bad_values");
  EXPECT_FALSE(r.valid());
  EXPECT_FALSE(r.summary.has_value());
  ASSERT_EQ(r.errors.size(), 8u) << All(r.errors);
  const std::string m = "bad_values/magnetometer.csv:";
  EXPECT_TRUE(HasIssue(r.errors, m + "3: column 2 (x_v): 'abc' is not a number")) << All(r.errors);
  EXPECT_TRUE(HasIssue(r.errors, m + "4: column 3 (y_v): 'nan' is not a finite number"));
  EXPECT_TRUE(HasIssue(r.errors, m + "6: column 1 (t): time 100.008 s is not after 100.009 s"));
  EXPECT_TRUE(HasIssue(r.errors, m + "7: column 4 (z_v): 5.5 V is outside the telemetry range [0, 5] V"));
  EXPECT_TRUE(HasIssue(r.errors, m + "8: row has 3 fields, the header has 5"));
  EXPECT_TRUE(HasIssue(r.errors, "bad_values/lunar_sensor.csv:3: column 2 (angle_deg): 80 deg is outside"));
  EXPECT_TRUE(HasIssue(r.errors, "bad_values/lunar_sensor.csv:4: column 1 (t): empty field"));
  EXPECT_TRUE(HasIssue(r.errors, "bad_values/lunar_angles.csv:2: column 3 (sigma_deg): 0 deg is outside"));
  EXPECT_TRUE(HasIssue(r.warnings, m + "1: column 5 (temp_c): unknown column")) << All(r.warnings);
  EXPECT_TRUE(HasIssue(r.warnings, "bad_values/photometer.csv: listed in flight.yaml")) << All(r.warnings);
  const std::string text = FormatBundleReportText(r);
  EXPECT_NE(text.find("status: INVALID (8 errors)"), std::string::npos) << text;
  const std::string json = BundleReportJson(r).Dump(-1);
  EXPECT_NE(json.find("\"valid\":false"), std::string::npos);
  EXPECT_NE(json.find("\"line\":7,\"column\":4,\"field\":\"z_v\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"summary\":null"), std::string::npos);
}

TEST(BundleCheck, ConfigErrorsFromEverySectionAndMissingFiles) {
  const BundleReport c = CheckBundle(kBundles + "/bad_config");
  ASSERT_EQ(c.errors.size(), 2u) << All(c.errors);
  EXPECT_TRUE(HasIssue(c.errors, "bad_config/flight.yaml:5: site.latitude_deg: expected a number in [-90, 90], got 95"));
  EXPECT_TRUE(HasIssue(c.errors, "bad_config/flight.yaml:21: magnetometer.sample_rat_hz: unknown key (did you mean"));
  const BundleReport m = CheckBundle(kBundles + "/missing_files");
  ASSERT_EQ(m.errors.size(), 2u) << All(m.errors);
  EXPECT_TRUE(HasIssue(m.errors, "missing_files/magnetometer.csv: missing required file"));
  EXPECT_TRUE(HasIssue(m.errors, "missing_files/lunar_sensor.csv: missing required file"));
  const BundleReport none = CheckBundle(kBundles + "/no_such_bundle");
  ASSERT_EQ(none.errors.size(), 1u);
  EXPECT_TRUE(HasIssue(none.errors, "no_such_bundle: not a folder"));
}

}  // namespace
}  // namespace spinaxis
