// Magnetometer preprocessing (report sections 2.3, 2.5.1-2.5.2, 2.6): vendor calibration round trip
// and flags, the bias quadratic against a known drift, the phase-shifted channel against the field
// component along the lunar sensor for arbitrary fields.
#include "estimator/preprocess.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "models/errors.h"

namespace spinaxis {
namespace {

const std::string kConfigPath = std::string(SPINAXIS_SOURCE_DIR) + "/configs/a09_209_1.yaml";

Mounting Mount(double lambda_deg, double mu_deg) {
  Mounting m;
  m.lambda_rad = DegToRad(lambda_deg);
  m.mu_rad = DegToRad(mu_deg);
  return m;
}

// ---- Vendor calibration ----

TEST(Calibration, RoundTripThroughFigure19) {
  const VendorCurve curve = VendorCurve::Figure19();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> field(-599.0, 599.0);
  std::vector<double> truth_mG(2000), volts(2000);
  for (size_t i = 0; i < truth_mG.size(); ++i) {
    truth_mG[i] = field(rng);
    volts[i] = curve.VoltsFromField(truth_mG[i]);
  }
  const CalibratedChannel ch = CalibrateChannel(curve, volts);
  ASSERT_EQ(ch.field_mG.size(), truth_mG.size());
  EXPECT_EQ(ch.out_of_range_count, 0u);
  for (size_t i = 0; i < truth_mG.size(); ++i) {
    EXPECT_NEAR(ch.field_mG[i], truth_mG[i], 1e-8) << i;
    EXPECT_EQ(ch.out_of_range[i], 0) << i;
  }
  // Close to the nominal E = 2.40 + 0.004 H (section 2.3): 2.40 V is near 0 mG.
  EXPECT_NEAR(CalibrateChannel(curve, {2.40}).field_mG[0], 0.0, 15.0);
}

TEST(Calibration, OutOfRangeIsFlaggedNotExtrapolated) {
  const VendorCurve curve = VendorCurve::Figure19();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> volts = {2.4, curve.MinVolts() - 0.01, 4.99,
                                     nan, curve.MaxVolts(),        1.0};
  const CalibratedChannel ch = CalibrateChannel(curve, volts);
  EXPECT_EQ(ch.out_of_range_count, 3u);
  EXPECT_EQ(ch.out_of_range, (std::vector<uint8_t>{0, 1, 1, 1, 0, 0}));
  EXPECT_EQ(ch.field_mG[1], curve.MinFieldMg());  // clamped to the table's end, not beyond
  EXPECT_EQ(ch.field_mG[2], curve.MaxFieldMg());
  EXPECT_TRUE(std::isnan(ch.field_mG[3]));
  EXPECT_NEAR(ch.field_mG[4], curve.MaxFieldMg(), 1e-9);  // the end itself is in range
}

TEST(Calibration, MagnetometerMaskCombinesChannels) {
  const VendorCurve curve = VendorCurve::Figure19();
  MagnetometerSamples s;
  s.t_s = {0.0, 0.1, 0.2, 0.3};
  s.x_v = {2.4, 5.0, 2.4, 2.4};
  s.y_v = {2.4, 5.0, 0.0, 2.4};
  s.z_v = {2.4, 2.4, 2.4, 2.4};
  const CalibratedMagnetometer c = CalibrateMagnetometer(curve, s);
  EXPECT_EQ(c.x.out_of_range_count, 1u);
  EXPECT_EQ(c.y.out_of_range_count, 2u);
  EXPECT_EQ(c.z.out_of_range_count, 0u);
  EXPECT_EQ(c.any_out_of_range, (std::vector<uint8_t>{0, 1, 1, 0}));
  EXPECT_EQ(c.any_out_of_range_count, 2u);
  s.z_v.pop_back();
  EXPECT_THROW(CalibrateMagnetometer(curve, s), InputError);
}

// ---- Bias ----

struct DriftSeries {
  std::vector<double> t_s, v;
};

// drift a t^2 + b t + c plus amp sin(2 pi t / period), sampled at rate_hz on [t0, t1).
DriftSeries MakeDrift(double a, double b, double c, double amp, double period_s, double rate_hz,
                      double t0, double t1) {
  DriftSeries s;
  for (size_t k = 0;; ++k) {
    const double t = t0 + static_cast<double>(k) / rate_hz;  // no accumulated rounding
    if (!(t < t1)) break;
    s.t_s.push_back(t);
    s.v.push_back((a * t + b) * t + c + amp * std::sin(2.0 * kPi * t / period_s));
  }
  return s;
}

BiasOptions ReportWindows() {
  BiasOptions o;
  o.windows = {{65, 185}, {185, 305}, {305, 425}};
  return o;
}

// Largest |B(t) - q(t)| on [65, 425).
double MaxDriftError(const BiasQuadratic& q, double a, double b, double c) {
  double worst = 0.0;
  for (double t = 65.0; t < 425.0; t += 0.5) {
    worst = std::max(worst, std::abs(q(t) - ((a * t + b) * t + c)));
  }
  return worst;
}

TEST(Bias, QuadraticRecoversDriftWithIntegerCyclesPerWindow) {
  const double a = 2e-5, b = -0.01, c = 3.0;  // [mG/s^2], [mG/s], [mG]
  const double period = 120.0 / 686.0;        // 686 whole cycles per 120 s window
  const DriftSeries s = MakeDrift(a, b, c, 300.0, period, 333.0, 60.0, 430.0);
  const BiasQuadratic q = FitBiasQuadratic(s.t_s, s.v, ReportWindows());
  ASSERT_EQ(q.windows.size(), 3u);
  EXPECT_EQ(q.degree, 2);
  for (const auto& w : q.windows) EXPECT_NEAR(w.n, 120.0 * 333.0, 2.0);
  EXPECT_NEAR(q.windows[0].mean_t_s, 125.0, 0.01);
  // Known property of the window-mean method: c comes back too large by a * W^2 / 12.
  const double offset = a * 120.0 * 120.0 / 12.0;
  EXPECT_NEAR(q.a, a, 1e-8);
  EXPECT_NEAR(q.b, b, 5e-6);
  EXPECT_NEAR(q.c - c, offset, 2e-3);
  const double err = MaxDriftError(q, a, b, c);
  EXPECT_LT(err, offset + 3e-3);
  std::printf("[bias] integer cycles: max |B - q| = %.4f mG (a W^2/12 = %.4f mG)\n", err, offset);
}

TEST(Bias, NonIntegerCyclesErrorIsBoundedByAmplitudeTimesPeriod) {
  const double a = 2e-5, b = -0.01, c = 3.0, amp = 300.0, period = 0.175;  // 685.7 cycles
  const DriftSeries s = MakeDrift(a, b, c, amp, period, 333.0, 60.0, 430.0);
  const BiasQuadratic q = FitBiasQuadratic(s.t_s, s.v, ReportWindows());
  // Each B_j is off by at most amp * period / (pi W); the quadratic through three equispaced
  // means amplifies that by at most the Lebesgue constant 3.5 on [65, 425).
  const double per_window = amp * period / (kPi * 120.0);
  const double offset = a * 120.0 * 120.0 / 12.0;
  for (const auto& w : q.windows) {
    const double exact_mean = (a * w.mean_t_s + b) * w.mean_t_s + c + offset;
    EXPECT_LT(std::abs(w.mean_value - exact_mean), per_window + 1e-3);
  }
  const double err = MaxDriftError(q, a, b, c);
  EXPECT_LT(err, 3.5 * per_window + offset + 1e-3);
  std::printf("[bias] 685.7 cycles per window: max |B - q| = %.4f mG (bound %.4f mG)\n", err,
              3.5 * per_window + offset);
}

TEST(Bias, EveryOtherSampleMaskAndErrors) {
  const DriftSeries s = MakeDrift(2e-5, -0.01, 3.0, 300.0, 120.0 / 686.0, 333.0, 60.0, 430.0);
  BiasOptions every_other = ReportWindows();
  every_other.decimation = 2;
  const BiasQuadratic full = FitBiasQuadratic(s.t_s, s.v, ReportWindows());
  const BiasQuadratic half = FitBiasQuadratic(s.t_s, s.v, every_other);
  for (size_t j = 0; j < 3; ++j) {
    EXPECT_NEAR(half.windows[j].n, full.windows[j].n / 2.0, 1.0);
    EXPECT_NEAR(half.windows[j].mean_value, full.windows[j].mean_value, 0.05);
  }
  // A flagged spike is skipped.
  std::vector<double> spiked = s.v;
  std::vector<uint8_t> mask(s.v.size(), 0);
  spiked[20000] = 1e6;
  mask[20000] = 1;
  const BiasQuadratic masked = FitBiasQuadratic(s.t_s, spiked, ReportWindows(), mask);
  // (sample 20000 is at t = 120 s, in the first window; B(t_1) moves by 1e6 / n without the mask)
  EXPECT_NEAR(masked(125.0), full(125.0), 0.05);
  EXPECT_GT(std::abs(FitBiasQuadratic(s.t_s, spiked, ReportWindows())(125.0) - full(125.0)), 10.0);
  // A window outside the series.
  BiasOptions late = ReportWindows();
  late.windows.push_back({500, 600});
  EXPECT_THROW(FitBiasQuadratic(s.t_s, s.v, late), InputError);
  BiasOptions bad = ReportWindows();
  bad.decimation = 0;
  EXPECT_THROW(FitBiasQuadratic(s.t_s, s.v, bad), InputError);
}

TEST(Bias, FewerWindowsLowerTheDegreeAndDuplicateTimesFail) {
  std::vector<BiasWindowMean> two(2);
  two[0].mean_t_s = 100.0;
  two[0].mean_value = 1.0;
  two[1].mean_t_s = 200.0;
  two[1].mean_value = 3.0;
  const BiasQuadratic line = BiasQuadraticFromMeans(two);
  EXPECT_EQ(line.degree, 1);
  EXPECT_NEAR(line(150.0), 2.0, 1e-12);
  EXPECT_NEAR(line.a, 0.0, 1e-15);
  std::vector<BiasWindowMean> dup = {two[0], two[0], two[1]};
  EXPECT_THROW(BiasQuadraticFromMeans(dup), ComputationError);
  // Three points: the interpolating quadratic.
  std::vector<BiasWindowMean> three = {two[0], two[1], two[1]};
  three[2].mean_t_s = 400.0;
  three[2].mean_value = -2.0;
  const BiasQuadratic q = BiasQuadraticFromMeans(three);
  for (const auto& m : three) EXPECT_NEAR(q(m.mean_t_s), m.mean_value, 1e-10);
}

// ---- Phase shifting ----

// H_u must equal H . axis for random fields (body components).
void ExpectShiftMeasuresAlong(const PhaseShift& ps, const Mounting& y, const Mounting& z,
                              const Eigen::Vector3d& axis_B) {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 300.0);
  std::vector<double> hy, hz, truth;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d h_B(g(rng), g(rng), g(rng));
    hy.push_back(h_B.dot(y.AxisB()));
    hz.push_back(h_B.dot(z.AxisB()));
    truth.push_back(h_B.dot(axis_B));
  }
  const std::vector<double> u = PhaseShiftedChannel(ps, hy, hz);
  for (size_t i = 0; i < u.size(); ++i) EXPECT_NEAR(u[i], truth[i], 1e-9) << i;
}

TEST(PhaseShift, A09MountingsGiveChi135AndTheSensorComponent) {
  const Mounting y = Mount(90, 225), z = Mount(90, 315), sensor = Mount(90, 0);
  const PhaseShift ps = PhaseShiftFromMountings(y, z, sensor);
  EXPECT_NEAR(RadToDeg(ps.chi_rad), 135.0, 1e-10);
  EXPECT_NEAR(ps.coef_y, std::cos(ps.chi_rad), 1e-12);
  EXPECT_NEAR(ps.coef_z, std::sin(ps.chi_rad), 1e-12);
  EXPECT_NEAR(ps.sensor_out_of_plane_rad, 0.0, 1e-7);
  EXPECT_NEAR(ps.y_z_nonorthogonality_rad, 0.0, 1e-12);
  EXPECT_NEAR((ps.u_axis_B - sensor.AxisB()).norm(), 0.0, 1e-12);
  ExpectShiftMeasuresAlong(ps, y, z, sensor.AxisB());
}

TEST(PhaseShift, FromTheFlightConfig) {
  const FlightConfig config = LoadFlightConfig(kConfigPath);
  const PhaseShift ps =
      PhaseShiftFromMountings(config.instruments.magnetometer_y, config.instruments.magnetometer_z,
                              config.instruments.lunar_sensor);
  EXPECT_NEAR(RadToDeg(ps.chi_rad), 135.0, 1e-9);
}

TEST(PhaseShift, SignFollowsTheMountingsNotAConstant) {
  // Z on the other side (mu 135): Y -> Z is now the other way round, chi = -135 deg.
  const Mounting y = Mount(90, 225), z = Mount(90, 135), sensor = Mount(90, 0);
  const PhaseShift ps = PhaseShiftFromMountings(y, z, sensor);
  EXPECT_NEAR(RadToDeg(ps.chi_rad), -135.0, 1e-10);
  ExpectShiftMeasuresAlong(ps, y, z, sensor.AxisB());
  // Sensor 30 deg from Y toward Z.
  const PhaseShift ps30 = PhaseShiftFromMountings(Mount(90, 10), Mount(90, 100), Mount(90, 40));
  EXPECT_NEAR(RadToDeg(ps30.chi_rad), 30.0, 1e-10);
}

TEST(PhaseShift, NonOrthogonalPairAndTiltedSensor) {
  // Y and Z 75 deg apart: exact coefficients still give the sensor component.
  const Mounting y = Mount(90, 225), z = Mount(90, 300), sensor = Mount(90, 0);
  const PhaseShift ps = PhaseShiftFromMountings(y, z, sensor);
  EXPECT_NEAR(RadToDeg(ps.y_z_nonorthogonality_rad), 15.0, 1e-9);
  EXPECT_NEAR(RadToDeg(ps.chi_rad), 135.0, 1e-9);
  ExpectShiftMeasuresAlong(ps, y, z, sensor.AxisB());
  // Sensor tilted 10 deg toward the nose: H_u is the component along its projection.
  const PhaseShift tilted = PhaseShiftFromMountings(Mount(90, 225), Mount(90, 315), Mount(80, 0));
  EXPECT_NEAR(RadToDeg(tilted.sensor_out_of_plane_rad), 10.0, 1e-9);
  ExpectShiftMeasuresAlong(tilted, Mount(90, 225), Mount(90, 315), Eigen::Vector3d(0, 1, 0));
  // Degenerate geometry.
  EXPECT_THROW(PhaseShiftFromMountings(Mount(90, 225), Mount(90, 45), sensor), InputError);
  EXPECT_THROW(PhaseShiftFromMountings(Mount(90, 225), Mount(90, 315), Mount(0, 0)), InputError);
  EXPECT_THROW(PhaseShiftedChannel(ps, {1.0}, {1.0, 2.0}), InputError);
}

// ---- The chain ----

TEST(Preprocess, ChainRecoversTheBiasOfTheShiftedChannel) {
  FlightConfig config = LoadFlightConfig(kConfigPath);
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  // Field in body components: a spinning lateral field and a constant axial one; H_y and H_z
  // carry drifts; the sensor component of the drift is the expected bias of H_u.
  const double period = 120.0 / 686.0;
  const Eigen::Vector3d y_B = config.instruments.magnetometer_y.AxisB();
  const Eigen::Vector3d z_B = config.instruments.magnetometer_z.AxisB();
  const Eigen::Vector3d s_B = config.instruments.lunar_sensor.AxisB();
  const Eigen::Vector3d d0_B(0.0, 4.0, -6.0), d1_B(0.0, -0.02, 0.01);  // drift [mG], [mG/s]
  MagnetometerSamples s;
  for (double t = 60.0; t < 430.0; t += 1.0 / 53.0) {
    const double ph = 2.0 * kPi * t / period;
    const Eigen::Vector3d h_B =
        Eigen::Vector3d(250.0, 300.0 * std::cos(ph), 300.0 * std::sin(ph)) + d0_B + d1_B * t;
    s.t_s.push_back(t);
    s.x_v.push_back(curve.VoltsFromField(h_B(0)));
    s.y_v.push_back(curve.VoltsFromField(h_B.dot(y_B)));
    s.z_v.push_back(curve.VoltsFromField(h_B.dot(z_B)));
  }
  s.x_v[100] = 4.95;  // one telemetry spike beyond the table
  const PreprocessedMagnetometer p =
      PreprocessMagnetometer(s, config, DefaultPreprocessOptions(config));
  EXPECT_EQ(p.calibrated.any_out_of_range_count, 1u);
  EXPECT_EQ(p.calibrated.x.out_of_range[100], 1);
  EXPECT_NEAR(RadToDeg(p.phase_shift.chi_rad), 135.0, 1e-9);
  for (double t : {70.0, 245.0, 420.0}) {
    EXPECT_NEAR(p.bias_u(t), (d0_B + d1_B * t).dot(s_B), 0.3) << t;
    EXPECT_NEAR(p.bias_x(t), 250.0, 0.3) << t;  // the spike was skipped
  }
  // With an LSQMAG correction the corrected channels are used.
  PreprocessOptions o = DefaultPreprocessOptions(config);
  o.correction = LsqmagCorrection{Eigen::Vector3d(1.0, 2.0, 2.0), Eigen::Vector3d(1.0, 0.0, 0.0)};
  const PreprocessedMagnetometer pc = PreprocessMagnetometer(s, config, o);
  EXPECT_NEAR(pc.bias_x(245.0), 251.0, 0.3);
  EXPECT_NEAR(pc.bias_u(245.0), 2.0 * p.bias_u(245.0), 0.1);
}

}  // namespace
}  // namespace spinaxis
