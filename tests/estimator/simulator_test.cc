// Tests of the flight simulator (estimator/simulator.h): physics of the simulated telemetry checked
// against independent computations, determinism, faults and config errors.
#include "estimator/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "estimator/csv.h"
#include "models/errors.h"
#include "models/vendor_curve.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

const std::string kFlight = std::string(SPINAXIS_SOURCE_DIR) + "/configs/a09_209_1.yaml";

// A clean cone (like configs/sim/clean_cone.yaml) with `extra` appended / replacing sections.
std::string CleanCone(const std::string& model, const std::string& span, const std::string& extra_magnetometer = "",
                      const std::string& tail = "") {
  std::ostringstream y;
  y << "flight: " << kFlight << "\n"
    << "seed: 1\n"
    << "span_s: " << span << "\n"
    << "attitude:\n"
    << "  model: " << model << "\n"
    << "  inertia: {axial_kgm2: 1.5}\n"
    << "  initial: {reference_time_s: 115, momentum_el_deg: 60, momentum_az_deg: 240, half_cone_deg: 12,\n"
    << "            spin_period_s: 0.175, precession_period_s: 20, precession_phase_deg: 30, spin_phase_deg: 10}\n"
    << "magnetometer:\n"
    << (extra_magnetometer.empty()
            ? "  motor: {enabled: false}\n  noise_sigma_v: 0\n  telemetry_bits: 0\n  vendor_curve: linear\n"
            : extra_magnetometer)
    << tail;
  return y.str();
}

SimulationResult RunSim(const std::string& yaml, std::optional<std::uint64_t> seed = std::nullopt) {
  const SimulationConfig c = ParseSimulationConfig(yaml, "test.yaml", "");
  return Simulate(c, LoadFlightConfig(kFlight), seed);
}

double RotationAngle(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  const Eigen::Quaterniond d(A.transpose() * B);
  return 2.0 * std::asin(std::min(1.0, d.vec().norm()));
}

TEST(Simulator, VoltsInvertedThroughCalibrationMatchIgrfMagnitude) {
  // Figure 19 table, induced field, permanent field, quadratic drift, 0.002 V noise, 10 bits.
  const std::string mag =
      "  motor: {enabled: false}\n"
      "  induced: [0.02, -0.01, 0.005, 0.01, -0.03, 0.0, 0.0, 0.015, 0.01]\n"
      "  permanent_mG: [12, -20, 7]\n"
      "  bias_drift: {c0_mG: [1, 2, -3], c1_mG_per_s: [0.01, 0, -0.02], c2_mG_per_s2: [0.0001, 0, 0], t_ref_s: 100}\n"
      "  noise_sigma_v: 0.002\n  telemetry_bits: 10\n";
  const SimulationResult r = RunSim(CleanCone("coning", "[100, 110]", mag));
  const FlightConfig& f = r.bundle.config;
  const VendorCurve curve(f.magnetometer.vendor_calibration.field_mG, f.magnetometer.vendor_calibration.volts);
  Eigen::Matrix3d axes;
  axes.row(0) = f.instruments.magnetometer_x.AxisB().transpose();
  axes.row(1) = f.instruments.magnetometer_y.AxisB().transpose();
  axes.row(2) = f.instruments.magnetometer_z.AxisB().transpose();
  Eigen::Matrix3d induced;
  induced << 0.02, -0.01, 0.005, 0.01, -0.03, 0.0, 0.0, 0.015, 0.01;
  const Eigen::Matrix3d gain_inv = ((Eigen::Matrix3d::Identity() + induced) * axes).inverse();
  const auto& m = r.bundle.magnetometer;
  ASSERT_EQ(m.size(), 3331u);
  double sum = 0.0, sum2 = 0.0, raw_sum2 = 0.0;
  for (size_t k = 0; k < m.size(); ++k) {
    const double t = m.t_s[k], tau = t - 100.0;
    const Eigen::Vector3d bias(12 + 1 + 0.01 * tau + 0.0001 * tau * tau, -20 + 2, 7 - 3 - 0.02 * tau);
    const Eigen::Vector3d meas(curve.FieldFromVolts(m.x_v[k]), curve.FieldFromVolts(m.y_v[k]),
                               curve.FieldFromVolts(m.z_v[k]));
    const double igrf = r.environment->At(t).field_N_mG.norm();
    const double d = (gain_inv * (meas - bias)).norm() - igrf;
    sum += d;
    sum2 += d * d;
    const double raw = meas.norm() - igrf;  // without the calibration: far off
    raw_sum2 += raw * raw;
  }
  const double n = static_cast<double>(m.size());
  // Noise: 0.002 V and the 4.9 mV quantum are 0.5 and 0.35 mG per axis: ~0.6 mG on |H|.
  EXPECT_LT(std::sqrt(sum2 / n), 1.0);
  EXPECT_LT(std::abs(sum / n), 0.2);
  EXPECT_GT(std::sqrt(raw_sum2 / n), 5.0);
}

TEST(Simulator, ReadoutsAreInPlaneAndAnglesMatchTruth) {
  const SimulationResult r = RunSim(CleanCone("coning", "[100, 130]"));
  const auto& ro = r.bundle.lunar_sensor;
  ASSERT_GT(ro.size(), 100u);
  const Eigen::Vector3d n_B(0, 0, 1), up_B(0, 1, 0);  // lunar sensor lambda 90, mu 0: n = x cross u
  size_t with_angle = 0;
  for (size_t k = 0; k < ro.size(); ++k) {
    const double t = ro.t_s[k];
    const Eigen::Vector3d moon_B = BodyFromNeu(r.truth->RotationNedFromBody(t), r.environment->At(t).moon_N);
    EXPECT_LT(std::abs(moon_B.dot(n_B)), 1e-6) << "t = " << t;
    EXPECT_GT(moon_B.dot(up_B), 0.0);
    const double true_angle = std::atan2(moon_B(0), moon_B.dot(up_B));
    if (!std::isnan(ro.angle_rad[k])) {
      ++with_angle;
      EXPECT_LE(std::abs(ro.angle_rad[k] - true_angle), 1.0 * kDegToRad + 1e-9);  // 2 deg resolution
    }
  }
  EXPECT_EQ(with_angle, ro.size());  // saturation: never, angles inside [-26, 70] deg here
}

TEST(Simulator, ReadoutCountEqualsSpinsWithTheMoonOnTheSensorSide) {
  const SimulationResult r = RunSim(CleanCone("coning", "[100, 120]"));
  // Independent count: the Moon's azimuth about the rocket axis, measured from the sensor's
  // azimuth, passes through 0 once per spin (not through +-pi, the far side).
  int crossings = 0;
  double prev = NAN;
  for (double t = 100.0; t <= 120.0; t += 0.001) {
    const Eigen::Vector3d m = BodyFromNeu(r.truth->RotationNedFromBody(t), r.environment->At(t).moon_N);
    const double psi = std::atan2(m(2), m(1));
    if (!std::isnan(prev) && std::abs(psi) < kPi / 2 && std::abs(prev) < kPi / 2 && (psi > 0) != (prev > 0)) ++crossings;
    prev = psi;
  }
  EXPECT_EQ(static_cast<int>(r.bundle.lunar_sensor.size()), crossings);
  EXPECT_NEAR(crossings, 20.0 / 0.175, 3.0);
}

TEST(Simulator, SpinAndPrecessionPeriodsFromMagnetometer) {
  const SimulationResult r = RunSim(CleanCone("coning", "[100, 160]"));
  const auto& m = r.bundle.magnetometer;
  const ConingParams<double>& c = r.reference_coning;
  // Lateral channel: upward zero crossings (2.40 V = 0 mG, linear curve) over 40 s (2 precession periods).
  std::vector<double> up;
  for (size_t k = 1; k < m.size(); ++k) {
    if (m.t_s[k] > 140.0) break;
    const double a = m.y_v[k - 1] - 2.40, b = m.y_v[k] - 2.40;
    if (a < 0 && b >= 0) up.push_back(m.t_s[k - 1] + (m.t_s[k] - m.t_s[k - 1]) * (-a) / (b - a));
  }
  ASSERT_GT(up.size(), 200u);
  const double rate = 2.0 * kPi * static_cast<double>(up.size() - 1) / (up.back() - up.front());
  // H outside the cone: the field's azimuth in the body advances at w_r + w_p (= omega_x - w_p cos a + w_p).
  const Eigen::Vector3d L_N = NeuFromNed<double>(c.L_NED.normalized());
  const double beta_H = std::acos(L_N.dot(r.environment->At(120).field_N_mG.normalized()));
  ASSERT_GT(beta_H, c.half_cone_rad);
  const double expected = c.relative_spin_rate_rad_s + c.precession_rate_rad_s;
  EXPECT_NEAR(rate / expected, 1.0, 1e-3);
  EXPECT_NEAR(2.0 * kPi / (c.precession_rate_rad_s * std::cos(c.half_cone_rad) + c.relative_spin_rate_rad_s), 0.175, 1e-12);
  // Axial channel: its precession-period oscillation, with the slow trend of the field along the
  // trajectory removed by a straight-line fit; mean period between upward zero crossings.
  double st = 0, sv = 0, stt = 0, stv = 0;
  const double n = static_cast<double>(m.size());
  for (size_t k = 0; k < m.size(); ++k) {
    st += m.t_s[k], sv += m.x_v[k], stt += m.t_s[k] * m.t_s[k], stv += m.t_s[k] * m.x_v[k];
  }
  const double slope = (n * stv - st * sv) / (n * stt - st * st), icpt = (sv - slope * st) / n;
  std::vector<double> ax;
  for (size_t k = 1; k < m.size(); ++k) {
    const double a = m.x_v[k - 1] - (icpt + slope * m.t_s[k - 1]), b = m.x_v[k] - (icpt + slope * m.t_s[k]);
    if (a < 0 && b >= 0) ax.push_back(m.t_s[k - 1] + (m.t_s[k] - m.t_s[k - 1]) * (-a) / (b - a));
  }
  ASSERT_GE(ax.size(), 2u);
  EXPECT_NEAR((ax.back() - ax.front()) / static_cast<double>(ax.size() - 1), 20.0, 0.3);  // field direction drifts along the trajectory
}

TEST(Simulator, TorqueFreeRigidBodyMatchesClosedForm) {
  // Reference time 115 s inside the span: forward and backward propagation.
  const SimulationResult rb = RunSim(CleanCone("rigid_body", "[108, 122]"));
  const SimulationResult cf = RunSim(CleanCone("coning", "[108, 122]"));
  double worst = 0.0;
  for (double t = 108.0; t <= 122.0; t += 0.0137) {  // off the 2 ms grid nodes
    worst = std::max(worst, RotationAngle(rb.truth->RotationNedFromBody(t), cf.truth->RotationNedFromBody(t)));
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_LT((rb.truth->BodyRate_B(111.1111) - cf.truth->BodyRate_B(111.1111)).norm(), 1e-8);  // of 36 rad/s
  EXPECT_EQ(rb.bundle.lunar_sensor.size(), cf.bundle.lunar_sensor.size());
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Simulator, SameSeedSameBytesDifferentSeedDifferentNoise) {
  const std::string yaml = CleanCone("coning", "[100, 104]", "  noise_sigma_v: 0.002\n  jitter_sigma_s: 0.0001\n",
                                     "lunar_sensor: {timing_sigma_s: 0.001}\nphotometers: {rate_hz: 500}\n");
  const fs::path root = fs::path(::testing::TempDir()) / "spinaxis_simulator_test";
  fs::remove_all(root);
  WriteSimulation(RunSim(yaml, 5), (root / "a").string());
  WriteSimulation(RunSim(yaml, 5), (root / "b").string());
  WriteSimulation(RunSim(yaml, 6), (root / "c").string());
  WriteSimulation(RunSim(yaml, 6), (root / "c").string());  // replaces a previous simulation
  for (const char* name : {"magnetometer.csv", "lunar_sensor.csv", "photometer.csv", "truth.csv", "flight.yaml",
                           "simulation.yaml", "truth_parameters.json", "trajectory.csv"}) {
    ASSERT_TRUE(fs::exists(root / "a" / name)) << name;
    EXPECT_EQ(ReadBytes(root / "a" / name), ReadBytes(root / "b" / name)) << name;
  }
  EXPECT_NE(ReadBytes(root / "a" / "magnetometer.csv"), ReadBytes(root / "c" / "magnetometer.csv"));
  EXPECT_NE(ReadBytes(root / "a" / "lunar_sensor.csv"), ReadBytes(root / "c" / "lunar_sensor.csv"));
  EXPECT_EQ(ReadBytes(root / "a" / "truth.csv"), ReadBytes(root / "c" / "truth.csv"));  // truth has no noise
  EXPECT_NE(ReadBytes(root / "c" / "simulation.yaml").find("seed: 6"), std::string::npos);
  EXPECT_FALSE(fs::exists(root / "c.tmp"));
  // A folder that is not a previous simulation is never replaced.
  fs::create_directories(root / "precious");
  EXPECT_THROW(WriteSimulation(RunSim(yaml, 5), (root / "precious").string()), InputError);
  // The written bundle reads back.
  const FlightBundle back = LoadBundle((root / "a").string());
  EXPECT_EQ(back.magnetometer.size(), 1333u);
  ASSERT_TRUE(back.truth.has_value());
  fs::remove_all(root);
}

TEST(Simulator, FaultsAppearAsConfigured) {
  const std::string tail =
      "lunar_sensor: {saturation: schedule, schedule_s: [[101, 102], [105, 106]]}\n"
      "faults:\n"
      "  dropouts: {fraction: 0.1, mean_length_samples: 20}\n"
      "  spikes: {fraction: 0.01, amplitude_v: 0.5}\n"
      "  stuck: [{channel: y, interval_s: [103, 104]}]\n"
      "  lunar_clock_offset_s: 0.003\n";
  const SimulationResult r = RunSim(CleanCone("coning", "[100, 110]", "", tail));
  const SimulationResult clean = RunSim(CleanCone("coning", "[100, 110]"));
  const auto& m = r.bundle.magnetometer;
  const double total = static_cast<double>(clean.bundle.magnetometer.size());
  EXPECT_NEAR(static_cast<double>(r.faults.dropped_rows) / total, 0.1, 0.04);
  EXPECT_EQ(m.size() + r.faults.dropped_rows, clean.bundle.magnetometer.size());
  EXPECT_NEAR(static_cast<double>(r.faults.spiked_values) / (3.0 * total), 0.01, 0.004);
  // Spikes: values 0.5 V off the clean series at the same time stamps.
  size_t k_clean = 0, spikes_seen = 0, stuck_seen = 0;
  const auto& c = clean.bundle.magnetometer;
  double held = NAN;
  for (size_t k = 0; k < m.size(); ++k) {
    while (c.t_s[k_clean] < m.t_s[k]) ++k_clean;
    ASSERT_EQ(c.t_s[k_clean], m.t_s[k]);
    for (double d : {m.x_v[k] - c.x_v[k_clean], m.z_v[k] - c.z_v[k_clean]})
      if (std::abs(std::abs(d) - 0.5) < 1e-9) ++spikes_seen;
    if (m.t_s[k] >= 103.0 && m.t_s[k] <= 104.0) {
      if (std::isnan(held)) held = m.y_v[k];
      EXPECT_EQ(m.y_v[k], held);
      ++stuck_seen;
    }
  }
  EXPECT_GT(spikes_seen, 0u);
  EXPECT_GT(stuck_seen, 250u);
  // Clock offset: every reported time is the true one + 3 ms; angles only inside the schedule.
  ASSERT_EQ(r.bundle.lunar_sensor.size(), r.true_readouts.size());
  for (size_t k = 0; k < r.true_readouts.size(); ++k) {
    const double t = r.true_readouts[k].t_s;
    EXPECT_NEAR(r.bundle.lunar_sensor.t_s[k] - t, 0.003, 1e-12);
    const bool inside = (t >= 101 && t <= 102) || (t >= 105 && t <= 106);
    EXPECT_EQ(!std::isnan(r.bundle.lunar_sensor.angle_rad[k]), inside) << t;
  }
}

TEST(SimulationConfig, BadKeyNamesFileLineAndKey) {
  const std::string yaml = "flight: x.yaml\nspan_s: [0, 1]\nattitude:\n  model: coning\n  inertai: {axial_kgm2: 1}\n";
  try {
    ParseSimulationConfig(yaml, "configs/sim/bad.yaml", "");
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("configs/sim/bad.yaml:5"), std::string::npos) << what;
    EXPECT_NE(what.find("inertai"), std::string::npos) << what;
  }
  // Over-determined inertia.
  EXPECT_THROW(ParseSimulationConfig(CleanCone("coning", "[0, 1]").replace(
                                         CleanCone("coning", "[0, 1]").find("{axial_kgm2: 1.5}"), 17,
                                         "{axial_kgm2: 1.5, transverse_kgm2: 100}"),
                                     "t.yaml", ""),
               InputError);
  // Round trip of the writer.
  SimulationConfig a = ParseSimulationConfig(CleanCone("rigid_body", "[100, 110]"), "t.yaml", "");
  SimulationConfig b = ParseSimulationConfig(SimulationConfigToYaml(a), "t2.yaml", "");
  a.source_path = b.source_path = "";
  EXPECT_EQ(SimulationConfigToYaml(a), SimulationConfigToYaml(b));
  EXPECT_EQ(a.attitude.momentum_az_rad, b.attitude.momentum_az_rad);
}

}  // namespace
}  // namespace spinaxis
