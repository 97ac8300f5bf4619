// \brief Tests of the photometers (models/photometer.h): response, intensity, seeded series, and the
// peak reader giving the photometer's tilt at the right times.
#include "models/photometer.h"

#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "models/errors.h"
#include "models/lunar_sensor.h"

namespace spinaxis {
namespace {

const double kSpinRate = 2057.0 * kDegToRad;  // [rad/s]
const double kSpinPeriod = 2.0 * kPi / kSpinRate;

Eigen::Matrix3d RotX(double a) { return RotationAbout<double>(Eigen::Vector3d::UnitX(), a); }

TEST(Photometer, ResponsePeaksOnAxisHalvesAtHalfTheFwhmAndStopsAtTheCutoff) {
  const Photometer ph;  // FWHM 5 deg, cutoff 10 deg
  EXPECT_DOUBLE_EQ(ph.Response(0.0), 1.0);
  EXPECT_NEAR(ph.Response(DegToRad(2.5)), 0.5, 1e-4);  // lowered Gaussian: 0.5 - 8e-6
  EXPECT_NEAR(ph.Response(DegToRad(-2.5)), ph.Response(DegToRad(2.5)), 1e-15);
  EXPECT_EQ(ph.Response(DegToRad(10.0)), 0.0);
  EXPECT_EQ(ph.Response(DegToRad(30.0)), 0.0);
  EXPECT_LT(ph.Response(DegToRad(9.999)), 1e-7);  // continuous at the cutoff (slope 2e-3 per rad there)
  double previous = 2.0;
  for (double deg = 0.0; deg < 10.0; deg += 0.01) {
    const double r = ph.Response(DegToRad(deg));
    EXPECT_LT(r, previous);
    EXPECT_GE(r, 0.0);
    previous = r;
  }
}

TEST(Photometer, IntensityIsBackgroundPlusBrightnessTimesResponse) {
  PhotometerParams p = PhotometerParams::A09209_1_2600A();  // lambda 80 deg, mu 0
  p.background = 0.2;
  p.brightness = 3.0;
  const Photometer ph(p);
  EXPECT_NEAR(ph.Intensity(ph.AxisB()), 3.2, 1e-12);
  EXPECT_NEAR(ph.Intensity(Eigen::Vector3d(0.0, 1.0, 0.0)), 0.2 + 3.0 * ph.Response(DegToRad(10.0)), 1e-12);
  // 2 deg off axis toward the nose: the Moon at 12 deg above the y-z plane.
  const Eigen::Vector3d moon_B(std::sin(DegToRad(12.0)), std::cos(DegToRad(12.0)), 0.0);
  EXPECT_NEAR(RadToDeg(ph.OffAxisAngleRad(moon_B * 3.0)), 2.0, 1e-10);
  EXPECT_NEAR(ph.Intensity(moon_B), 0.2 + 3.0 * ph.Response(DegToRad(2.0)), 1e-12);
}

TEST(Photometer, TiltTowardTheNoseOfTheA09209Photometers) {
  const LunarSensorParams lunar;  // lambda 90, mu 0
  EXPECT_NEAR(RadToDeg(PhotometerTiltTowardNoseRad(PhotometerParams::A09209_1_2750A(), lunar)), 5.0, 1e-12);
  EXPECT_NEAR(RadToDeg(PhotometerTiltTowardNoseRad(PhotometerParams::A09209_1_2600A(), lunar)), 10.0, 1e-12);
  PhotometerParams elsewhere = PhotometerParams::A09209_1_2750A();
  elsewhere.mu_rad = DegToRad(45.0);
  EXPECT_THROW(PhotometerTiltTowardNoseRad(elsewhere, lunar), InputError);
  const PhotometerPeakOptions options;
  EXPECT_NEAR(RadToDeg(options.sigma_angle_rad), 4.0 / std::sqrt(3.0), 1e-12);  // 2.31 deg
  EXPECT_NEAR(options.sigma_t_s, 0.5 / std::sqrt(3.0), 1e-12);
}

TEST(Photometer, EveryPulseReadsTheTiltAtTheLunarReadoutTime) {
  // Pure spin, the Moon 5 deg toward the nose from the body y-z plane: the 2750 A photometer
  // (tilted 5 deg) looks straight at it once per spin, when the lunar sensor reads out.
  const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(DegToRad(75.0), DegToRad(240.0), 0.0);
  const AttitudeFunction attitude = [&](double t) -> Eigen::Matrix3d { return R0 * RotX(kSpinRate * t); };
  const Eigen::Vector3d moon_B0(std::sin(DegToRad(5.0)), 0.0, std::cos(DegToRad(5.0)));
  const Eigen::Vector3d moon_N = NeuFromBody(R0, moon_B0);
  const DirectionNeuFunction moon = [&](double) { return moon_N; };

  const LunarSensor sensor;
  LunarEventOptions event_options;
  event_options.spin_period_s = kSpinPeriod;
  // Noise-free the parabola finds the pulse centre to a small fraction of the 50 us sample; with
  // 1% noise the flat top of a 2.4 ms pulse lets it wander by ~0.1 ms (still << sigma_t = 0.29 s).
  for (const auto& [noise, tolerance_s] : {std::pair{0.0, 5e-6}, std::pair{0.01, 3e-4}}) {
    PhotometerParams p = PhotometerParams::A09209_1_2750A();
    p.sample_rate_hz = 20000.0;
    p.noise_sigma = noise;
    const Photometer ph(p);
    std::mt19937_64 rng(3);
    const double t0 = 10.0;
    const std::size_t count = 20000;  // 1 s
    const std::vector<double> series = ph.SampleSeries(attitude, moon, t0, count, rng);
    std::vector<double> t(count);
    for (std::size_t k = 0; k < count; ++k) t[k] = t0 + k / p.sample_rate_hz;

    PhotometerPeakOptions options;
    options.threshold = 0.6;
    options.min_separation_s = 0.02;  // well under a spin period: one peak per pulse
    options.tilt_toward_nose_rad = PhotometerTiltTowardNoseRad(p, LunarSensorParams());
    const auto peaks = ReadPhotometerPeaks(t, series, options);
    const auto readouts = sensor.FindReadouts(attitude, moon, t.front(), t.back(), event_options);
    ASSERT_GE(readouts.size(), 5u);
    ASSERT_EQ(peaks.size(), readouts.size()) << "noise " << noise;
    for (std::size_t k = 0; k < peaks.size(); ++k) {
      EXPECT_NEAR(RadToDeg(peaks[k].angle_rad), 5.0, 1e-12);
      EXPECT_NEAR(RadToDeg(readouts[k].angle_rad), 5.0, 1e-9);  // the truth the reading stands for
      EXPECT_NEAR(peaks[k].t_s, readouts[k].t_s, tolerance_s) << k << " noise " << noise;
      EXPECT_GT(peaks[k].peak_intensity, 1.0);
    }
  }
  // The 2600 A photometer, 5 deg away from the Moon at best, stays under the threshold.
  const Photometer ph10(PhotometerParams::A09209_1_2600A());
  EXPECT_LT(ph10.Intensity(moon_B0), 0.6 - 0.1);
}

TEST(Photometer, AWholePassReadsTheTiltWithinFourDegrees) {
  // The axis tilts slowly so that the Moon's angle from the sensor centre line goes from -3 to +13 deg
  // in 2 s; with min_separation over a spin period the pass through the 5 deg photometer is one peak.
  const Eigen::Matrix3d R0 = RotationNedFromAxisRoll(DegToRad(75.0), DegToRad(240.0), 0.0);
  const double rate = DegToRad(8.0);  // [rad/s] of the Moon's angle
  const AttitudeFunction attitude = [&](double t) -> Eigen::Matrix3d {
    // Nod about body +z' of the unrotated frame, then spin.
    return R0 * RotationAbout<double>(Eigen::Vector3d::UnitZ(), -rate * (t - 1.0)) * RotX(kSpinRate * t);
  };
  const Eigen::Vector3d moon_N = NeuFromBody(R0, Eigen::Vector3d(std::sin(DegToRad(5.0)), std::cos(DegToRad(5.0)), 0.0));
  const DirectionNeuFunction moon = [&](double) { return moon_N; };
  PhotometerParams p = PhotometerParams::A09209_1_2750A();
  p.sample_rate_hz = 10000.0;
  const Photometer ph(p);
  std::mt19937_64 rng(11);
  const std::size_t count = 20000;
  const std::vector<double> series = ph.SampleSeries(attitude, moon, 0.0, count, rng);
  std::vector<double> t(count);
  for (std::size_t k = 0; k < count; ++k) t[k] = k / p.sample_rate_hz;

  PhotometerPeakOptions options;
  options.threshold = 0.3;
  options.min_separation_s = 0.5;  // longer than a spin: one peak per pass
  options.tilt_toward_nose_rad = DegToRad(5.0);
  const auto peaks = ReadPhotometerPeaks(t, series, options);
  ASSERT_EQ(peaks.size(), 1u);
  // The truth at the peak time: the Moon's angle from the lunar sensor centre line.
  const LunarSensor sensor;
  const auto geo = sensor.Geometry(BodyFromNeu(attitude(peaks[0].t_s), moon_N));
  EXPECT_NEAR(RadToDeg(geo.angle_rad), 5.0, 4.0);
  EXPECT_LT(std::abs(geo.plane_residual), std::sin(DegToRad(5.0)));  // near the sensor's plane
  EXPECT_NEAR(peaks[0].t_s, 1.0, 0.5);  // the pass is centred on t = 1 s
}

TEST(Photometer, SeriesIsDeterministicForASeedAndHasItsNoise) {
  PhotometerParams p;
  p.noise_sigma = 0.05;
  const Photometer ph(p);
  const AttitudeFunction still = [](double) { return Eigen::Matrix3d::Identity().eval(); };
  const DirectionNeuFunction moon = [](double) { return Eigen::Vector3d(0.0, 0.0, 1.0); };  // far off axis
  std::mt19937_64 a(5), b(5), c(6);
  const auto sa = ph.SampleSeries(still, moon, 0.0, 5000, a);
  const auto sb = ph.SampleSeries(still, moon, 0.0, 5000, b);
  const auto sc = ph.SampleSeries(still, moon, 0.0, 5000, c);
  EXPECT_EQ(sa, sb);
  EXPECT_NE(sa, sc);
  double sum = 0.0, sum2 = 0.0;
  for (double v : sa) {
    sum += v - p.background;
    sum2 += (v - p.background) * (v - p.background);
  }
  EXPECT_NEAR(sum / sa.size(), 0.0, 0.003);
  EXPECT_NEAR(std::sqrt(sum2 / sa.size()), 0.05, 0.002);
}

TEST(Photometer, PeakReaderSplitsAndMergesRunsBySeparation) {
  // Three bumps at 0.10, 0.14 and 0.60 s, sampled at 1 kHz.
  std::vector<double> t, y;
  for (int k = 0; k < 1000; ++k) {
    const double tk = k * 1e-3;
    t.push_back(tk);
    y.push_back(std::exp(-std::pow((tk - 0.1003) / 0.004, 2)) + 0.8 * std::exp(-std::pow((tk - 0.14) / 0.004, 2)) +
                0.9 * std::exp(-std::pow((tk - 0.6) / 0.004, 2)));
  }
  PhotometerPeakOptions options;
  options.threshold = 0.5;
  const auto split = ReadPhotometerPeaks(t, y, options);
  ASSERT_EQ(split.size(), 3u);
  EXPECT_NEAR(split[0].t_s, 0.1003, 1e-4);  // sub-sample vertex
  EXPECT_NEAR(split[1].t_s, 0.14, 1e-4);
  EXPECT_NEAR(split[2].t_s, 0.6, 1e-4);
  options.min_separation_s = 0.1;
  const auto merged = ReadPhotometerPeaks(t, y, options);
  ASSERT_EQ(merged.size(), 2u);
  EXPECT_NEAR(merged[0].t_s, 0.1003, 1e-4);  // the brighter of the two close bumps
  EXPECT_NEAR(merged[0].peak_intensity, 1.0, 0.01);
  EXPECT_NEAR(merged[1].t_s, 0.6, 1e-4);
  options.threshold = 2.0;
  EXPECT_TRUE(ReadPhotometerPeaks(t, y, options).empty());
}

TEST(Photometer, BadInputsThrow) {
  PhotometerParams p;
  p.cutoff_rad = p.fwhm_rad;
  EXPECT_THROW(Photometer{p}, InputError);
  p = PhotometerParams();
  p.noise_sigma = -1.0;
  EXPECT_THROW(Photometer{p}, InputError);
  PhotometerPeakOptions options;
  EXPECT_THROW(ReadPhotometerPeaks({0.0, 1.0}, {0.0}, options), InputError);
  EXPECT_THROW(ReadPhotometerPeaks({0.0, 0.0}, {0.0, 1.0}, options), InputError);
  options.min_separation_s = -1.0;
  EXPECT_THROW(ReadPhotometerPeaks({0.0, 1.0}, {0.0, 1.0}, options), InputError);
}

}  // namespace
}  // namespace spinaxis
