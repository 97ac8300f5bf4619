// Flight bundles and solution files: reading the fixtures, round trips of every writer/reader,
// and the quaternion convention checks (q_NED_B, scalar first).
#include "estimator/bundle.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

const std::string kBundles = std::string(SPINAXIS_TEST_DATA_DIR) + "/bundles";
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A fresh temporary folder, removed at the end of the test.
class TempDir {
 public:
  explicit TempDir(const std::string& name) : path_(fs::temp_directory_path() / ("spinaxis_" + name)) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string operator/(const std::string& file) const { return (path_ / file).string(); }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

Eigen::Matrix3d SomeRotation(double t) {
  return RotationNedFromAxisRoll(DegToRad(80.0 - t), DegToRad(20.0 + 3 * t), DegToRad(37.0 * t));
}

TEST(Bundle, LoadsTheGoodFixture) {
  const FlightBundle b = LoadBundle(kBundles + "/good");
  EXPECT_EQ(b.config.name, "TEST.001");
  ASSERT_EQ(b.magnetometer.size(), 56u);
  EXPECT_EQ(b.magnetometer.t_s.front(), 100.0);
  EXPECT_EQ(b.magnetometer.x_v[10], 5.0);
  EXPECT_EQ(b.magnetometer.y_v[0], 3.9);
  ASSERT_EQ(b.lunar_sensor.size(), 5u);
  EXPECT_EQ(b.lunar_sensor.CountWithAngle(), 2u);
  EXPECT_TRUE(std::isnan(b.lunar_sensor.angle_rad[0]));
  EXPECT_NEAR(b.lunar_sensor.angle_rad[1], DegToRad(10.0), 1e-15);
  ASSERT_TRUE(b.lunar_angles.has_value());
  EXPECT_NEAR(b.lunar_angles->sigma_rad[0], DegToRad(2.3), 1e-15);
  ASSERT_TRUE(b.photometer.has_value());
  EXPECT_EQ(b.photometer->names, (std::vector<std::string>{"p2750", "p2600"}));
  ASSERT_NE(b.photometer->Find("p2600"), nullptr);
  EXPECT_EQ((*b.photometer->Find("p2600"))[3], 0.2);
  EXPECT_FALSE(b.trajectory.has_value());
  EXPECT_FALSE(b.truth.has_value());
}

TEST(Bundle, LoadThrowsTheFirstErrorWithFileLineColumn) {
  const std::string msg = ErrorOf([] { LoadBundle(kBundles + "/bad_values"); });
  EXPECT_NE(msg.find("bad_values/magnetometer.csv:3: column 2 (x_v): 'abc' is not a number"), std::string::npos)
      << msg;
  const std::string missing = ErrorOf([] { LoadBundle(kBundles + "/missing_files"); });
  EXPECT_NE(missing.find("missing_files/magnetometer.csv: cannot open file"), std::string::npos) << missing;
  const std::string config = ErrorOf([] { LoadBundle(kBundles + "/bad_config"); });
  EXPECT_NE(config.find("bad_config/flight.yaml:5: site.latitude_deg: expected a number in [-90, 90], got 95"),
            std::string::npos)
      << config;
  const std::string none = ErrorOf([] { LoadBundle(kBundles + "/no_such_bundle"); });
  EXPECT_NE(none.find("no_such_bundle/flight.yaml"), std::string::npos) << none;
}

TEST(Bundle, WriteThenLoadRoundTripsEverySeries) {
  FlightBundle a = LoadBundle(kBundles + "/good");
  a.config.trajectory.source = TrajectoryConfig::Source::kFile;
  a.config.trajectory.file = "trajectory.csv";
  a.config.gyro = GyroConfig{};
  a.trajectory = std::vector<TrajectorySample>{{0.0, 32.38, -106.48, 1200.0, 0.0, 0.0, 0.0},
                                               {1.0 / 3.0, 32.3800001, -106.48, 1250.5, 1.5, -2.25, 150.125}};
  a.gyro = NamedSeries{{0.0, 0.5}, {"roll_v", "pitch_v"}, {{0.1, 4.9}, {2.5, 2.5}}};
  a.truth = std::vector<AttitudeSample>{AttitudeSampleFromRotation(100.0, SomeRotation(0.0)),
                                        AttitudeSampleFromRotation(100.1, SomeRotation(1.0))};
  const TempDir dir("bundle_roundtrip");
  WriteBundle(a, dir.str());
  for (const char* f : {"flight.yaml", "magnetometer.csv", "lunar_sensor.csv", "lunar_angles.csv",
                        "photometer.csv", "trajectory.csv", "gyro.csv", "truth.csv"}) {
    EXPECT_TRUE(fs::exists(dir / f)) << f;
    EXPECT_FALSE(fs::exists(dir / (std::string(f) + ".tmp"))) << f;
  }
  const FlightBundle b = LoadBundle(dir.str());
  {  // the parts left out are absent although their files exist
    BundleParts parts;
    parts.photometer = false;
    parts.truth = false;
    const FlightBundle c = LoadBundle(dir.str(), parts);
    EXPECT_FALSE(c.photometer.has_value());
    EXPECT_FALSE(c.truth.has_value());
    EXPECT_TRUE(c.gyro.has_value());
    EXPECT_EQ(c.magnetometer.x_v, a.magnetometer.x_v);
  }
  EXPECT_EQ(b.config.name, a.config.name);
  EXPECT_EQ(b.magnetometer.t_s, a.magnetometer.t_s);
  EXPECT_EQ(b.magnetometer.x_v, a.magnetometer.x_v);
  EXPECT_EQ(b.magnetometer.z_v, a.magnetometer.z_v);
  ASSERT_EQ(b.lunar_sensor.size(), a.lunar_sensor.size());
  for (size_t i = 0; i < a.lunar_sensor.size(); ++i) {
    EXPECT_EQ(b.lunar_sensor.t_s[i], a.lunar_sensor.t_s[i]);
    EXPECT_EQ(std::isnan(b.lunar_sensor.angle_rad[i]), std::isnan(a.lunar_sensor.angle_rad[i]));
    if (!std::isnan(a.lunar_sensor.angle_rad[i])) {
      EXPECT_NEAR(b.lunar_sensor.angle_rad[i], a.lunar_sensor.angle_rad[i], 1e-15);
    }
  }
  EXPECT_NEAR(b.lunar_angles->angle_rad[1], a.lunar_angles->angle_rad[1], 1e-15);
  EXPECT_EQ(b.lunar_angles->sigma_t_s, a.lunar_angles->sigma_t_s);
  EXPECT_EQ(b.photometer->values, a.photometer->values);
  ASSERT_TRUE(b.trajectory.has_value());
  EXPECT_EQ((*b.trajectory)[1].t_s, 1.0 / 3.0);
  EXPECT_EQ((*b.trajectory)[1].lat_deg, 32.3800001);
  EXPECT_EQ((*b.trajectory)[1].v_up_mps, 150.125);
  ASSERT_TRUE(b.gyro.has_value());
  EXPECT_EQ(b.gyro->names, a.gyro->names);
  EXPECT_EQ(b.gyro->values, a.gyro->values);
  ASSERT_TRUE(b.truth.has_value());
  ASSERT_EQ(b.truth->size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_LT((*b.truth)[i].q_NED_B.angularDistance((*a.truth)[i].q_NED_B), 1e-12);
    EXPECT_NEAR((*b.truth)[i].roll_rad, (*a.truth)[i].roll_rad, 1e-14);
  }
  // Inconsistent bundles are refused before anything is written.
  FlightBundle c = a;
  c.config.photometers.reset();
  EXPECT_THROW(WriteBundle(c, (dir / "other")), InputError);
  EXPECT_FALSE(fs::exists(dir / "other"));
}

TEST(Bundle, TruthFollowsTheNedQuaternionConvention) {
  // Axis 30 deg above the horizon toward azimuth 90 (east): the body +x axis must be
  // (N, E, D) = (0, cos 30, -sin 30) after rotating by q_NED_B.
  const AttitudeSample s =
      AttitudeSampleFromRotation(1.0, RotationNedFromAxisRoll(DegToRad(30.0), DegToRad(90.0), DegToRad(10.0)));
  const Eigen::Vector3d x_NED = s.q_NED_B * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(x_NED(0), 0.0, 1e-12);
  EXPECT_NEAR(x_NED(1), std::cos(DegToRad(30.0)), 1e-12);
  EXPECT_NEAR(x_NED(2), -0.5, 1e-12);
  const TempDir dir("truth_convention");
  WriteTruthCsv(dir / "truth.csv", {s});
  std::ifstream in(dir / "truth.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz");
  const std::vector<AttitudeSample> back = ReadTruthCsv(dir / "truth.csv");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_NEAR(RadToDeg(back[0].axis_el_rad), 30.0, 1e-12);
  EXPECT_NEAR(RadToDeg(back[0].axis_az_rad), 90.0, 1e-12);
  EXPECT_NEAR(RadToDeg(back[0].roll_rad), 10.0, 1e-12);
}

TEST(Bundle, TruthReaderRejectsBadQuaternions) {
  const TempDir dir("truth_bad");
  // A quaternion that maps to NEU instead of NED (here: the identity with the axis said to be
  // 45 deg up) disagrees with the angle columns.
  WriteFile(dir / "truth.csv",
            "t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz\n0,45,0,0,1,0,0,0\n");
  std::string msg = ErrorOf([&] { ReadTruthCsv(dir / "truth.csv"); });
  EXPECT_NE(msg.find("truth.csv:2: column 5 (qw):"), std::string::npos) << msg;
  EXPECT_NE(msg.find("north-east-DOWN"), std::string::npos) << msg;
  WriteFile(dir / "truth.csv", "t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz\n0,0,0,0,0.9,0,0,0\n");
  msg = ErrorOf([&] { ReadTruthCsv(dir / "truth.csv"); });
  EXPECT_NE(msg.find("truth.csv:2: column 5 (qw): quaternion (qw,qx,qy,qz) has norm 0.9"), std::string::npos) << msg;
}

TEST(Bundle, AttitudeSolutionRoundTripWithExtrasAndMissingCovariance) {
  AttitudeSolution a;
  for (int i = 0; i < 3; ++i) {
    SolutionAttitudeRow row;
    row.attitude = AttitudeSampleFromRotation(100.0 + i, SomeRotation(i));
    const double ee = DegToRad(0.5) * DegToRad(0.5), aa = DegToRad(0.3) * DegToRad(0.3);
    row.cov_ee_rad2 = ee;
    row.cov_aa_rad2 = aa;
    row.cov_ea_rad2 = 0.25 * std::sqrt(ee * aa);
    row.sigma_axis_rad = std::sqrt(ee + aa);
    if (i == 2) row.sigma_axis_rad = row.cov_ee_rad2 = row.cov_ea_rad2 = row.cov_aa_rad2 = kNaN;  // n/a
    a.rows.push_back(row);
  }
  a.extra_names = {"lunar_angle_deg", "segment"};
  a.extra_values = {{1.5, kNaN, -3.0}, {0, 0, 1}};
  const TempDir dir("attitude");
  WriteAttitudeCsv(dir / "attitude.csv", a);
  std::ifstream in(dir / "attitude.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header,
            "t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz,sigma_axis_deg,cov_ee_deg2,cov_ea_deg2,"
            "cov_aa_deg2,lunar_angle_deg,segment");
  const AttitudeSolution b = ReadAttitudeCsv(dir / "attitude.csv");
  ASSERT_EQ(b.rows.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(b.rows[i].attitude.t_s, a.rows[i].attitude.t_s);
    EXPECT_LT(b.rows[i].attitude.q_NED_B.angularDistance(a.rows[i].attitude.q_NED_B), 1e-12);
    EXPECT_NEAR(b.rows[i].attitude.axis_el_rad, a.rows[i].attitude.axis_el_rad, 1e-15);
  }
  EXPECT_NEAR(b.rows[0].sigma_axis_rad, a.rows[0].sigma_axis_rad, 1e-16);
  EXPECT_NEAR(b.rows[1].cov_ea_rad2, a.rows[1].cov_ea_rad2, 1e-18);
  EXPECT_NEAR(RadToDeg(b.rows[0].sigma_axis_rad), std::sqrt(0.25 + 0.09), 1e-12);
  EXPECT_TRUE(std::isnan(b.rows[2].sigma_axis_rad));
  EXPECT_TRUE(std::isnan(b.rows[2].cov_aa_rad2));
  EXPECT_EQ(b.extra_names, a.extra_names);
  EXPECT_EQ(b.extra_values[0][0], 1.5);
  EXPECT_TRUE(std::isnan(b.extra_values[0][1]));
  EXPECT_EQ(b.extra_values[1], a.extra_values[1]);
}

TEST(Bundle, AttitudeReaderChecksSigmaAndCovariance) {
  const TempDir dir("attitude_bad");
  const std::string head =
      "t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz,sigma_axis_deg,cov_ee_deg2,cov_ea_deg2,cov_aa_deg2\n";
  // A consistent attitude row (the covariance fields are what is tested).
  const AttitudeSample s = AttitudeSampleFromRotation(0.0, SomeRotation(0.0));
  char row[256];
  std::snprintf(row, sizeof(row), "0,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", RadToDeg(s.axis_el_rad),
                RadToDeg(s.axis_az_rad), RadToDeg(s.roll_rad), s.q_NED_B.w(), s.q_NED_B.x(), s.q_NED_B.y(),
                s.q_NED_B.z());
  WriteFile(dir / "a.csv", head + row + ",2,1,0,1\n");  // sigma should be sqrt(2)
  std::string msg = ErrorOf([&] { ReadAttitudeCsv(dir / "a.csv"); });
  EXPECT_NE(msg.find("a.csv:2: column 9 (sigma_axis_deg): 2 deg is not sqrt(cov_ee_deg2 + cov_aa_deg2)"),
            std::string::npos)
      << msg;
  WriteFile(dir / "a.csv", head + row + ",1.4142135623730951,1,2,1\n");  // |cov_ea| too large
  msg = ErrorOf([&] { ReadAttitudeCsv(dir / "a.csv"); });
  EXPECT_NE(msg.find("a.csv:2: column 11 (cov_ea_deg2): covariance is not positive semi-definite"),
            std::string::npos)
      << msg;
  WriteFile(dir / "a.csv", head + row + ",,1,0,1\n");  // partly empty
  msg = ErrorOf([&] { ReadAttitudeCsv(dir / "a.csv"); });
  EXPECT_NE(msg.find("all present or all empty"), std::string::npos) << msg;
  WriteFile(dir / "a.csv", head + row + ",1,-1,0,1\n");  // negative variance
  msg = ErrorOf([&] { ReadAttitudeCsv(dir / "a.csv"); });
  EXPECT_NE(msg.find("a.csv:2: column 10 (cov_ee_deg2): -1 deg^2 is outside"), std::string::npos) << msg;
}

TEST(Bundle, TrajectoryReaderChecksLatitude) {
  const TempDir dir("trajectory_bad");
  WriteFile(dir / "trajectory.csv",
            "t,lat_deg,lon_deg,alt_m,v_north_mps,v_east_mps,v_up_mps\n0,32,-106,1200,0,0,0\n1,90.5,-106,1300,0,0,100\n");
  const std::string msg = ErrorOf([&] { ReadTrajectoryCsv(dir / "trajectory.csv"); });
  EXPECT_NE(msg.find("trajectory.csv:3: column 2 (lat_deg): 90.5 deg is outside the latitude range [-90, 90] deg"),
            std::string::npos)
      << msg;
  WriteFile(dir / "trajectory.csv", "t,lat_deg,lon_deg,alt_m,v_north_mps,v_east_mps,v_up_mps\n0,32,-106,1200,0,0,0\n");
  EXPECT_NE(ErrorOf([&] { ReadTrajectoryCsv(dir / "trajectory.csv"); }).find("at least 2 needed"), std::string::npos);
}

TEST(Bundle, SummaryJsonRecordsTheConfig) {
  const FlightConfig c = LoadFlightConfig(kBundles + "/good/flight.yaml");
  JsonValue summary = SummaryProvenance(c, 42u);
  summary.Set("residual_rms_mG", 1.25);
  const TempDir dir("summary");
  WriteSummaryJson(dir / "summary.json", summary);
  std::ifstream in(dir / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"flight\": \"TEST.001\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"seed\": 42"), std::string::npos);
  EXPECT_NE(text.find("\"spinaxis_version\": \""), std::string::npos);
  EXPECT_NE(text.find("\"residual_rms_mG\": 1.25"), std::string::npos);
  // The config text is embedded verbatim (escaped): its first comment line is there.
  EXPECT_NE(text.find("# Small good bundle for tests/estimator/bundle_test.cc"), std::string::npos);
  EXPECT_NE(text.find("name: TEST.001\\nlaunch_epoch_utc: \\\"1973-04-16T11:04:40Z\\\""), std::string::npos);
}

}  // namespace
}  // namespace spinaxis
