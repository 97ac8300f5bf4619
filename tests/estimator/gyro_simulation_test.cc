// Tests of the simulated gyro platforms (report section 1) in `spinaxis simulate`: the flight
// config's `gyro:` section (estimator/flight_config.h), the experiment's `gyro:` section
// (estimator/simulation_config.h) and gyro.csv (estimator/simulator.h). The telemetry is converted
// back with the models' own conversions (models/gyro_platform.h) and compared with gimbal angles
// computed here from the truth attitude, independently of the simulator's unwrapping.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "estimator/bundle.h"
#include "estimator/csv.h"
#include "estimator/flight_config.h"
#include "estimator/simulation_config.h"
#include "estimator/simulator.h"
#include "models/errors.h"
#include "models/gyro_platform.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

const std::string kGyroFlight = std::string(SPINAXIS_SOURCE_DIR) + "/configs/gyro_flight.yaml";

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The preset flight's text with its gyro section replaced by `gyro` ("" removes it).
std::string FlightWithGyro(const std::string& gyro) {
  std::string text = ReadAll(kGyroFlight);
  const size_t a = text.find("\ngyro:");
  const size_t b = text.find("\nsegments:");
  EXPECT_NE(a, std::string::npos);
  EXPECT_NE(b, std::string::npos);
  return text.substr(0, a + 1) + gyro + text.substr(b + 1);
}

FlightConfig ParseFlight(const std::string& text) {
  return ParseFlightConfig(text, "gyro_test_flight.yaml", "");
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

// A short torque-free cone with the given experiment `gyro:` section.
std::string Experiment(const std::string& gyro, const std::string& span = "[100, 110]") {
  std::ostringstream y;
  y << "flight: unused.yaml\n"
    << "seed: 7\n"
    << "span_s: " << span << "\n"
    << "attitude:\n"
    << "  model: coning\n"
    << "  inertia: {axial_kgm2: 1.5}\n"
    << "  initial: {reference_time_s: 105, momentum_el_deg: 80, momentum_az_deg: 15, half_cone_deg: 3,\n"
    << "            spin_period_s: 0.5, precession_period_s: 6, precession_phase_deg: 20, spin_phase_deg: 40}\n"
    << "magnetometer: {motor: {enabled: false}, noise_sigma_v: 0, telemetry_bits: 0}\n"
    << "photometers: {enabled: false}\n"
    << gyro;
  return y.str();
}

SimulationResult RunGyroSim(const std::string& flight_gyro, const std::string& sim_gyro,
                     const std::string& span = "[100, 110]") {
  const SimulationConfig c = ParseSimulationConfig(Experiment(sim_gyro, span), "gyro_test.yaml", "");
  return Simulate(c, ParseFlight(FlightWithGyro(flight_gyro)));
}

// True gimbal angles at t from the truth attitude, roll and pitch unwrapped by nearest
// consecutive differences (the test spins at 7.2 deg per gyro sample).
std::vector<GyroAngles> TruthGimbal(const SimulationResult& r, const GyroReference& ref, const std::vector<double>& t) {
  std::vector<GyroAngles> out;
  for (size_t k = 0; k < t.size(); ++k) {
    GyroAngles a = GyroAnglesFromAttitude(ref, r.truth->RotationNedFromBody(t[k]));
    if (k > 0) {
      a.roll_rad = out.back().roll_rad + WrapPi(a.roll_rad - out.back().roll_rad);
      a.pitch_rad = out.back().pitch_rad + WrapPi(a.pitch_rad - out.back().pitch_rad);
    }
    out.push_back(a);
  }
  return out;
}

// Least-squares line y = a + b t; returns b, sets *a.
double FitSlope(const std::vector<double>& t, const std::vector<double>& y, double* a) {
  double st = 0, sy = 0, stt = 0, sty = 0;
  const double n = static_cast<double>(t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    st += t[i];
    sy += y[i];
    stt += t[i] * t[i];
    sty += t[i] * y[i];
  }
  const double b = (n * sty - st * sy) / (n * stt - st * st);
  *a = (sy - b * st) / n;
  return b;
}

const std::vector<double>& Channel(const NamedSeries& s, const std::string& name) {
  const std::vector<double>* c = s.Find(name);
  if (c == nullptr) throw InputError("gyro.csv has no channel " + name);
  return *c;
}

GyroSeries Convert(const GyroConfig& g, const NamedSeries& s) {
  switch (g.platform) {
    case GyroPlatform::kMars:
      return ConvertMars(g.mars, s.t_s, Channel(s, "roll_v"), Channel(s, "pitch_v"), Channel(s, "yaw_v"));
    case GyroPlatform::kMidas:
      return ConvertMidas(g.midas, s.t_s, Channel(s, "roll_count"), Channel(s, "pitch_count"),
                          Channel(s, "yaw_count"));
    case GyroPlatform::kAcs: {
      AcsTelemetry tm;
      tm.roll_V = Channel(s, "roll_v");
      tm.pitch_coarse_V = Channel(s, "pitch_coarse_v");
      tm.yaw_coarse_V = Channel(s, "yaw_coarse_v");
      if (g.acs.model != AcsModel::k10390) {
        tm.pitch_fine_V = Channel(s, "pitch_fine_v");
        tm.yaw_fine_V = Channel(s, "yaw_fine_v");
      }
      return ConvertAcs(g.acs, s.t_s, tm);
    }
  }
  return {};
}

// ---------------------------------------------------------------------------------------------
// Flight config `gyro:`.

TEST(GyroFlightConfig, PresetParsesWithLaunchDirectionFromTheTrajectoryAndRoundTrips) {
  const FlightConfig c = LoadFlightConfig(kGyroFlight);
  ASSERT_TRUE(c.gyro.has_value());
  const GyroConfig& g = *c.gyro;
  EXPECT_EQ(g.platform, GyroPlatform::kMidas);
  EXPECT_EQ(g.sample_rate_hz, 100.0);
  EXPECT_EQ(g.reference.launch_el_rad, DegToRad(84.0));  // trajectory.launch_elevation_deg
  EXPECT_EQ(g.reference.launch_az_rad, DegToRad(0.0));
  EXPECT_EQ(g.reference.notch_angle_rad, DegToRad(180.0));
  EXPECT_EQ(g.ChannelNames(), (std::vector<std::string>{"roll_count", "pitch_count", "yaw_count"}));
  ASSERT_EQ(c.instruments.probes.size(), 1u);
  EXPECT_EQ(c.instruments.probes[0].name, "side");

  // Written with the launch direction explicit, so that it survives trajectory.source: file.
  FlightConfig f = c;
  f.trajectory.source = TrajectoryConfig::Source::kFile;
  f.trajectory.file = "trajectory.csv";
  f.gyro->midas.pitch.sense = -1;
  f.gyro->midas.yaw.initial_angle_rad = DegToRad(12.5);
  const FlightConfig back = ParseFlight(FlightConfigToYaml(f));
  ASSERT_TRUE(back.gyro.has_value());
  EXPECT_EQ(back.gyro->reference.launch_el_rad, DegToRad(84.0));
  EXPECT_EQ(back.gyro->midas.pitch.sense, -1);
  EXPECT_EQ(back.gyro->midas.yaw.initial_angle_rad, DegToRad(12.5));
  EXPECT_EQ(back.gyro->sample_rate_hz, 100.0);
}

TEST(GyroFlightConfig, MarsAndAcsSectionsParseAndRoundTrip) {
  const FlightConfig mars = ParseFlight(FlightWithGyro(
      "gyro:\n  platform: mars\n  sample_rate_hz: 50\n"
      "  reference: {launch_elevation_deg: 83, launch_azimuth_deg: 5, notch_angle_deg: 90, rail_angle_deg: 10,"
      " tdc_from_rail_deg: 30}\n"
      "  channels:\n"
      "    roll: {degrees_per_span: 360, bias_v: 2.5}\n"
      "    pitch: {degrees_per_span: 90, bias_v: 1.25, sense: -1, span_v: [0.1, 4.9]}\n"
      "    yaw: {degrees_per_span: 90, bias_v: 2.0, initial_angle_deg: 3}\n"));
  const GyroConfig& m = *mars.gyro;
  EXPECT_EQ(m.platform, GyroPlatform::kMars);
  EXPECT_EQ(m.reference.launch_el_rad, DegToRad(83.0));  // given: overrides the trajectory's 84
  EXPECT_EQ(m.reference.tdc_from_rail_rad, DegToRad(30.0));
  EXPECT_EQ(m.mars.pitch.rad_per_span, DegToRad(90.0));
  EXPECT_EQ(m.mars.pitch.sense, -1);
  EXPECT_EQ(m.mars.pitch.min_V, 0.1);
  EXPECT_EQ(m.mars.yaw.initial_angle_rad, DegToRad(3.0));
  EXPECT_EQ(m.ChannelNames(), (std::vector<std::string>{"roll_v", "pitch_v", "yaw_v"}));
  const FlightConfig mars_back = ParseFlight(FlightConfigToYaml(mars));
  EXPECT_EQ(mars_back.gyro->mars.pitch.bias_V, 1.25);
  EXPECT_EQ(mars_back.gyro->mars.pitch.max_V, 4.9);
  EXPECT_EQ(mars_back.gyro->reference.notch_angle_rad, DegToRad(90.0));

  const FlightConfig acs = ParseFlight(FlightWithGyro(
      "gyro:\n  platform: acs\n  acs_model: 10380\n  sample_rate_hz: 20\n"
      "  tables:\n    roll: {angle_deg: [-170, 0, 170], volts: [0.0, 2.4, 4.62]}\n"
      "  coarse_accuracy_deg: 2\n"));
  const GyroConfig& a = *acs.gyro;
  EXPECT_EQ(a.acs.model, AcsModel::k10380);
  ASSERT_EQ(a.acs.roll.volts_V.size(), 3u);
  EXPECT_EQ(a.acs.roll.volts_V[1], 2.4);
  const AcsParams d = AcsParams::Default(AcsModel::k10380);
  EXPECT_EQ(a.acs.pitch_coarse.volts_V, d.pitch_coarse.volts_V);  // Table 1 default kept
  EXPECT_EQ(a.acs.coarse_accuracy_rad, DegToRad(2.0));
  EXPECT_EQ(a.ChannelNames(),
            (std::vector<std::string>{"roll_v", "pitch_coarse_v", "pitch_fine_v", "yaw_coarse_v", "yaw_fine_v"}));
  const FlightConfig acs_back = ParseFlight(FlightConfigToYaml(acs));
  EXPECT_EQ(acs_back.gyro->acs.roll.volts_V, a.acs.roll.volts_V);
  EXPECT_EQ(acs_back.gyro->acs.roll.angle_rad, a.acs.roll.angle_rad);
  EXPECT_EQ(acs_back.gyro->acs.yaw_fine->volts_V, d.yaw_fine->volts_V);

  const FlightConfig acs90 =
      ParseFlight(FlightWithGyro("gyro:\n  platform: acs\n  acs_model: 10390\n  sample_rate_hz: 20\n"));
  EXPECT_EQ(acs90.gyro->ChannelNames(), (std::vector<std::string>{"roll_v", "pitch_coarse_v", "yaw_coarse_v"}));
}

TEST(GyroFlightConfig, BadSectionsAreLocatedErrors) {
  const auto err = [](const std::string& gyro) { return ErrorOf([&] { ParseFlight(FlightWithGyro(gyro)); }); };
  const std::string no_platform = err("gyro:\n  sample_rate_hz: 100\n");
  EXPECT_NE(no_platform.find("gyro_test_flight.yaml:"), std::string::npos) << no_platform;
  EXPECT_NE(no_platform.find("platform"), std::string::npos) << no_platform;
  const std::string bad_platform = err("gyro:\n  platform: laser\n  sample_rate_hz: 100\n");
  EXPECT_NE(bad_platform.find("expected 'mars', 'midas' or 'acs', got 'laser'"), std::string::npos) << bad_platform;
  const std::string no_channels = err("gyro:\n  platform: mars\n  sample_rate_hz: 100\n");
  EXPECT_NE(no_channels.find("channels"), std::string::npos) << no_channels;
  const std::string bias = err(
      "gyro:\n  platform: mars\n  sample_rate_hz: 100\n  channels:\n    roll: {degrees_per_span: 360, bias_v: 5.5}\n"
      "    pitch: {degrees_per_span: 90, bias_v: 2}\n    yaw: {degrees_per_span: 90, bias_v: 2}\n");
  EXPECT_NE(bias.find("gyro.channels.roll.bias_v"), std::string::npos) << bias;
  const std::string sense = err("gyro:\n  platform: midas\n  sample_rate_hz: 100\n  channels: {yaw: {sense: 0}}\n");
  EXPECT_NE(sense.find("gyro.channels.yaw.sense"), std::string::npos) << sense;
  const std::string model = err("gyro:\n  platform: acs\n  acs_model: 10400\n  sample_rate_hz: 100\n");
  EXPECT_NE(model.find("expected 10370, 10380 or 10390, got '10400'"), std::string::npos) << model;
  const std::string fine90 = err(
      "gyro:\n  platform: acs\n  acs_model: 10390\n  sample_rate_hz: 100\n"
      "  tables: {pitch_fine: {angle_deg: [-8, 8], volts: [0, 5]}}\n");
  EXPECT_NE(fine90.find("pitch_fine"), std::string::npos) << fine90;
  // Table 2: pitch coarse voltage decreases for pitch down.
  const std::string slope = err(
      "gyro:\n  platform: acs\n  acs_model: 10370\n  sample_rate_hz: 100\n"
      "  tables: {pitch_coarse: {angle_deg: [-80, 80], volts: [0.54, 4.36]}}\n");
  EXPECT_NE(slope.find("gyro.tables"), std::string::npos) << slope;
  const std::string midas_table = err("gyro:\n  platform: midas\n  sample_rate_hz: 100\n  acs_model: 10370\n");
  EXPECT_NE(midas_table.find("acs_model"), std::string::npos) << midas_table;

  // With a trajectory file the launch direction must be given under gyro.reference.
  std::string text = FlightWithGyro("gyro:\n  platform: midas\n  sample_rate_hz: 100\n");
  const size_t a = text.find("trajectory:");
  const size_t b = text.find("instruments:");
  text = text.substr(0, a) + "trajectory: {source: file, file: trajectory.csv}\n\n" + text.substr(b);
  const std::string launch = ErrorOf([&] { ParseFlight(text); });
  EXPECT_NE(launch.find("launch_elevation_deg"), std::string::npos) << launch;
}

// ---------------------------------------------------------------------------------------------
// Simulated telemetry converted back.

struct PlatformCase {
  std::string name;
  std::string flight_gyro;  // flight config gyro: section
  std::string sim_gyro;     // experiment gyro: section
  double roll_sigma_deg;    // expected 1-sigma of a converted angle (noise or quantisation)
  double pitch_sigma_deg;
  double yaw_sigma_deg;
  double min_good_roll_fraction = 0.9;  // samples inside the roll channel's range
};

void PrintTo(const PlatformCase& c, std::ostream* os) { *os << c.name; }

class GyroSimulation : public ::testing::TestWithParam<PlatformCase> {};

// The counts/volts of gyro.csv, converted with ConvertMars/ConvertMidas/ConvertAcs and the bundle's
// own flight config, give the truth gimbal angles plus the configured drift to the noise level, and
// the drift is recovered as the slope of (converted - truth).
TEST_P(GyroSimulation, ChannelsConvertBackToTruthPlusDrift) {
  const PlatformCase& pc = GetParam();
  const SimulationResult r = RunGyroSim(pc.flight_gyro, pc.sim_gyro);
  ASSERT_TRUE(r.bundle.gyro.has_value());
  ASSERT_TRUE(r.bundle.config.gyro.has_value());
  const GyroConfig& g = *r.bundle.config.gyro;
  const NamedSeries& s = *r.bundle.gyro;
  EXPECT_EQ(s.names, g.ChannelNames());
  ASSERT_EQ(s.size(), 1001u);  // 10 s at 100 Hz
  EXPECT_EQ(s.t_s.front(), 100.0);
  const GyroSeries conv = Convert(g, s);
  const std::vector<GyroAngles> truth = TruthGimbal(r, g.reference, s.t_s);
  const Eigen::Vector3d drift_deg_s(0.05, -0.03, 0.04);  // as in the cases below
  const bool acs = g.platform == GyroPlatform::kAcs;

  const double sigma_deg[3] = {pc.roll_sigma_deg, pc.pitch_sigma_deg, pc.yaw_sigma_deg};
  const GyroChannelSeries* channel[3] = {&conv.roll, &conv.pitch, &conv.yaw};
  for (int i = 0; i < 3; ++i) {
    std::vector<double> t, diff_deg;  // converted - truth [deg], good samples only
    double sum2 = 0.0, worst = 0.0;
    for (size_t k = 0; k < s.size(); ++k) {
      if (channel[i]->status[k] != GyroSampleStatus::kGood) continue;
      const double true_rad = i == 0 ? truth[k].roll_rad : i == 1 ? truth[k].pitch_rad : truth[k].yaw_rad;
      double d = channel[i]->angle_rad[k] - true_rad;
      if (acs && i == 0) d = WrapPi(d);  // the ACS roll reads modulo 360 deg
      const double e = RadToDeg(d) - drift_deg_s(i) * s.t_s[k];  // drift from t_ref = 0
      if (acs && i == 0) {
        // Beyond its table the roll channel clips at the end voltage, which the noise pushes back
        // inside: such readings give the end angle, not the truth. Compare 6 sigma inside only.
        const double roll_deg = RadToDeg(WrapPi(true_rad + DegToRad(drift_deg_s(0) * s.t_s[k])));
        const double lo = RadToDeg(g.acs.roll.angle_rad.front()), hi = RadToDeg(g.acs.roll.angle_rad.back());
        if (roll_deg < lo + 6.0 * sigma_deg[0] || roll_deg > hi - 6.0 * sigma_deg[0]) continue;
      }
      // ACS pitch/yaw: the coarse channel's noise where the fine one was not used.
      double sigma = sigma_deg[i];
      if (acs && i > 0 && !channel[i]->fine_used.empty() && !channel[i]->fine_used[k]) {
        sigma = i == 1 ? 0.2094 : 0.2055;
      }
      worst = std::max(worst, std::abs(e) / sigma);
      sum2 += e * e / (sigma * sigma);
      t.push_back(s.t_s[k]);
      diff_deg.push_back(RadToDeg(d));
    }
    const double min_good = i == 0 ? pc.min_good_roll_fraction : 0.9;
    ASSERT_GT(static_cast<double>(t.size()), min_good * static_cast<double>(s.size())) << pc.name << " channel " << i;
    const double normalised_rms = std::sqrt(sum2 / static_cast<double>(t.size()));
    EXPECT_LT(worst, 5.0) << pc.name << " channel " << i;                 // no sample off by 5 sigma
    EXPECT_GT(normalised_rms, 0.7) << pc.name << " channel " << i;        // the noise is there...
    EXPECT_LT(normalised_rms, 1.3) << pc.name << " channel " << i;        // ...at the configured level
    double intercept = 0.0;
    const double slope = FitSlope(t, diff_deg, &intercept);
    EXPECT_NEAR(slope, drift_deg_s(i), 0.01) << pc.name << " channel " << i;
    EXPECT_NEAR(intercept + slope * 105.0, drift_deg_s(i) * 105.0, 0.05) << pc.name << " channel " << i;
  }
  // The experiment's drift and the platform are recorded in truth_parameters.json.
  const JsonValue* gj = r.truth_parameters.Find("gyro");
  ASSERT_NE(gj, nullptr);
  EXPECT_NE(gj->Dump(-1).find("\"" + GyroPlatformName(g.platform) + "\""), std::string::npos)
      << gj->Dump(-1);
}

// ---------------------------------------------------------------------------------------------
// Bundle, experiment round trip, faults, errors.

struct TempDir {
  explicit TempDir(const std::string& name) : path(fs::temp_directory_path() / ("spinaxis_gyro_" + name)) {
    fs::remove_all(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path path;
};

TEST(GyroSimulationBundle, WrittenBundleLoadsWithGyroAndTheExperimentRoundTrips) {
  const std::string sim_gyro =
      "gyro:\n  angle_noise_sigma_deg: 0.02\n  drift_deg_s: [0.001, 0.002, -0.003]\n  drift_t_ref_s: 10\n"
      "  faults:\n    spikes: {fraction: 0.01, amplitude_counts: 300}\n"
      "    dropouts: {fraction: 0.05, mean_length_samples: 4}\n"
      "    stuck: [{channel: pitch_count, interval_s: [102, 103]}]\n";
  const SimulationResult r = RunGyroSim("gyro:\n  platform: midas\n  sample_rate_hz: 100\n", sim_gyro);
  const TempDir dir("bundle");
  WriteSimulation(r, dir.path.string());
  const FlightBundle b = LoadBundle(dir.path.string());
  ASSERT_TRUE(b.gyro.has_value());
  ASSERT_TRUE(b.config.gyro.has_value());
  EXPECT_EQ(b.gyro->names, (std::vector<std::string>{"roll_count", "pitch_count", "yaw_count"}));
  EXPECT_EQ(b.gyro->t_s, r.bundle.gyro->t_s);
  EXPECT_EQ(b.gyro->values, r.bundle.gyro->values);
  EXPECT_EQ(b.config.gyro->platform, GyroPlatform::kMidas);
  // trajectory.source became file: the launch direction is explicit in flight.yaml.
  EXPECT_EQ(b.config.trajectory.source, TrajectoryConfig::Source::kFile);
  EXPECT_NEAR(b.config.gyro->reference.launch_el_rad, DegToRad(84.0), 1e-15);
  EXPECT_NEAR(b.config.gyro->midas.roll.initial_angle_rad, r.bundle.config.gyro->midas.roll.initial_angle_rad, 1e-15);

  // Faults: every count is a whole integer in [0, 1023]; ~5% rows dropped; the stuck channel holds.
  const size_t rows = b.gyro->size();
  EXPECT_GT(rows, 900u);
  EXPECT_LT(rows, 990u);
  for (const auto& channel : b.gyro->values) {
    for (double c : channel) {
      ASSERT_EQ(c, std::round(c));
      ASSERT_GE(c, 0.0);
      ASSERT_LE(c, 1023.0);
    }
  }
  const std::vector<double>& pitch = *b.gyro->Find("pitch_count");
  double held = std::nan("");
  size_t held_rows = 0;
  for (size_t k = 0; k < rows; ++k) {
    const double t = b.gyro->t_s[k];
    if (t >= 102.0 && t <= 103.0) {
      if (std::isnan(held)) held = pitch[k];
      EXPECT_EQ(pitch[k], held) << t;
      ++held_rows;
    }
  }
  EXPECT_GT(held_rows, 80u);
  const JsonValue* gj = r.truth_parameters.Find("gyro");
  ASSERT_NE(gj, nullptr);
  const std::string json = gj->Dump(-1);
  EXPECT_NE(json.find("spiked_values"), std::string::npos);

  // simulation.yaml holds the gyro section with the same values.
  const SimulationConfig back = LoadSimulationConfig((dir.path / "simulation.yaml").string());
  ASSERT_TRUE(back.gyro.has_value());
  EXPECT_EQ(back.gyro->drift_rad_s, r.config.gyro->drift_rad_s);
  EXPECT_EQ(back.gyro->drift_t_ref_s, 10.0);
  EXPECT_EQ(back.gyro->angle_noise_sigma_rad, r.config.gyro->angle_noise_sigma_rad);
  EXPECT_EQ(back.gyro->spike_amplitude_counts, std::optional<double>(300.0));
  EXPECT_EQ(back.gyro->dropout_fraction, 0.05);
  ASSERT_EQ(back.gyro->stuck.size(), 1u);
  EXPECT_EQ(back.gyro->stuck[0].channel, "pitch_count");
  EXPECT_EQ(back.gyro->stuck[0].interval.end_s, 103.0);
}

TEST(GyroSimulationBundle, SameSeedSameCountsAndDisabledGyroWritesNone) {
  const std::string flight = "gyro:\n  platform: midas\n  sample_rate_hz: 100\n";
  const std::string sim = "gyro:\n  angle_noise_sigma_deg: 0.3\n";
  const SimulationResult a = RunGyroSim(flight, sim), b = RunGyroSim(flight, sim);
  EXPECT_EQ(a.bundle.gyro->values, b.bundle.gyro->values);
  const SimulationResult off = RunGyroSim(flight, "gyro: {enabled: false}\n");
  EXPECT_FALSE(off.bundle.gyro.has_value());
  EXPECT_FALSE(off.bundle.config.gyro.has_value());
  // Without a gyro: section in the experiment the flight's platform is simulated noise-free.
  const SimulationResult plain = RunGyroSim(flight, "");
  ASSERT_TRUE(plain.bundle.gyro.has_value());
  EXPECT_EQ(plain.bundle.gyro->size(), 1001u);
}

TEST(GyroSimulationBundle, InconsistentSettingsAreInputErrors) {
  const std::string midas = "gyro:\n  platform: midas\n  sample_rate_hz: 100\n";
  const std::string volts = ErrorOf([&] { RunGyroSim(midas, "gyro: {noise_sigma_v: 0.01}\n"); });
  EXPECT_NE(volts.find("gyro.noise_sigma_v"), std::string::npos) << volts;
  const std::string stuck = ErrorOf([&] { RunGyroSim(midas, "gyro: {faults: {stuck: [{channel: pitch_v, interval_s: [1, 2]}]}}\n"); });
  EXPECT_NE(stuck.find("'pitch_v' is not a gyro.csv channel"), std::string::npos) << stuck;
  EXPECT_NE(stuck.find("pitch_count"), std::string::npos) << stuck;
  const std::string amp = ErrorOf([&] { RunGyroSim(midas, "gyro: {faults: {spikes: {fraction: 0.1, amplitude_v: 1}}}\n"); });
  EXPECT_NE(amp.find("amplitude_counts"), std::string::npos) << amp;
  const std::string no_gyro = ErrorOf([&] {
    const SimulationConfig c = ParseSimulationConfig(Experiment("gyro: {drift_deg_s: [0, 0, 1]}\n"), "x.yaml", "");
    Simulate(c, ParseFlight(FlightWithGyro("")));
  });
  EXPECT_NE(no_gyro.find("has no gyro: section"), std::string::npos) << no_gyro;
  const std::string bad_key = ErrorOf([&] { ParseSimulationConfig(Experiment("gyro: {drift_deg: [0, 0, 1]}\n"), "x.yaml", ""); });
  EXPECT_NE(bad_key.find("x.yaml:"), std::string::npos) << bad_key;
  EXPECT_NE(bad_key.find("drift_deg"), std::string::npos) << bad_key;
}

// The preset (configs/sim/gyro_flight.yaml: MIDAS, rigid body with aero torque, 300 s, angle noise,
// drift, spikes, dropouts) converted back: every accepted sample within the quantisation plus 5
// sigma of the angle noise of truth + drift, the spikes rejected by the unwrapping.
TEST(GyroSimulationPreset, MidasPresetConvertsBackToTruthPlusDrift) {
  const SimulationResult r = SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/gyro_flight.yaml");
  ASSERT_TRUE(r.bundle.gyro.has_value());
  const GyroConfig& g = *r.bundle.config.gyro;
  const NamedSeries& s = *r.bundle.gyro;
  const GyroSeries conv = Convert(g, s);
  const std::vector<GyroAngles> truth = TruthGimbal(r, g.reference, s.t_s);
  const Eigen::Vector3d drift_deg_s = r.config.gyro->drift_rad_s * kRadToDeg;
  const double bound_deg = 180.0 / 1024.0 + 5.0 * RadToDeg(r.config.gyro->angle_noise_sigma_rad);
  const GyroChannelSeries* channel[3] = {&conv.roll, &conv.pitch, &conv.yaw};
  for (int i = 0; i < 3; ++i) {
    size_t good = 0;
    double worst = 0.0;
    for (size_t k = 0; k < s.size(); ++k) {
      if (channel[i]->status[k] != GyroSampleStatus::kGood) continue;
      ++good;
      const double true_rad = i == 0 ? truth[k].roll_rad : i == 1 ? truth[k].pitch_rad : truth[k].yaw_rad;
      worst = std::max(worst, std::abs(RadToDeg(channel[i]->angle_rad[k] - true_rad) - drift_deg_s(i) * s.t_s[k]));
    }
    EXPECT_GT(good, s.size() * 99 / 100) << "channel " << i;
    EXPECT_LT(worst, bound_deg) << "channel " << i;
  }
}

const std::string kDrift = "  drift_deg_s: [0.05, -0.03, 0.04]\n";

INSTANTIATE_TEST_SUITE_P(
    Platforms, GyroSimulation,
    ::testing::Values(
        // MIDAS: no noise, the encoder's quantisation (uniform, 360/1024 deg wide: sigma 0.1015 deg).
        PlatformCase{"midas", "gyro:\n  platform: midas\n  sample_rate_hz: 100\n  channels: {pitch: {sense: -1}}\n",
                     "gyro:\n" + kDrift, 0.1015, 0.1015, 0.1015},
        // MARS: 0.005 V on 5 V spans of 360 (roll) and 90 deg: 0.36 and 0.09 deg.
        PlatformCase{"mars",
                     "gyro:\n  platform: mars\n  sample_rate_hz: 100\n  channels:\n"
                     "    roll: {degrees_per_span: 360, bias_v: 2.5}\n"
                     "    pitch: {degrees_per_span: 90, bias_v: 1.0, sense: -1}\n"
                     "    yaw: {degrees_per_span: 90, bias_v: 4.0}\n",
                     "gyro:\n  noise_sigma_v: 0.005\n" + kDrift, 0.36, 0.09, 0.09},
        // ACS 10370: 0.005 V; roll 4.63 V per 340 deg (0.367 deg); pitch fine 5.17 V per 16 deg
        // (0.0155 deg), yaw fine 5.46 V per 14 deg (0.0128 deg); the coarse ones 0.209 / 0.205 deg.
        PlatformCase{"acs10370", "gyro:\n  platform: acs\n  acs_model: 10370\n  sample_rate_hz: 100\n",
                     "gyro:\n  noise_sigma_v: 0.005\n" + kDrift, 0.3672, 0.01547, 0.01282},
        // ACS 10390 (coarse only): roll 5 V per 90 deg (0.09 deg); but the spinning roll leaves the
        // +-45 deg table 3/4 of the time (those samples are clipped, not compared).
        PlatformCase{"acs10390", "gyro:\n  platform: acs\n  acs_model: 10390\n  sample_rate_hz: 100\n",
                     "gyro:\n  noise_sigma_v: 0.005\n" + kDrift, 0.09, 0.005 / (4.69 / 160.0),
                     0.005 / (3.19 / 100.0), 0.2}),
    [](const ::testing::TestParamInfo<PlatformCase>& info) { return info.param.name; });

}  // namespace
}  // namespace spinaxis
