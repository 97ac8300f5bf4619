// \brief Tests of the gyro platforms (models/gyro_platform.h): section 1.3.1 geometry, MARS swaps,
// MIDAS wraps, ACS calibration signs (Table 2) and coarse/fine combination, round trips.
#include "models/gyro_platform.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

constexpr double d = kDegToRad;

std::vector<double> Times(std::size_t n, double dt_s) {
  std::vector<double> t(n);
  for (std::size_t k = 0; k < n; ++k) t[k] = k * dt_s;
  return t;
}

std::size_t CountStatus(const GyroChannelSeries& s, GyroSampleStatus st) {
  return static_cast<std::size_t>(std::count(s.status.begin(), s.status.end(), st));
}

double MaxAbsError(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) m = std::max(m, std::abs(a[k] - b[k]));
  return m;
}

// ======================================== Geometry ===============================================

TEST(GyroGeometry, DirectionCosinesAreOrthonormalWithTheLaunchAxisFirst) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> el(-89.0, 90.0), ang(-360.0, 360.0);
  for (int i = 0; i < 50; ++i) {
    GyroReference ref;
    ref.launch_el_rad = el(rng) * d;
    ref.launch_az_rad = ang(rng) * d;
    ref.notch_angle_rad = ang(rng) * d;
    const Eigen::Matrix3d a = GyroAxesN(ref);
    EXPECT_LT((a * a.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(a.determinant(), -1.0, 1e-12);  // right-handed X, Y, Z in left-handed NEU
    EXPECT_LT((a.row(0).transpose() - UnitNFromElAz(ref.launch_el_rad, ref.launch_az_rad)).norm(), 1e-12);
    EXPECT_LT((a.row(2).transpose() - LaunchPerpendicularN(ref, ref.notch_angle_rad)).norm(), 1e-12);
    // Y = Z x X physically.
    const Eigen::Vector3d x = a.row(0), y = a.row(1), z = a.row(2);
    EXPECT_LT((CrossN<double>(z, x) - y).norm(), 1e-12);
    EXPECT_LT((CrossN<double>(x, y) - z).norm(), 1e-12);
  }
}

TEST(GyroGeometry, NominalNotchPutsYawDownAndPitchRight) {
  GyroReference ref;  // el 80, az 0 (north), notch pi (down)
  const Eigen::Matrix3d a = GyroAxesN(ref);
  const double s = std::sin(80 * d), c = std::cos(80 * d);
  EXPECT_LT((a.row(0).transpose() - Eigen::Vector3d(c, 0, s)).norm(), 1e-12);
  EXPECT_LT((a.row(1).transpose() - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);  // east = right
  EXPECT_LT((a.row(2).transpose() - Eigen::Vector3d(s, 0, -c)).norm(), 1e-12);  // forward-down
  // Angle pi/2 from up is "right" (east for a northward launch), for any elevation.
  EXPECT_LT((LaunchPerpendicularN(ref, kPi / 2) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);
  // Vertical launch: the origin is north; right-handed about up takes north to west.
  GyroReference vertical;
  vertical.launch_el_rad = kPi / 2;
  EXPECT_LT((LaunchPerpendicularN(vertical, 0.0) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-9);
  EXPECT_LT((LaunchPerpendicularN(vertical, kPi / 2) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-9);
}

TEST(GyroGeometry, KnownRotationsOfTheRocketAxis) {
  GyroReference ref;
  ref.launch_el_rad = 80 * d;
  ref.launch_az_rad = 30 * d;
  const Eigen::Matrix3d a = GyroAxesN(ref);
  const Eigen::Vector3d launch = UnitNFromElAz(80 * d, 30 * d);
  EXPECT_LT((RocketAxisN(a, 0.0, 0.0) - launch).norm(), 1e-12);
  EXPECT_LT((RocketAxisN(a, 0.0, kPi / 2) - Eigen::Vector3d(a.row(2))).norm(), 1e-12);  // into yaw axis
  EXPECT_LT((RocketAxisN(a, kPi / 2, 0.0) - Eigen::Vector3d(a.row(1))).norm(), 1e-12);  // into pitch axis
  // Pitch down 10 deg: elevation 70, same azimuth.
  const ElAz down = ElAzFromN(RocketAxisN(a, 0.0, 10 * d));
  EXPECT_NEAR(down.el_rad, 70 * d, 1e-12);
  EXPECT_NEAR(down.az_rad, 30 * d, 1e-12);
  // Pitch "down" by 20 deg past vertical... pitch -15 deg: elevation 95 -> 85 deg on the back azimuth.
  const ElAz back = ElAzFromN(RocketAxisN(a, 0.0, -15 * d));
  EXPECT_NEAR(back.el_rad, 85 * d, 1e-12);
  EXPECT_NEAR(back.az_rad, 210 * d, 1e-12);
  // Yaw right 10 deg: el = asin(sin80 cos10), az = 30 + atan2(sin10, cos80 cos10).
  const ElAz right = ElAzFromN(RocketAxisN(a, 10 * d, 0.0));
  EXPECT_NEAR(right.el_rad, std::asin(std::sin(80 * d) * std::cos(10 * d)), 1e-12);
  EXPECT_NEAR(right.az_rad, 30 * d + std::atan2(std::sin(10 * d), std::cos(80 * d) * std::cos(10 * d)), 1e-12);
  // The report's formula with the a_ij written out.
  const double y = 0.3, p = -0.7;
  const Eigen::Vector3d expected = Eigen::Vector3d(a.row(0)) * std::cos(y) * std::cos(p) +
                                   Eigen::Vector3d(a.row(1)) * std::sin(y) +
                                   Eigen::Vector3d(a.row(2)) * std::cos(y) * std::sin(p);
  EXPECT_LT((RocketAxisN(a, y, p) - expected).norm(), 1e-15);
}

TEST(GyroGeometry, ProbeFrameIsOrthonormalRightHandedAndFollowsTheRoll) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-170.0, 170.0);
  for (int i = 0; i < 50; ++i) {
    GyroReference ref;
    ref.launch_el_rad = u(rng) / 2 * d;
    ref.launch_az_rad = u(rng) * d;
    ref.notch_angle_rad = u(rng) * d;
    ref.rail_angle_rad = u(rng) * d;
    ref.tdc_from_rail_rad = u(rng) * d;
    const GyroAngles ga{u(rng) * d, u(rng) * d, u(rng) / 2 * d};
    const ProbeFrameN f = ProbeFrameFromGyro(ref, ga);
    EXPECT_NEAR(f.e_r_N.norm(), 1.0, 1e-12);
    EXPECT_NEAR(f.e_1_N.norm(), 1.0, 1e-12);
    EXPECT_NEAR(f.e_2_N.norm(), 1.0, 1e-12);
    EXPECT_NEAR(f.e_r_N.dot(f.e_1_N), 0.0, 1e-12);
    EXPECT_NEAR(f.e_r_N.dot(f.e_2_N), 0.0, 1e-12);
    EXPECT_NEAR(f.e_1_N.dot(f.e_2_N), 0.0, 1e-12);
    EXPECT_LT((CrossN<double>(f.e_r_N, f.e_1_N) - f.e_2_N).norm(), 1e-12);
    EXPECT_LT((f.e_r_N - RocketAxisN(GyroAxesN(ref), ga.yaw_rad, ga.pitch_rad)).norm(), 1e-12);
    const Eigen::Matrix3d R = AttitudeNedFromGyro(ref, ga);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    // Rolling by delta turns e_1 toward e_2 about e_r (roll CW = right-handed about the nose).
    GyroAngles rolled = ga;
    rolled.roll_rad += 0.25;
    const ProbeFrameN g = ProbeFrameFromGyro(ref, rolled);
    EXPECT_LT((g.e_r_N - f.e_r_N).norm(), 1e-12);
    EXPECT_LT((g.e_1_N - (f.e_1_N * std::cos(0.25) + f.e_2_N * std::sin(0.25))).norm(), 1e-12);
    // Inverse.
    const GyroAngles back = GyroAnglesFromAttitude(ref, R);
    EXPECT_NEAR(back.yaw_rad, ga.yaw_rad, 1e-10);
    EXPECT_NEAR(WrapPi(back.pitch_rad - ga.pitch_rad), 0.0, 1e-10);
    EXPECT_NEAR(WrapPi(back.roll_rad - ga.roll_rad), 0.0, 1e-10);
  }
}

TEST(GyroGeometry, ZeroAnglesPutE1AtTheTdcAsFramesRollConvention) {
  // frames.h: roll = angle about the axis from the vertical plane ("up") to body +y. At zero gimbal
  // angles body +y = e_1 = TDC, so the attitude is RotationNedFromAxisRoll(el, az, tdc angle); a
  // roll r (pitch = yaw = 0) adds r to it.
  GyroReference ref;
  ref.launch_el_rad = 75 * d;
  ref.launch_az_rad = 200 * d;
  ref.notch_angle_rad = 40 * d;  // any notch
  ref.rail_angle_rad = 30 * d;
  ref.tdc_from_rail_rad = 45 * d;
  for (double r_deg : {0.0, 20.0, -130.0}) {
    const Eigen::Matrix3d R = AttitudeNedFromGyro(ref, GyroAngles{r_deg * d, 0.0, 0.0});
    const Eigen::Matrix3d expected = RotationNedFromAxisRoll(75 * d, 200 * d, (75.0 + r_deg) * d);
    EXPECT_LT((R - expected).norm(), 1e-12) << "roll " << r_deg;
  }
  EXPECT_LT((ProbeFrameFromGyro(ref, GyroAngles{}).e_1_N - LaunchPerpendicularN(ref, 75 * d)).norm(), 1e-12);
}

TEST(GyroGeometry, ProbeDirectionElevationAzimuthAndAngleOfAttack) {
  GyroReference ref;
  const GyroAngles ga{0.4, 0.1, -0.05};
  const ProbeFrameN f = ProbeFrameFromGyro(ref, ga);
  EXPECT_LT((ProbeDirectionN(f, 0.0, 1.234) - f.e_r_N).norm(), 1e-15);
  EXPECT_LT((ProbeDirectionN(f, kPi / 2, 0.0) - f.e_1_N).norm(), 1e-15);
  EXPECT_LT((ProbeDirectionN(f, kPi / 2, kPi / 2) - f.e_2_N).norm(), 1e-15);
  const Eigen::Vector3d P = ProbeDirectionN(f, 30 * d, 60 * d);
  EXPECT_NEAR(P.norm(), 1.0, 1e-12);
  EXPECT_NEAR(std::acos(P.dot(f.e_r_N)), 30 * d, 1e-12);
  const ElAz pa = ElAzFromN(P);
  EXPECT_NEAR(std::sin(pa.el_rad), P(2), 1e-12);  // theta_p positive up
  EXPECT_LT((UnitNFromElAz(pa.el_rad, pa.az_rad) - P).norm(), 1e-12);
  // Angle of attack: zero along the velocity, lambda for an axial velocity, any speed.
  EXPECT_NEAR(AngleOfAttackRad(P, 1500.0 * P), 0.0, 1e-12);
  EXPECT_NEAR(AngleOfAttackRad(P, 800.0 * f.e_r_N), 30 * d, 1e-12);
  EXPECT_NEAR(AngleOfAttackRad(P, -P), kPi, 1e-12);
  EXPECT_NEAR(AngleOfAttackRad(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 1e-9, 0)), 1e-9, 1e-18);
  EXPECT_THROW(AngleOfAttackRad(P, Eigen::Vector3d::Zero()), InputError);
  EXPECT_THROW(AngleOfAttackRad(P, Eigen::Vector3d(NAN, 0, 0)), InputError);
  GyroReference bad;
  bad.launch_el_rad = 100 * d;
  EXPECT_THROW(GyroAxesN(bad), InputError);
}

// ============================================ MARS ===============================================

MarsChannelParams Mars90() {
  MarsChannelParams p;
  p.rad_per_span = 90 * d;  // 18 deg/V
  p.bias_V = 2.5;
  return p;
}

TEST(Mars, ForwardVoltageWrapsIntoTheSpan) {
  const MarsChannelParams p = Mars90();
  EXPECT_NEAR(MarsVoltsFromAngle(p, 0.0), 2.5, 1e-12);
  EXPECT_NEAR(MarsVoltsFromAngle(p, 18 * d), 3.5, 1e-12);
  EXPECT_NEAR(MarsVoltsFromAngle(p, 45 * d), 0.0, 1e-12);   // 2.5 + 2.5 = 5 -> 0
  EXPECT_NEAR(MarsVoltsFromAngle(p, 54 * d), 0.5, 1e-12);
  EXPECT_NEAR(MarsVoltsFromAngle(p, -45 * d), 0.0, 1e-12);
  EXPECT_NEAR(MarsVoltsFromAngle(p, -46.8 * d), 4.9, 1e-12);
  EXPECT_NEAR(MarsVoltsFromAngle(p, 360 * d + 18 * d), 3.5, 1e-12);
  MarsChannelParams neg = p;
  neg.sense = -1;
  EXPECT_NEAR(MarsVoltsFromAngle(neg, 18 * d), 1.5, 1e-12);
  MarsChannelParams bad = p;
  bad.bias_V = 5.0;
  EXPECT_THROW(MarsVoltsFromAngle(bad, 0.0), InputError);
  bad = p;
  bad.rad_per_span = 0.0;
  EXPECT_THROW(bad.Check(), InputError);
  bad = p;
  bad.sense = 2;
  EXPECT_THROW(bad.Check(), InputError);
  bad = p;
  bad.unwrap.fit_window = 1;
  EXPECT_THROW(bad.Check(), InputError);
  MarsParams all;
  all.yaw.max_V = -1.0;
  try {
    all.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("yaw"), std::string::npos);
  }
}

TEST(Mars, NoisyRoundTripThroughManySpansInBothDirections) {
  MarsChannelParams p = Mars90();
  p.noise_sigma_V = 0.03;
  std::mt19937_64 rng(3);
  const std::vector<double> t = Times(2000, 0.01);  // 20 s at 100 Hz
  std::vector<double> truth;
  for (double tk : t) truth.push_back((70.0 * tk - 4.0 * tk * tk) * d + 10 * d * std::sin(1.3 * tk));
  // 0 -> ~+310 -> ~-200 deg: 3 swaps up, 5 down (more in pairs if noise recrosses an edge).
  const std::vector<double> v = SimulateMarsVolts(p, truth, rng);
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kGood), t.size());
  // 0.03 V noise = 0.54 deg rms; 5 sigma = 2.7 deg.
  EXPECT_LT(MaxAbsError(s.angle_rad, truth), 3.0 * d);
  // Expected swaps: crossings of the span edges (angle = 45 + 90 j deg) by the noise-free truth;
  // the noisy count may add pairs near an edge, the net count is exact.
  int net = 0, up = 0, down = 0;
  for (const GyroSwap& w : s.swaps) {
    net += w.direction;
    (w.direction > 0 ? up : down)++;
  }
  auto span_of = [](double a) { return static_cast<int>(std::floor((a + 45 * d) / (90 * d))); };
  EXPECT_EQ(net, span_of(truth.back()) - span_of(truth.front()));
  EXPECT_GE(up, 3);
  EXPECT_GE(down, 5);
  EXPECT_EQ(s.span_count.back() - s.span_count.front(), net);
}

TEST(Mars, SwapAtTheFirstAndAtTheLastSample) {
  const MarsChannelParams p = Mars90();
  const std::vector<double> t = Times(50, 0.01);
  // First: sample 0 at 4.97 V (just below the top), rising 0.05 V per sample: sample 1 at 0.02 V.
  std::vector<double> first, truth_first;
  const double a0 = (4.97 - 2.5) * 18 * d;  // 44.46 deg
  for (std::size_t k = 0; k < t.size(); ++k) {
    truth_first.push_back(a0 + k * 0.05 * 18 * d);
    first.push_back(MarsVoltsFromAngle(p, truth_first.back()));
  }
  ASSERT_NEAR(first[1], 0.02, 1e-9);
  const GyroChannelSeries s1 = ConvertMarsChannel(p, t, first);
  ASSERT_EQ(s1.swaps.size(), 1u);
  EXPECT_EQ(s1.swaps[0].index, 1u);
  EXPECT_EQ(s1.swaps[0].direction, +1);
  EXPECT_LT(MaxAbsError(s1.angle_rad, truth_first), 1e-9);
  EXPECT_EQ(s1.span_count[0], 0);
  EXPECT_EQ(s1.span_count[1], 1);
  // Last: falling so that the last sample crosses 0 -> 5 V.
  std::vector<double> last, truth_last;
  const double n = static_cast<double>(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    // sample N-2 at 0.03 V, N-1 at 4.98 V
    truth_last.push_back((0.03 - 2.5 + (n - 2 - k) * 0.05) * 18 * d);
    last.push_back(MarsVoltsFromAngle(p, truth_last.back()));
  }
  ASSERT_NEAR(last[t.size() - 2], 0.03, 1e-9);
  ASSERT_NEAR(last.back(), 4.98, 1e-9);
  MarsChannelParams hint = p;
  hint.initial_angle_rad = truth_last.front();
  const GyroChannelSeries s2 = ConvertMarsChannel(hint, t, last);
  ASSERT_EQ(s2.swaps.size(), 1u);
  EXPECT_EQ(s2.swaps[0].index, t.size() - 1);
  EXPECT_EQ(s2.swaps[0].direction, -1);
  EXPECT_LT(MaxAbsError(s2.angle_rad, truth_last), 1e-9);
}

TEST(Mars, NoisyReadingsAtTheSpanEdgeStayContinuous) {
  MarsChannelParams p = Mars90();
  p.noise_sigma_V = 0.04;
  std::mt19937_64 rng(5);
  const std::vector<double> t = Times(1000, 0.01);
  // Hovering at the edge (45 deg: 5 V = 0 V) with a slow drift through it and back and a vibration
  // jitter of the angle itself (0.5 deg rms), so that the wiper crosses the edge back and forth.
  // (Telemetry noise alone is added after the wrap and makes no swaps: -0.03 V is not a swap.)
  std::normal_distribution<double> jitter(0.0, 0.5 * d);
  std::vector<double> truth;
  for (double tk : t) truth.push_back(45 * d + 0.3 * d * std::sin(0.5 * tk) + jitter(rng));
  const std::vector<double> v = SimulateMarsVolts(p, truth, rng);
  std::size_t near_top = 0, near_bottom = 0;
  for (double x : v) (x > 2.5 ? near_top : near_bottom)++;
  ASSERT_GT(near_top, 100u);  // readings really jump between ~0 and ~5 V
  ASSERT_GT(near_bottom, 100u);
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  EXPECT_LT(MaxAbsError(s.angle_rad, truth), 5 * 0.04 * 18 * d);  // 5 sigma
  EXPECT_GT(s.swaps.size(), 20u);
  // Swaps alternate in direction: the span count only ever toggles between two neighbours.
  for (std::size_t i = 1; i < s.swaps.size(); ++i) EXPECT_EQ(s.swaps[i].direction, -s.swaps[i - 1].direction);
  const auto [mn, mx] = std::minmax_element(s.span_count.begin(), s.span_count.end());
  EXPECT_EQ(*mx - *mn, 1);
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kSpike), 0u);
}

TEST(Mars, SpikesAreNotSwaps) {
  MarsChannelParams p = Mars90();
  p.noise_sigma_V = 0.01;
  std::mt19937_64 rng(9);
  const std::vector<double> t = Times(400, 0.01);
  std::vector<double> truth;
  for (double tk : t) truth.push_back(-43 * d + 30 * d * tk);  // 0.11 V at the start, one swap at 2.93 s
  std::vector<double> v = SimulateMarsVolts(p, truth, rng);
  const GyroChannelSeries clean = ConvertMarsChannel(p, t, v);
  ASSERT_EQ(clean.swaps.size(), 1u);
  // Spikes: +2 V mid-span, a 'swap-like' one near the edge (0.3 -> 4.8 V), -2 V, one at the first
  // and one at the last sample, a two-sample burst, and out-of-range readings.
  std::vector<std::size_t> spikes;
  auto find_near = [&](double volts) {
    for (std::size_t k = 20; k < v.size(); ++k) {
      if (std::abs(v[k] - volts) < 0.05) return k;
    }
    return std::size_t{0};
  };
  const std::size_t k_mid = 60, k_edge = find_near(0.3), k_neg = 150;
  ASSERT_GT(k_edge, 0u);
  v[k_mid] += 2.0;
  v[k_edge] = 4.8;
  v[k_neg] -= 2.0;
  v[0] += 2.0;
  v.back() += 2.0;
  v[200] += 1.5;
  v[201] += 1.6;
  v[250] = 7.5;
  v[251] = NAN;
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  for (std::size_t k : {k_mid, k_edge, k_neg, std::size_t{0}, v.size() - 1, std::size_t{200}, std::size_t{201}}) {
    EXPECT_EQ(s.status[k], GyroSampleStatus::kSpike) << "sample " << k;
  }
  EXPECT_EQ(s.status[250], GyroSampleStatus::kOutOfRange);
  EXPECT_EQ(s.status[251], GyroSampleStatus::kOutOfRange);
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kSpike), 7u);
  ASSERT_EQ(s.swaps.size(), 1u);
  EXPECT_EQ(s.swaps[0].index, clean.swaps[0].index);
  // Filled values stay on the curve: 0.01 V noise is 0.18 deg.
  EXPECT_LT(MaxAbsError(s.angle_rad, truth), 1.0 * d);
}

TEST(Mars, SpikesInTheStartWindowNextToASwapAndBelowTheTolerance) {
  MarsChannelParams p = Mars90();
  p.noise_sigma_V = 0.01;
  std::mt19937_64 rng(21);
  const std::vector<double> t = Times(300, 0.01);
  std::vector<double> truth;
  // 4.17 V rising 0.022 V/sample: swaps at 0.375 s (45 deg) and 2.625 s (135 deg).
  for (double tk : t) truth.push_back(30 * d + 40 * d * tk);
  std::vector<double> v = SimulateMarsVolts(p, truth, rng);
  const GyroChannelSeries clean = ConvertMarsChannel(p, t, v);
  ASSERT_EQ(clean.swaps.size(), 2u);
  const std::size_t k_swap = clean.swaps[0].index;
  ASSERT_NEAR(k_swap, 37.5, 1.0);
  v[3] -= 0.6;           // at the end of the first start window: a plain line fit would absorb it
  v[k_swap] += 1.0;      // the first sample after the jump (0.0x V -> 1.0x V)
  v[k_swap - 1] -= 1.0;  // and the last one before it (4.9x V -> 3.9x V)
  v[150] += 0.2;         // below residual_tolerance (0.3 V), 20 noise sigmas: step 5 rejects it
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  for (std::size_t k : {std::size_t{3}, k_swap, k_swap - 1, std::size_t{150}}) {
    EXPECT_EQ(s.status[k], GyroSampleStatus::kSpike) << "sample " << k;
  }
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kSpike), 4u);
  ASSERT_EQ(s.swaps.size(), 2u);
  EXPECT_EQ(s.swaps[0].index, k_swap + 1);
  EXPECT_EQ(s.swaps[1].index, clean.swaps[1].index);  // the first accepted sample after the jump
  EXPECT_LT(MaxAbsError(s.angle_rad, truth), 6 * 0.01 * 18 * d);
  // With step 5 off, the 0.2 V spike passes as noise (3.6 deg error) but still changes no span.
  MarsChannelParams off = p;
  off.unwrap.despike_sigmas = 0.0;
  const GyroChannelSeries s_off = ConvertMarsChannel(off, t, v);
  EXPECT_EQ(s_off.status[150], GyroSampleStatus::kGood);
  EXPECT_NEAR(s_off.angle_rad[150] - truth[150], 0.2 * 18 * d, 0.06 * 18 * d);
  EXPECT_EQ(s_off.span_count.back(), s.span_count.back());
}

TEST(Mars, SustainedStepIsADiscontinuityNotASpike) {
  const MarsChannelParams p = Mars90();
  const std::vector<double> t = Times(100, 0.01);
  std::vector<double> v(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) v[k] = 1.0 + 0.01 * k + (k >= 50 ? 1.0 : 0.0);
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  EXPECT_EQ(s.status[50], GyroSampleStatus::kDiscontinuity);
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kGood), t.size() - 1);
  EXPECT_NEAR(s.angle_rad[60], (v[60] - 2.5) * 18 * d, 1e-9);
  EXPECT_TRUE(s.swaps.empty());
}

TEST(Mars, InitialAngleHintSelectsTheSpanAndBadSeriesThrow) {
  MarsChannelParams p = Mars90();
  p.initial_angle_rad = 400 * d;  // 4 spans up + 40 deg
  const std::vector<double> t = Times(20, 0.01);
  std::vector<double> truth, v;
  for (double tk : t) {
    truth.push_back(395 * d + 10 * d * tk);
    v.push_back(MarsVoltsFromAngle(p, truth.back()));
  }
  const GyroChannelSeries s = ConvertMarsChannel(p, t, v);
  EXPECT_LT(MaxAbsError(s.angle_rad, truth), 1e-9);
  EXPECT_EQ(s.span_count[0], 4);
  std::vector<double> t_bad = t;
  t_bad[5] = t_bad[4];
  EXPECT_THROW(ConvertMarsChannel(p, t_bad, v), InputError);
  EXPECT_THROW(ConvertMarsChannel(p, t, std::vector<double>(3, 1.0)), InputError);
  EXPECT_THROW(ConvertMarsChannel(p, t, std::vector<double>(t.size(), NAN)), ComputationError);
}

// ============================================ MIDAS ==============================================

TEST(Midas, CountsQuantiseToTheNearestOf1024) {
  const MidasChannelParams p;
  EXPECT_EQ(MidasCountFromAngle(p, 0.0), 0);
  EXPECT_EQ(MidasCountFromAngle(p, 180 * d), 512);
  EXPECT_EQ(MidasCountFromAngle(p, 90 * d), 256);
  EXPECT_EQ(MidasCountFromAngle(p, 359.9 * d), 0);     // 1023.7 -> 1024 -> 0
  EXPECT_EQ(MidasCountFromAngle(p, 359.6 * d), 1023);  // 1022.9
  EXPECT_EQ(MidasCountFromAngle(p, -0.35 * d), 1023);
  EXPECT_EQ(MidasCountFromAngle(p, 720 * d + 45 * d), 128);
  EXPECT_NEAR(MidasAngleFromCount(256), kPi / 2, 1e-15);  // phi = n/1024 * 360
  MidasChannelParams neg;
  neg.sense = -1;
  EXPECT_EQ(MidasCountFromAngle(neg, 90 * d), 768);
  for (double a = -400 * d; a < 400 * d; a += 0.37 * d) {
    const double back = MidasAngleFromCount(MidasCountFromAngle(p, a));
    EXPECT_LE(std::abs(WrapPi(back - a)), 180.0 / 1024 * d + 1e-12);
  }
  MidasChannelParams bad;
  bad.sense = 0;
  EXPECT_THROW(MidasCountFromAngle(bad, 0.0), InputError);
}

TEST(Midas, WrapAt1023To0AndBackIsUnwrapped) {
  const MidasChannelParams p;
  const std::vector<double> t = Times(600, 0.01);
  std::vector<double> truth, counts;
  for (double tk : t) {
    // 350 deg, up to ~ 370 and back down to ~ 330 deg.
    truth.push_back((350.0 + 40.0 * std::sin(0.8 * tk)) * d);
    counts.push_back(MidasCountFromAngle(p, truth.back()));
  }
  MidasChannelParams hint = p;
  hint.initial_angle_rad = 350 * d;
  const GyroChannelSeries s = ConvertMidasChannel(hint, t, counts);
  EXPECT_LE(MaxAbsError(s.angle_rad, truth), 180.0 / 1024 * d + 1e-12);
  ASSERT_GE(s.swaps.size(), 2u);
  EXPECT_EQ(s.swaps[0].direction, +1);  // 1023 -> 0
  EXPECT_EQ(counts[s.swaps[0].index - 1], 1023);
  EXPECT_EQ(counts[s.swaps[0].index], 0);
  EXPECT_EQ(s.swaps[1].direction, -1);  // 0 -> 1023
  EXPECT_EQ(counts[s.swaps[1].index], 1023);
  // Without the hint the first sample is taken within half a turn of 0: -10 deg, a turn lower.
  const GyroChannelSeries s0 = ConvertMidasChannel(p, t, counts);
  EXPECT_NEAR(s0.angle_rad[0] - s.angle_rad[0], -2 * kPi, 1e-12);
}

TEST(Midas, FastRollRoundTripWithBitErrorsAndBadCounts) {
  const MidasChannelParams p;
  const std::vector<double> t = Times(400, 0.005);  // 2 s at 200 Hz
  std::vector<double> truth, counts;
  for (double tk : t) {
    truth.push_back(3.0 * 2 * kPi * tk + 0.2 * tk * tk);  // 3 rps: 5.4 deg (15 counts) per sample
    counts.push_back(MidasCountFromAngle(p, truth.back()));
  }
  counts[100] = static_cast<double>((static_cast<int>(counts[100]) + 512) % 1024);  // MSB flip
  counts[200] = 1024;
  counts[300] = 3.5;
  const GyroChannelSeries s = ConvertMidasChannel(p, t, counts);
  EXPECT_EQ(s.status[100], GyroSampleStatus::kSpike);
  EXPECT_EQ(s.status[200], GyroSampleStatus::kOutOfRange);
  EXPECT_EQ(s.status[300], GyroSampleStatus::kOutOfRange);
  EXPECT_EQ(CountStatus(s, GyroSampleStatus::kGood), t.size() - 3);
  EXPECT_LE(MaxAbsError(s.angle_rad, truth), 180.0 / 1024 * d + 1e-9);
  EXPECT_EQ(s.swaps.size(), 6u);  // six turns in 2 s
  EXPECT_EQ(s.span_count.back(), 6);
}

// ============================================= ACS ===============================================

TEST(Acs, ModelNames) {
  EXPECT_EQ(AcsModelFromString("10370"), AcsModel::k10370);
  EXPECT_EQ(AcsModelFromString(" 10380 "), AcsModel::k10380);
  EXPECT_EQ(AcsModelFromString("10390"), AcsModel::k10390);
  EXPECT_THROW(AcsModelFromString("10400"), InputError);
  EXPECT_THROW(AcsModelFromString(""), InputError);
  EXPECT_EQ(AcsModelName(AcsModel::k10390), "10390");
}

// Slope sign of a table's voltage with its angle, from two evaluations (not from the table rows).
int SlopeSign(const CalibrationTable& t) {
  const double v_lo = t.VoltsFromAngle(-1 * d), v_hi = t.VoltsFromAngle(+1 * d);
  return v_hi > v_lo ? +1 : (v_hi < v_lo ? -1 : 0);
}

TEST(Acs, DefaultTablesFollowTable1RangesAndTable2Signs) {
  for (AcsModel m : {AcsModel::k10370, AcsModel::k10380}) {
    const AcsParams p = AcsParams::Default(m);
    ASSERT_NO_THROW(p.Check());
    EXPECT_EQ(SlopeSign(p.pitch_coarse), -1);  // decreasing for pitch down
    EXPECT_EQ(SlopeSign(p.yaw_coarse), +1);    // increasing for yaw right
    EXPECT_EQ(SlopeSign(p.roll), +1);          // increasing for roll CW
    EXPECT_EQ(SlopeSign(*p.pitch_fine), +1);   // increasing for pitch down
    EXPECT_EQ(SlopeSign(*p.yaw_fine), -1);     // decreasing for yaw right
  }
  const AcsParams p90 = AcsParams::Default(AcsModel::k10390);
  ASSERT_NO_THROW(p90.Check());
  EXPECT_EQ(SlopeSign(p90.pitch_coarse), -1);
  EXPECT_EQ(SlopeSign(p90.yaw_coarse), +1);
  EXPECT_EQ(SlopeSign(p90.roll), -1);  // 10390 roll decreasing for roll CW
  EXPECT_FALSE(p90.pitch_fine.has_value());
  // Table 1 end points (10370): pitch coarse 0.54 V at 80 deg down, 4.36 V at 80 deg up.
  const AcsParams p70 = AcsParams::Default(AcsModel::k10370);
  EXPECT_NEAR(p70.pitch_coarse.VoltsFromAngle(80 * d), 0.54, 1e-12);
  EXPECT_NEAR(p70.pitch_coarse.VoltsFromAngle(-80 * d), 4.36, 1e-12);
  EXPECT_NEAR(p70.pitch_coarse.VoltsFromAngle(0.0), (0.54 + 4.36) / 2, 1e-12);
  EXPECT_NEAR(p70.roll.VoltsFromAngle(170 * d), 4.63, 1e-12);
  EXPECT_NEAR(p70.yaw_fine->VoltsFromAngle(7 * d), -0.52, 1e-12);
  EXPECT_NEAR(p90.yaw_coarse.VoltsFromAngle(50 * d), 4.14, 1e-12);
  EXPECT_NEAR(p90.roll.VoltsFromAngle(45 * d), 0.0, 1e-12);
  const AcsParams p80 = AcsParams::Default(AcsModel::k10380);
  EXPECT_NEAR(p80.pitch_fine->VoltsFromAngle(7 * d), 4.78, 1e-12);
}

TEST(Acs, BadParametersAreInputErrors) {
  AcsParams p = AcsParams::Default(AcsModel::k10370);
  p.pitch_coarse.volts_V = {4.0, 2.0, 3.0};  // not monotone
  p.pitch_coarse.angle_rad = {-1.0, 0.0, 1.0};
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10370);
  p.roll.angle_rad = {1.0, -1.0};  // angles not increasing
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10370);
  p.yaw_coarse = CalibrationTable::Linear(-45 * d, 3.56, 45 * d, 1.37);  // contrary to Table 2
  try {
    p.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Table 2"), std::string::npos);
  }
  p = AcsParams::Default(AcsModel::k10370);
  p.yaw_fine.reset();
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10390);
  p.pitch_fine = AcsParams::Default(AcsModel::k10370).pitch_fine;
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10390);
  p.roll = CalibrationTable::Linear(-45 * d, 0.0, 45 * d, 5.0);  // 10390 roll must decrease
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10380);
  p.coarse_accuracy_rad = 0.0;
  EXPECT_THROW(p.Check(), InputError);
  p = AcsParams::Default(AcsModel::k10380);
  p.roll.volts_V = {0.0};
  EXPECT_THROW(p.Check(), InputError);
  std::mt19937_64 rng(1);
  EXPECT_THROW(SimulateAcs(p, {GyroAngles{}}, rng), InputError);
  const AcsParams good = AcsParams::Default(AcsModel::k10370);
  AcsTelemetry tm = SimulateAcs(good, {GyroAngles{}, GyroAngles{}}, rng);
  tm.yaw_fine_V.pop_back();
  EXPECT_THROW(ConvertAcs(good, {0.0, 0.1}, tm), InputError);
}

TEST(Acs, NonlinearTableIsInvertedExactlyAndClips) {
  CalibrationTable t;
  t.angle_rad = {-80 * d, -20 * d, 0.0, 30 * d, 80 * d};
  t.volts_V = {4.4, 3.1, 2.4, 1.6, 0.5};  // decreasing, uneven slopes
  ASSERT_NO_THROW(t.Check("test"));
  EXPECT_NEAR(t.VoltsFromAngle(15 * d), 2.0, 1e-12);
  EXPECT_NEAR(t.AngleFromVolts(2.0), 15 * d, 1e-12);
  EXPECT_NEAR(t.AngleFromVolts(3.75), -50 * d, 1e-12);
  for (double a = -80.0; a <= 80.0; a += 0.7) {
    EXPECT_NEAR(t.AngleFromVolts(t.VoltsFromAngle(a * d)), a * d, 1e-12);
  }
  bool flag = false;
  EXPECT_NEAR(t.VoltsFromAngle(85 * d, &flag), 0.5, 1e-15);
  EXPECT_TRUE(flag);
  EXPECT_NEAR(t.AngleFromVolts(0.2, &flag), 80 * d, 1e-15);
  EXPECT_TRUE(flag);
  EXPECT_NEAR(t.AngleFromVolts(1.0, &flag), t.angle_rad[3] + (1.0 - 1.6) / (0.5 - 1.6) * 50 * d, 1e-12);
  EXPECT_FALSE(flag);
  EXPECT_TRUE(std::isnan(t.AngleFromVolts(NAN, &flag)));
  EXPECT_TRUE(flag);
}

TEST(Acs, RoundTripForAllModels) {
  std::mt19937_64 rng(2);
  for (AcsModel m : {AcsModel::k10370, AcsModel::k10380, AcsModel::k10390}) {
    const AcsParams p = AcsParams::Default(m);
    const double yaw_max = m == AcsModel::k10390 ? 50 : 45, roll_max = m == AcsModel::k10390 ? 45 : 170;
    std::vector<GyroAngles> truth;
    std::vector<double> t;
    for (int k = 0; k < 500; ++k) {
      const double tk = 0.02 * k;
      t.push_back(tk);
      truth.push_back(GyroAngles{0.95 * roll_max * d * std::sin(0.7 * tk), 75 * d * std::sin(1.1 * tk),
                                 0.95 * yaw_max * d * std::cos(0.9 * tk)});
    }
    const GyroSeries s = ConvertAcs(p, t, SimulateAcs(p, truth, rng));
    std::size_t fine_count = 0;
    for (std::size_t k = 0; k < t.size(); ++k) {
      EXPECT_NEAR(s.roll.angle_rad[k], truth[k].roll_rad, 1e-12);
      EXPECT_NEAR(s.pitch.angle_rad[k], truth[k].pitch_rad, 1e-12);
      EXPECT_NEAR(s.yaw.angle_rad[k], truth[k].yaw_rad, 1e-12);
      const GyroAngles a = s.At(k);
      EXPECT_EQ(a.pitch_rad, s.pitch.angle_rad[k]);
      if (m != AcsModel::k10390) fine_count += s.pitch.fine_used[k];
    }
    EXPECT_EQ(CountStatus(s.pitch, GyroSampleStatus::kGood), t.size()) << AcsModelName(m);
    if (m == AcsModel::k10390) {
      EXPECT_TRUE(s.pitch.fine_used.empty());
    } else {
      EXPECT_GT(fine_count, 10u);
    }
  }
}

TEST(Acs, CoarseAndFineAgreeAndFineIsUsedOnlyInsideItsRange) {
  AcsParams p = AcsParams::Default(AcsModel::k10370);
  std::mt19937_64 rng(4);
  std::vector<GyroAngles> truth;
  std::vector<double> t;
  for (int k = 0; k <= 400; ++k) {
    t.push_back(0.01 * k);
    const double a = (-20.0 + 0.1 * k) * d;  // -20 .. +20 deg
    truth.push_back(GyroAngles{0.0, a, a});
  }
  // Noise-free: the two channels agree exactly where the fine one is not clipped.
  const GyroSeries s = ConvertAcs(p, t, SimulateAcs(p, truth, rng));
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double deg = truth[k].pitch_rad / d;
    // The 0.05 V edge margin is 0.155 deg of pitch fine and 0.128 deg of yaw fine.
    const bool inside_pitch = std::abs(deg) < 7.85, inside_yaw = std::abs(deg) < 6.85;
    EXPECT_EQ(s.pitch.fine_used[k], inside_pitch ? 1 : 0) << deg;
    EXPECT_EQ(s.yaw.fine_used[k], inside_yaw ? 1 : 0) << deg;
    if (inside_pitch) {
      EXPECT_NEAR(s.pitch.fine_minus_coarse_rad[k], 0.0, 1e-12);
    }
    if (std::abs(deg) > 8.0) {
      EXPECT_TRUE(std::isnan(s.pitch.fine_minus_coarse_rad[k]));  // clipped
    }
    EXPECT_NEAR(s.pitch.angle_rad[k], truth[k].pitch_rad, 1e-12);
  }
  // Noisy: the fine channel improves the angle by its resolution ratio (~13x for pitch).
  p.noise_sigma_V = 0.02;
  std::vector<GyroAngles> small;
  for (int k = 0; k < 2000; ++k) small.push_back(GyroAngles{0.0, 5 * d * std::sin(0.01 * k), 0.0});
  const std::vector<double> t2 = Times(small.size(), 0.01);
  const AcsTelemetry tm = SimulateAcs(p, small, rng);
  const GyroSeries n = ConvertAcs(p, t2, tm);
  double se_comb = 0.0, se_coarse = 0.0, se_fmc = 0.0;
  for (std::size_t k = 0; k < small.size(); ++k) {
    se_comb += std::pow(n.pitch.angle_rad[k] - small[k].pitch_rad, 2);
    se_coarse += std::pow(p.pitch_coarse.AngleFromVolts(tm.pitch_coarse_V[k]) - small[k].pitch_rad, 2);
    se_fmc += std::pow(n.pitch.fine_minus_coarse_rad[k], 2);
  }
  const double rms_comb = std::sqrt(se_comb / small.size()), rms_coarse = std::sqrt(se_coarse / small.size());
  // Coarse: 0.02 V * 160/3.82 deg/V = 0.84 deg; fine: 0.02 V * 16/5.17 deg/V = 0.062 deg.
  EXPECT_NEAR(rms_coarse / d, 0.84, 0.08);
  EXPECT_NEAR(rms_comb / d, 0.062, 0.01);
  // The consistency residual fine - coarse has the coarse noise.
  EXPECT_NEAR(std::sqrt(se_fmc / small.size()) / d, 0.84, 0.08);
  // A fine channel inconsistent with the coarse one (offset by 2 V, ~6.2 deg, still unclipped for a
  // +-1.5 deg signal) is not used: the angle keeps the coarse accuracy.
  std::vector<GyroAngles> tiny;
  for (int k = 0; k < 2000; ++k) tiny.push_back(GyroAngles{0.0, 1.5 * d * std::sin(0.01 * k), 0.0});
  AcsTelemetry broken = SimulateAcs(p, tiny, rng);
  for (double& v : broken.pitch_fine_V) v += 2.0;
  const GyroSeries b = ConvertAcs(p, t2, broken);
  std::size_t used = 0;
  double se_broken = 0.0;
  for (std::size_t k = 0; k < tiny.size(); ++k) {
    used += b.pitch.fine_used[k];
    se_broken += std::pow(b.pitch.angle_rad[k] - tiny[k].pitch_rad, 2);
    EXPECT_NEAR(b.pitch.fine_minus_coarse_rad[k], 6.19 * d, 4.5 * d);
  }
  EXPECT_LE(used, 2u);
  EXPECT_NEAR(std::sqrt(se_broken / tiny.size()) / d, 0.84, 0.08);
}

TEST(Acs, CoarseBeyondItsRangeIsClippedAndFlagged) {
  const AcsParams p = AcsParams::Default(AcsModel::k10390);
  std::mt19937_64 rng(1);
  // The forward model clips beyond the table: 85 deg down reads 80, yaw -60 reads -50, roll 50 reads 45.
  const std::vector<GyroAngles> truth = {GyroAngles{0.0, 85 * d, -60 * d}, GyroAngles{50 * d, 0.0, 0.0}};
  AcsTelemetry tm = SimulateAcs(p, truth, rng);
  EXPECT_NEAR(tm.pitch_coarse_V[0], -0.05, 1e-12);
  const GyroSeries s = ConvertAcs(p, {0.0, 0.1}, tm);
  EXPECT_NEAR(s.pitch.angle_rad[0], 80 * d, 1e-12);
  EXPECT_NEAR(s.yaw.angle_rad[0], -50 * d, 1e-12);
  EXPECT_NEAR(s.roll.angle_rad[1], 45 * d, 1e-12);
  // Readings beyond the table's voltages give the end angle, flagged.
  tm.pitch_coarse_V[0] = -0.3;  // below -0.05 V: beyond 80 deg down
  tm.yaw_coarse_V[1] = 4.5;     // above 4.14 V: beyond 50 deg right
  tm.roll_V[1] = NAN;
  const GyroSeries f = ConvertAcs(p, {0.0, 0.1}, tm);
  EXPECT_NEAR(f.pitch.angle_rad[0], 80 * d, 1e-12);
  EXPECT_EQ(f.pitch.status[0], GyroSampleStatus::kOutOfRange);
  EXPECT_NEAR(f.yaw.angle_rad[1], 50 * d, 1e-12);
  EXPECT_EQ(f.yaw.status[1], GyroSampleStatus::kOutOfRange);
  EXPECT_TRUE(std::isnan(f.roll.angle_rad[1]));
  EXPECT_EQ(f.roll.status[1], GyroSampleStatus::kOutOfRange);
  EXPECT_EQ(f.pitch.status[1], GyroSampleStatus::kGood);
}

// ======================= End to end: attitude -> telemetry -> attitude ============================

TEST(GyroPlatforms, AttitudeRoundTripThroughMarsMidasAndAcs) {
  GyroReference ref;
  ref.launch_el_rad = 84 * d;
  ref.launch_az_rad = 15 * d;
  ref.tdc_from_rail_rad = 30 * d;
  const std::vector<double> t = Times(1000, 0.01);
  std::vector<GyroAngles> truth;
  std::vector<Eigen::Matrix3d> attitude;
  for (double tk : t) {
    const GyroAngles a{(20.0 * tk + 5 * std::sin(tk)) * d, 6 * d * std::sin(0.9 * tk), 4 * d * std::cos(0.6 * tk)};
    truth.push_back(a);
    attitude.push_back(AttitudeNedFromGyro(ref, a));
  }
  // Gimbal angles from the attitude (what a simulator does), with the roll unwrapped.
  std::vector<double> roll, pitch, yaw;
  for (const auto& R : attitude) {
    const GyroAngles a = GyroAnglesFromAttitude(ref, R);
    const double r = roll.empty() ? a.roll_rad : roll.back() + WrapPi(a.roll_rad - roll.back());
    roll.push_back(r);
    pitch.push_back(a.pitch_rad);
    yaw.push_back(a.yaw_rad);
  }
  EXPECT_LT(MaxAbsError(roll, [&] {
              std::vector<double> r;
              for (const auto& a : truth) r.push_back(a.roll_rad);
              return r;
            }()),
            1e-10);
  auto axis_error = [&](const GyroSeries& s) {
    double worst = 0.0;
    for (std::size_t k = 0; k < t.size(); ++k) {
      const Eigen::Matrix3d R = AttitudeNedFromGyro(ref, s.At(k));
      const double axis = std::acos(std::clamp(R.col(0).dot(attitude[k].col(0)), -1.0, 1.0));
      const double e1 = std::acos(std::clamp(R.col(1).dot(attitude[k].col(1)), -1.0, 1.0));
      worst = std::max({worst, axis, e1});
    }
    return worst;
  };
  std::mt19937_64 rng(8);
  // MARS: roll 360 deg per span, pitch and yaw 90 deg per span, 0.01 V noise.
  MarsParams mars;
  mars.pitch.rad_per_span = mars.yaw.rad_per_span = 90 * d;
  for (MarsChannelParams* c : {&mars.roll, &mars.pitch, &mars.yaw}) c->noise_sigma_V = 0.01;
  const GyroSeries sm = ConvertMars(mars, t, SimulateMarsVolts(mars.roll, roll, rng),
                                    SimulateMarsVolts(mars.pitch, pitch, rng),
                                    SimulateMarsVolts(mars.yaw, yaw, rng));
  EXPECT_LT(axis_error(sm), 6 * 0.01 * 72 * d);  // roll: 72 deg/V
  // MIDAS: quantised to 0.35 deg.
  MidasParams midas;
  std::vector<double> rc, pc, yc;
  for (std::size_t k = 0; k < t.size(); ++k) {
    rc.push_back(MidasCountFromAngle(midas.roll, roll[k]));
    pc.push_back(MidasCountFromAngle(midas.pitch, pitch[k]));
    yc.push_back(MidasCountFromAngle(midas.yaw, yaw[k]));
  }
  const GyroSeries si = ConvertMidas(midas, t, rc, pc, yc);
  EXPECT_LT(axis_error(si), 3 * 180.0 / 1024 * d);
  EXPECT_EQ(si.roll.swaps.size(), 0u);  // 0 .. 200 deg: no wrap
  // ACS 10380 (roll within +-170 deg: use the first 8 s).
  const AcsParams acs = AcsParams::Default(AcsModel::k10380);
  std::vector<GyroAngles> acs_truth(truth.begin(), truth.begin() + 800);
  const std::vector<double> t8(t.begin(), t.begin() + 800);
  const GyroSeries sa = ConvertAcs(acs, t8, SimulateAcs(acs, acs_truth, rng));
  for (std::size_t k = 0; k < t8.size(); ++k) {
    const Eigen::Matrix3d R = AttitudeNedFromGyro(ref, sa.At(k));
    EXPECT_LT((R - attitude[k]).norm(), 1e-10);
  }
}

}  // namespace
}  // namespace spinaxis
