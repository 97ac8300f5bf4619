// \brief Tests of the magnetometer chain (models/magnetometer_model.h): mounting, Eq. (2.5-1), drift,
// motor line (frequency, drift, no spin modulation), vendor curve, quantisation, noise, jitter, seeds.
#include "models/magnetometer_model.h"

#include <cmath>
#include <complex>
#include <random>
#include <vector>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "models/errors.h"

namespace spinaxis {
namespace {

MagnetometerParams BodyAlignedParams() {
  MagnetometerParams p;
  p.lambda_rad = {0.0, kPi / 2, kPi / 2};
  p.mu_rad = {0.0, 0.0, kPi / 2};
  return p;
}

MagnetometerNoise NoNoise() {
  MagnetometerNoise n;
  n.white_noise_sigma_V = 0.0;
  n.word.bits = 0;
  return n;
}

// Amplitude of the line at f_hz in a uniformly sampled series (single-sided DFT, 2|X|/N).
double LineAmplitude(const std::vector<double>& x, double rate_hz, double f_hz) {
  std::complex<double> sum(0.0, 0.0);
  for (std::size_t n = 0; n < x.size(); ++n) {
    sum += x[n] * std::polar(1.0, -2.0 * kPi * f_hz * static_cast<double>(n) / rate_hz);
  }
  return 2.0 * std::abs(sum) / static_cast<double>(x.size());
}

TEST(MagnetometerModel, ZeroParametersAndBodyAxesGiveTheTrueField) {
  const MagnetometerParams p = BodyAlignedParams();
  const Eigen::Vector3d field_B_mG(312.5, -201.0, 87.25);
  const Eigen::Vector3d m = MagnetometerFieldMg(p, field_B_mG, 17.0);
  EXPECT_NEAR((m - field_B_mG).norm(), 0.0, 1e-12);
}

TEST(MagnetometerModel, Figure1MountingRotatesTheLateralPairBy225And315Degrees) {
  const MagnetometerParams p;  // default: report Figure 1
  const Eigen::Vector3d field_B_mG(100.0, 200.0, -50.0);
  const Eigen::Vector3d m = MagnetometerFieldMg(p, field_B_mG, 0.0);
  const double r = std::sqrt(0.5);
  EXPECT_NEAR(m(0), 100.0, 1e-12);
  EXPECT_NEAR(m(1), -r * 200.0 - r * (-50.0), 1e-12);  // (0, cos 225, sin 225) . f
  EXPECT_NEAR(m(2), r * 200.0 - r * (-50.0), 1e-12);   // (0, cos 315, sin 315) . f
  // The triad is right-handed and orthogonal.
  const Eigen::Matrix3d axes_B = MagnetometerAxesB(p);
  EXPECT_NEAR(axes_B.determinant(), 1.0, 1e-12);
  EXPECT_NEAR((axes_B * axes_B.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
}

TEST(MagnetometerModel, Eq2_5_1ComponentsWrittenOut) {
  MagnetometerParams p = BodyAlignedParams();
  const double b[9] = {0.02, -0.01, 0.005, 0.003, -0.04, 0.01, -0.002, 0.006, 0.03};
  p.induced << b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8];
  p.permanent_mG << 12.0, -7.5, 3.25;
  const double Xt = 250.0, Yt = -120.0, Zt = 410.0;
  const Eigen::Vector3d m = MagnetometerFieldMg(p, Eigen::Vector3d(Xt, Yt, Zt), 5.0);
  EXPECT_NEAR(m(0), Xt + b[0] * Xt + b[1] * Yt + b[2] * Zt + 12.0, 1e-12);
  EXPECT_NEAR(m(1), Yt + b[3] * Xt + b[4] * Yt + b[5] * Zt - 7.5, 1e-12);
  EXPECT_NEAR(m(2), Zt + b[6] * Xt + b[7] * Yt + b[8] * Zt + 3.25, 1e-12);
}

TEST(MagnetometerModel, NonOrthogonalAxesProjectTheField) {
  MagnetometerParams p = BodyAlignedParams();
  p.lambda_rad[1] = DegToRad(88.0);  // y axis tilted 2 deg toward the nose
  const Eigen::Vector3d field_B_mG(400.0, 0.0, 0.0);
  const Eigen::Vector3d m = MagnetometerFieldMg(p, field_B_mG, 0.0);
  EXPECT_NEAR(m(1), 400.0 * std::sin(DegToRad(2.0)), 1e-10);
}

TEST(MagnetometerModel, QuadraticBiasDrift) {
  MagnetometerParams p = BodyAlignedParams();
  p.bias.t_ref_s = 100.0;
  p.bias.c0_mG << 1.0, 2.0, 3.0;
  p.bias.c1_mG_per_s << 0.01, -0.02, 0.0;
  p.bias.c2_mG_per_s2 << 1e-4, 0.0, -2e-4;
  const Eigen::Vector3d m = MagnetometerFieldMg(p, Eigen::Vector3d(Eigen::Vector3d::Zero()), 150.0);
  EXPECT_NEAR(m(0), 1.0 + 0.01 * 50.0 + 1e-4 * 2500.0, 1e-12);
  EXPECT_NEAR(m(1), 2.0 - 0.02 * 50.0, 1e-12);
  EXPECT_NEAR(m(2), 3.0 - 2e-4 * 2500.0, 1e-12);
}

TEST(MagnetometerModel, MotorLineAtTheMotorFrequencyAndNotModulatedBySpin) {
  MagnetometerParams p = MagnetometerParams::A09209_1();
  p.motor.phase_rad << 0.3, -1.1, 2.0;
  const double rate_hz = 333.0, f_spin_hz = 5.5;
  const int n = 666;  // 2 s: 100 motor cycles, 11 spin cycles, no leakage
  std::vector<std::vector<double>> series(3);
  for (int k = 0; k < n; ++k) {
    const double t = k / rate_hz;
    // A lateral field turning with the spin plus an axial field: the vehicle's own signal.
    const Eigen::Vector3d field_B_mG(300.0, 250.0 * std::cos(2 * kPi * f_spin_hz * t),
                                     -250.0 * std::sin(2 * kPi * f_spin_hz * t));
    const Eigen::Vector3d m = MagnetometerFieldMg(p, field_B_mG, t);
    for (int i = 0; i < 3; ++i) series[i].push_back(m(i));
  }
  const double expected[3] = {26.88, 35.28, 72.0};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(LineAmplitude(series[i], rate_hz, 50.0), expected[i], 1e-9) << "axis " << i;
    // No sidebands at f_motor +- f_spin: the spin does not modulate the motor line.
    EXPECT_LT(LineAmplitude(series[i], rate_hz, 50.0 - f_spin_hz), 1e-9) << "axis " << i;
    EXPECT_LT(LineAmplitude(series[i], rate_hz, 50.0 + f_spin_hz), 1e-9) << "axis " << i;
    EXPECT_LT(LineAmplitude(series[i], rate_hz, 45.0), 1e-9) << "axis " << i;
  }
  // The spin line is on the lateral axes only.
  EXPECT_NEAR(LineAmplitude(series[1], rate_hz, f_spin_hz), 250.0, 1e-9);
  EXPECT_LT(LineAmplitude(series[0], rate_hz, f_spin_hz), 1e-9);
}

TEST(MagnetometerModel, DriftingMotorPhaseIsTheIntegralOfTheFrequency) {
  MotorInterference motor;
  motor.frequency_hz = 50.0;
  motor.frequency_rate_hz_per_s = -0.02;
  motor.wobble_amplitude_hz = 0.7;
  motor.wobble_period_s = 13.0;
  motor.wobble_phase_rad = 0.4;
  motor.t_ref_s = 60.0;
  // Independent: Simpson integration of the instantaneous frequency from t_ref to t.
  const double t_end = 85.0;
  const int steps = 20000;
  const double h = (t_end - motor.t_ref_s) / steps;
  double integral = 0.0;
  for (int k = 0; k <= steps; ++k) {
    const double w = (k == 0 || k == steps) ? 1.0 : (k % 2 ? 4.0 : 2.0);
    integral += w * MotorFrequencyHz(motor, motor.t_ref_s + k * h);
  }
  integral *= h / 3.0;
  EXPECT_NEAR(MotorPhaseRad(motor, t_end), 2 * kPi * integral, 1e-8);
  EXPECT_NEAR(MotorPhaseRad(motor, motor.t_ref_s), 0.0, 1e-12);
  // And its time derivative (autodiff) is 2 pi f_motor.
  using Jet = ceres::Jet<double, 1>;
  const MotorInterferenceT<Jet> motor_jet = [&] {
    MagnetometerParams p;
    p.motor = motor;
    return p.Cast<Jet>().motor;
  }();
  for (double t : {0.0, 61.0, 77.7, 200.0}) {
    const Jet phase = MotorPhaseRad(motor_jet, Jet(t, 0));
    EXPECT_NEAR(phase.v[0], 2 * kPi * MotorFrequencyHz(motor, t), 1e-9) << t;
  }
}

TEST(MagnetometerModel, VoltsGoThroughTheVendorCurveAndFlagSaturation) {
  const MagnetometerModel model(BodyAlignedParams(), NoNoise());
  const VendorCurve fig19 = VendorCurve::Figure19();
  std::array<bool, 3> saturated = {true, true, true};
  const Eigen::Vector3d v = model.Volts(Eigen::Vector3d(100.0, -350.0, 0.0), 0.0, &saturated);
  EXPECT_NEAR(v(0), 2.80, 1e-12);
  EXPECT_NEAR(v(1), 1.00, 1e-12);
  EXPECT_NEAR(v(2), 2.40, 1e-12);
  EXPECT_FALSE(saturated[0] || saturated[1] || saturated[2]);
  const Eigen::Vector3d clipped = model.Volts(Eigen::Vector3d(700.0, 10.0, -650.0), 0.0, &saturated);
  EXPECT_TRUE(saturated[0]);
  EXPECT_FALSE(saturated[1]);
  EXPECT_TRUE(saturated[2]);
  EXPECT_EQ(clipped(0), 4.80);
  EXPECT_EQ(clipped(2), 0.02);
  EXPECT_NEAR(clipped(1), fig19.VoltsFromField(10.0), 1e-15);
}

TEST(MagnetometerModel, JetDerivativesOfVoltsWithRespectToCalibration) {
  using Jet = ceres::Jet<double, 3>;
  MagnetometerParams p = BodyAlignedParams();
  p.induced(0, 1) = 0.01;
  p.permanent_mG << 5.0, -3.0, 1.0;
  const std::array<VendorCurve, 3> curves = {VendorCurve::Figure19(), VendorCurve::Figure19(),
                                             VendorCurve::Figure19()};
  const Eigen::Vector3d field_B_mG(210.0, -140.0, 330.0);
  const double t = 3.0;
  MagnetometerParamsT<Jet> pj = p.Cast<Jet>();
  pj.induced(0, 1).v[0] = 1.0;      // d/d b2
  pj.permanent_mG(0).v[1] = 1.0;    // d/d X_perm
  pj.lambda_rad[0].v[2] = 1.0;      // d/d lambda_x
  const Eigen::Matrix<Jet, 3, 1> vj =
      MagnetometerVolts(pj, curves, field_B_mG.cast<Jet>().eval(), Jet(t));
  auto volts_x = [&](const MagnetometerParams& q) {
    return MagnetometerVolts(q, curves, field_B_mG, t)(0);
  };
  const double step = 1e-6;
  MagnetometerParams plus = p, minus = p;
  plus.induced(0, 1) += step;
  minus.induced(0, 1) -= step;
  EXPECT_NEAR(vj(0).v[0], (volts_x(plus) - volts_x(minus)) / (2 * step), 1e-7);
  plus = p;
  minus = p;
  plus.permanent_mG(0) += step;
  minus.permanent_mG(0) -= step;
  EXPECT_NEAR(vj(0).v[1], (volts_x(plus) - volts_x(minus)) / (2 * step), 1e-9);
  plus = p;
  minus = p;
  plus.lambda_rad[0] += step;
  minus.lambda_rad[0] -= step;
  EXPECT_NEAR(vj(0).v[2], (volts_x(plus) - volts_x(minus)) / (2 * step), 1e-6);
  // Analytic: dV/db2 = slope * Yt.
  const double m_x = MagnetometerFieldMg(p, field_B_mG, t)(0);
  EXPECT_NEAR(vj(0).v[0], curves[0].SlopeVoltsPerMg(m_x) * field_B_mG(1), 1e-12);
}

TEST(MagnetometerModel, QuantisationStepIsRangeOverTwoToTheBits) {
  TelemetryWord word;  // 10 bits over 0-5 V
  EXPECT_DOUBLE_EQ(word.StepV(), 5.0 / 1024.0);
  EXPECT_EQ(Quantise(0.0, word).code, 0);
  EXPECT_EQ(Quantise(5.0, word).code, 1023);
  EXPECT_FALSE(Quantise(5.0, word).clipped);
  EXPECT_TRUE(Quantise(5.2, word).clipped);
  EXPECT_EQ(Quantise(5.2, word).code, 1023);
  EXPECT_TRUE(Quantise(-0.1, word).clipped);
  EXPECT_EQ(Quantise(2.4, word).code, 491);  // floor(2.4 / 0.0048828125) = floor(491.52)
  EXPECT_NEAR(Quantise(2.4, word).volts_V, 491.5 * 5.0 / 1024.0, 1e-15);
  // A fine ramp: every level is a multiple of the step away from the first, errors within q/2.
  const double q = word.StepV();
  double worst = 0.0;
  for (double v = 0.001; v < 4.999; v += 0.000731) {
    const QuantisedVolts out = Quantise(v, word);
    worst = std::max(worst, std::abs(out.volts_V - v));
    const double levels = (out.volts_V - 0.5 * q) / q;
    EXPECT_NEAR(levels, std::round(levels), 1e-9);
  }
  EXPECT_LE(worst, 0.5 * q + 1e-15);
  EXPECT_GT(worst, 0.45 * q);
  TelemetryWord eight{8, -1.0, 1.0};
  EXPECT_DOUBLE_EQ(eight.StepV(), 2.0 / 256.0);
}

TEST(MagnetometerModel, SamplesAreDeterministicForASeed) {
  MagnetometerNoise noise;
  noise.white_noise_sigma_V = 0.01;
  noise.jitter_sigma_s = 1e-4;
  const MagnetometerModel model(MagnetometerParams::A09209_1(), noise);
  const FieldBodyFunction field = [](double t) {
    return Eigen::Vector3d(300.0, 250.0 * std::cos(35.9 * t), -250.0 * std::sin(35.9 * t));
  };
  std::mt19937_64 rng_a(42), rng_b(42), rng_c(43);
  const auto a = model.SampleSeries(field, 10.0, 200, rng_a);
  const auto b = model.SampleSeries(field, 10.0, 200, rng_b);
  const auto c = model.SampleSeries(field, 10.0, 200, rng_c);
  ASSERT_EQ(a.size(), 200u);
  int differing = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].t_actual_s, b[k].t_actual_s);
    EXPECT_EQ(a[k].volts_V, b[k].volts_V);
    EXPECT_EQ(a[k].code, b[k].code);
    EXPECT_NEAR(a[k].t_nominal_s, 10.0 + k / 333.0, 1e-12);
    if (a[k].code != c[k].code) ++differing;
  }
  EXPECT_GT(differing, 100);  // another seed gives another noise realisation
}

TEST(MagnetometerModel, NoiseAndJitterHaveTheirSigmas) {
  MagnetometerNoise noise;
  noise.white_noise_sigma_V = 0.01;
  noise.word.bits = 0;
  noise.jitter_sigma_s = 2e-4;
  const MagnetometerModel model(BodyAlignedParams(), noise);
  std::vector<double> asked_times;
  const FieldBodyFunction field = [&](double t) {
    asked_times.push_back(t);
    return Eigen::Vector3d(100.0 * t, 0.0, 0.0);
  };
  std::mt19937_64 rng(7);
  const auto s = model.SampleSeries(field, 0.0, 4000, rng);
  double sum_dv2 = 0.0, sum_dt2 = 0.0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(asked_times[k], s[k].t_actual_s);  // the field is taken at the actual time
    EXPECT_NEAR(s[k].field_mG(0), 100.0 * s[k].t_actual_s, 1e-9);
    const double dv = s[k].volts_V(1) - s[k].clean_V(1);
    const double dt = s[k].t_actual_s - s[k].t_nominal_s;
    sum_dv2 += dv * dv;
    sum_dt2 += dt * dt;
  }
  EXPECT_NEAR(std::sqrt(sum_dv2 / s.size()), 0.01, 0.0006);
  EXPECT_NEAR(std::sqrt(sum_dt2 / s.size()), 2e-4, 1.2e-5);
}

TEST(MagnetometerModel, QuantisedSamplesSitOnTheTelemetryGrid) {
  MagnetometerNoise noise;  // 10 bits, 0-5 V
  noise.white_noise_sigma_V = 0.0;
  const MagnetometerModel model(BodyAlignedParams(), noise);
  std::mt19937_64 rng(1);
  const auto s = model.Sample([](double) { return Eigen::Vector3d(123.0, -456.0, 700.0); }, 1.0, rng);
  const double q = 5.0 / 1024.0;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(s.volts_V(i), (s.code[i] + 0.5) * q, 1e-12);
    EXPECT_LE(std::abs(s.volts_V(i) - s.clean_V(i)), 0.5 * q + 1e-15);
  }
  EXPECT_TRUE(s.sensor_saturated[2]);
  EXPECT_FALSE(s.sensor_saturated[0]);
  EXPECT_FALSE(s.telemetry_clipped[2]);  // 4.80 V is inside 0-5 V
}

TEST(MagnetometerModel, CheckRejectsBadParameters) {
  {
    MagnetometerParams p;
    p.lambda_rad[1] = 4.0;
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p = BodyAlignedParams();
    p.mu_rad[2] = 0.0;  // z coincides with y: coplanar triad
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.induced(2, 0) = 1.5;
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.induced(0, 0) = -1.0;  // I + B singular
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.motor.amplitude_mG(0) = -1.0;
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.motor.frequency_hz = 0.0;
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.motor.wobble_amplitude_hz = 60.0;
    EXPECT_THROW(p.Check(), InputError);
  }
  {
    MagnetometerParams p;
    p.bias.c1_mG_per_s(2) = std::nan("");
    EXPECT_THROW(p.Check(), InputError);
  }
  MagnetometerNoise n;
  n.word.bits = 30;
  EXPECT_THROW(n.Check(), InputError);
  n = MagnetometerNoise();
  n.jitter_sigma_s = 0.01;  // more than a quarter of 1/333 s
  EXPECT_THROW(n.Check(), InputError);
  n = MagnetometerNoise();
  n.word.max_V = -1.0;
  EXPECT_THROW(n.Check(), InputError);
  n = MagnetometerNoise();
  n.white_noise_sigma_V = -0.1;
  EXPECT_THROW(MagnetometerModel(MagnetometerParams(), n), InputError);
  EXPECT_NO_THROW(MagnetometerParams::A09209_1().Check());
  EXPECT_NO_THROW(MagnetometerNoise().Check());
}

}  // namespace
}  // namespace spinaxis
