// Appendix A extrema: times of a noisy sinusoid's maxima and minima, the mean Delta T_M (rotation
// rate), the noise-point test, Delta T_M flags, the tolerance test and k, and the axial channel's
// cone angle and beta_H (Eqs. 3.4.2-4/5).
#include "estimator/extrema.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

constexpr double kRate = 333.0;    // samples/s
constexpr double kPeriod = 0.175;  // [s]
constexpr double kAmp = 300.0;     // [mG]
constexpr double kPhase0 = 0.37;   // [rad]

struct Series {
  std::vector<double> t, v, bias;
};

// bias(t) + kAmp sin(2 pi t / kPeriod + kPhase0) + noise on [0, duration).
Series MakeSinusoid(double duration_s, double noise_mG, unsigned seed = 1) {
  Series s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, noise_mG);
  for (double t = 0.0; t < duration_s; t += 1.0 / kRate) {
    const double b = 10.0 + 0.05 * t - 0.001 * t * t;
    s.t.push_back(t);
    s.bias.push_back(b);
    s.v.push_back(b + kAmp * std::sin(2.0 * kPi * t / kPeriod + kPhase0) +
                  (noise_mG > 0 ? g(rng) : 0.0));
  }
  return s;
}

// Distance [s] from t to the nearest true maximum (or minimum) of the sinusoid.
double ErrorToTruth(double t, bool maximum) {
  const double quarter = maximum ? 0.25 : 0.75;
  const double cycles = t / kPeriod + kPhase0 / (2.0 * kPi) - quarter;
  return (cycles - std::round(cycles)) * kPeriod;
}

TEST(Extrema, NoisySinusoidTimesAndRotationPeriod) {
  const Series s = MakeSinusoid(60.0, 3.0);
  for (ExtremumKind kind : {ExtremumKind::kMaximum, ExtremumKind::kMinimum}) {
    ExtremaOptions o;
    o.kind = kind;
    o.assumed_period_s = kPeriod;
    const ExtremaResult r = FindExtrema(s.t, s.v, s.bias, o);
    EXPECT_GE(r.extrema.size(), 340u);  // 342.9 cycles in 60 s
    EXPECT_EQ(r.n_improper, 0u);
    EXPECT_EQ(r.n_delta_flagged, 0u);
    EXPECT_EQ(r.n_short_regions, 0u);
    double worst = 0.0;
    for (const Extremum& e : r.extrema) {
      worst = std::max(worst, std::abs(ErrorToTruth(e.t_s, kind == ExtremumKind::kMaximum)));
      // The half-wave parabola predicts about 0.980 of the amplitude.
      EXPECT_NEAR(std::abs(e.value - e.bias) / kAmp, 0.980, 0.015);
      EXPECT_GT(e.n_points, 25u);  // about 29 samples per half cycle
    }
    // Measured (the highest noisy sample) vs predicted: ~2% from the parabola plus up to ~2% of
    // noise, so the 4% test passes for most but not all regions at 3 mG of noise.
    EXPECT_LT(r.n_tolerance_failures, r.extrema.size() / 10);
    EXPECT_LT(worst, 0.01 * kPeriod);
    EXPECT_NEAR(r.mean_delta_t_s, kPeriod, 1e-4 * kPeriod);
    EXPECT_EQ(r.n_deltas_in_mean, r.extrema.size() - 1);
    std::printf(
        "[extrema] %s: %zu extrema, worst |T_M - truth| = %.2e s (%.4f periods), mean dT_M "
        "relative error %.1e, %zu fail the 4%% test\n",
        kind == ExtremumKind::kMaximum ? "max" : "min", r.extrema.size(), worst, worst / kPeriod,
        std::abs(r.mean_delta_t_s - kPeriod) / kPeriod, r.n_tolerance_failures);
  }
}

TEST(Extrema, BiasQuadraticOverloadAndMeanWindow) {
  const Series s = MakeSinusoid(20.0, 1.0);
  BiasQuadratic q;
  q.a = -0.001;
  q.b = 0.05;
  q.c = 10.0;
  ExtremaOptions o;
  o.mean_window = TimeInterval{5.0, 10.0};
  const ExtremaResult r = FindExtrema(s.t, s.v, q, o);
  const ExtremaResult all = FindExtrema(s.t, s.v, s.bias, ExtremaOptions{});
  EXPECT_EQ(r.extrema.size(), all.extrema.size());
  EXPECT_NEAR(r.n_deltas_in_mean, 5.0 / kPeriod - 1.0, 1.5);
  EXPECT_NEAR(r.mean_delta_t_s, kPeriod, 1e-3 * kPeriod);
}

TEST(Extrema, NoisePointTestKeepsASingleDipFromSplittingARegion) {
  const Series clean = MakeSinusoid(3.0, 0.0);
  const ExtremaResult base = FindExtrema(clean.t, clean.v, clean.bias, ExtremaOptions{});
  ASSERT_GE(base.extrema.size(), 10u);
  // Push one sample inside the 5th maximum region below the bias, well away from its ends.
  const Extremum& target = base.extrema[5];
  const size_t mid = (target.first_index + target.last_index) / 2 + 4;
  Series one = clean;
  one.v[mid] = one.bias[mid] - 50.0;
  const ExtremaResult r1 = FindExtrema(one.t, one.v, one.bias, ExtremaOptions{});
  ASSERT_EQ(r1.extrema.size(), base.extrema.size());
  EXPECT_EQ(r1.extrema[5].n_noise_points, 1u);
  EXPECT_EQ(r1.extrema[5].n_points, target.n_points - 1);
  EXPECT_NEAR(r1.extrema[5].t_s, target.t_s, 1e-3 * kPeriod);
  for (size_t i = 0; i < base.extrema.size(); ++i) {
    if (i != 5) {
      EXPECT_EQ(r1.extrema[i].n_noise_points, 0u);
    }
  }
  // Two consecutive samples below are a real crossing for the test: the region splits.
  Series two = one;
  two.v[mid + 1] = two.bias[mid + 1] - 50.0;
  const ExtremaResult r2 = FindExtrema(two.t, two.v, two.bias, ExtremaOptions{});
  EXPECT_EQ(r2.extrema.size() + r2.n_short_regions, base.extrema.size() + 1);
  // A single spike above the bias in a minimum half is a 1-sample region: too short to fit.
  Series spike = clean;
  const size_t in_min = (target.last_index + base.extrema[6].first_index) / 2;
  spike.v[in_min] = spike.bias[in_min] + 50.0;
  const ExtremaResult rs = FindExtrema(spike.t, spike.v, spike.bias, ExtremaOptions{});
  EXPECT_EQ(rs.extrema.size(), base.extrema.size());
  EXPECT_EQ(rs.n_short_regions, 1u);
}

TEST(Extrema, DeltaOutsideTheAssumedPeriodIsFlagged) {
  Series s = MakeSinusoid(5.0, 1.0);
  // Flatten one cycle below the bias: one maximum is missing, the next delta is two periods.
  for (size_t i = 0; i < s.t.size(); ++i) {
    if (s.t[i] > 2.0 && s.t[i] < 2.0 + kPeriod) s.v[i] = s.bias[i] - 100.0;
  }
  ExtremaOptions o;
  o.assumed_period_s = kPeriod;
  const ExtremaResult r = FindExtrema(s.t, s.v, s.bias, o);
  EXPECT_EQ(r.n_delta_flagged, 1u);
  size_t seen = 0;
  for (const Extremum& e : r.extrema) {
    if (e.delta_flagged) {
      ++seen;
      EXPECT_NEAR(e.delta_t_s, 2.0 * kPeriod, 0.01);
    }
  }
  EXPECT_EQ(seen, 1u);
  EXPECT_NEAR(r.mean_delta_t_s, kPeriod, 1e-3 * kPeriod);  // the flagged delta is left out
  EXPECT_TRUE(std::isnan(r.extrema.front().delta_t_s));
}

TEST(Extrema, ToleranceTestAndChosenK) {
  // A peaked wave (sin^3): a parabola over the whole half-cycle misses its top by 25%, far more
  // than 4%; narrowing the region with k (to about the top 70%) brings it inside.
  Series s;
  for (double t = 0.0; t < 5.0; t += 1.0 / kRate) {
    const double w = std::sin(2.0 * kPi * t / kPeriod);
    s.t.push_back(t);
    s.bias.push_back(0.0);
    s.v.push_back(kAmp * w * w * w);
  }
  const ExtremaResult k0 = FindExtrema(s.t, s.v, s.bias, ExtremaOptions{});
  ASSERT_GT(k0.extrema.size(), 20u);
  EXPECT_EQ(k0.n_tolerance_failures, k0.extrema.size() - k0.n_improper);
  EXPECT_GT(k0.extrema[3].relative_deviation, 0.04);
  ExtremaOptions o;
  o.choose_k = true;
  const ExtremaResult chosen = FindExtrema(s.t, s.v, s.bias, o);
  EXPECT_GT(chosen.k_used, 0.15 * kAmp);
  EXPECT_EQ(chosen.n_tolerance_failures, 0u);
  EXPECT_GT(chosen.extrema.size(), 20u);
  ExtremaOptions given;
  given.k = chosen.k_used;
  const ExtremaResult again = FindExtrema(s.t, s.v, s.bias, given);
  EXPECT_EQ(again.extrema.size(), chosen.extrema.size());
  for (const Extremum& e : chosen.extrema) EXPECT_GT(e.measured, chosen.k_used);
  std::printf("[extrema] sin^3: k = 0 deviation %.3f; chosen k = %.1f mG (%.2f of amplitude)\n",
              k0.extrema[3].relative_deviation, chosen.k_used, chosen.k_used / kAmp);
  // On a sinusoid, choose_k keeps k = 0: every half-wave fit already passes.
  const Series sin = MakeSinusoid(3.0, 1.0);
  EXPECT_EQ(FindExtrema(sin.t, sin.v, sin.bias, o).k_used, 0.0);
}

TEST(Extrema, OptionAndInputErrors) {
  const Series s = MakeSinusoid(1.0, 0.0);
  ExtremaOptions o;
  o.k = -1.0;
  EXPECT_THROW(FindExtrema(s.t, s.v, s.bias, o), InputError);
  o = ExtremaOptions{};
  o.min_region_points = 2;
  EXPECT_THROW(FindExtrema(s.t, s.v, s.bias, o), InputError);
  std::vector<double> b = s.bias;
  b.pop_back();
  EXPECT_THROW(FindExtrema(s.t, s.v, b, ExtremaOptions{}), InputError);
  std::vector<double> t = s.t;
  t[5] = t[4];
  EXPECT_THROW(FindExtrema(t, s.v, s.bias, ExtremaOptions{}), InputError);
}

// ---- Axial channel ----

TEST(ConeAngles, RoundTripOfEquations342_4And5) {
  for (double alpha_deg : {1.0, 5.0, 15.0, 30.0}) {
    for (double beta_deg : {35.0, 60.0, 100.0, 140.0}) {
      const double a = DegToRad(alpha_deg), b = DegToRad(beta_deg);
      const ConeAngles c = ConeAnglesFromAxialExtrema(std::cos(b - a), std::cos(b + a));
      EXPECT_NEAR(c.alpha_rad, a, 1e-12) << alpha_deg << " " << beta_deg;
      EXPECT_NEAR(c.beta_h_rad, b, 1e-12) << alpha_deg << " " << beta_deg;
      EXPECT_FALSE(c.clamped);
    }
  }
  // A cone containing the field (alpha > beta_H): the two come back swapped, as documented.
  const ConeAngles swapped =
      ConeAnglesFromAxialExtrema(std::cos(DegToRad(20.0 - 30.0)), std::cos(DegToRad(20.0 + 30.0)));
  EXPECT_NEAR(RadToDeg(swapped.alpha_rad), 20.0, 1e-10);
  EXPECT_NEAR(RadToDeg(swapped.beta_h_rad), 30.0, 1e-10);
  const ConeAngles clamped = ConeAnglesFromAxialExtrema(1.0 + 1e-6, 0.5);
  EXPECT_TRUE(clamped.clamped);
  EXPECT_NEAR(RadToDeg(clamped.beta_h_rad), 30.0, 1e-9);
}

TEST(ConeAngles, AxialChannelGivesConeAngleAndPrecessionPeriod) {
  // h = cos(beta) cos(alpha) + sin(beta) sin(alpha) cos(2 pi t / P_p), Eq. (3.4.2-1) at constant
  // spin-averaged geometry, plus noise; the bias is its mean line.
  const double alpha = DegToRad(12.0), beta = DegToRad(58.0), pp = 2.5;
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0.0, 1e-3);
  std::vector<double> t, h, bias;
  for (double tt = 0.0; tt < 60.0; tt += 1.0 / kRate) {
    t.push_back(tt);
    bias.push_back(std::cos(beta) * std::cos(alpha));
    h.push_back(bias.back() +
                std::sin(beta) * std::sin(alpha) * std::cos(2.0 * kPi * tt / pp + 0.2) + g(rng));
  }
  ExtremaOptions o;
  o.assumed_period_s = pp;
  const AxialAnalysis k0 = AnalyzeAxialChannel(t, h, bias, o);
  EXPECT_GE(k0.cones.size(), 45u);
  EXPECT_NEAR(k0.precession_period_s, pp, 1e-3 * pp);
  // With k = 0 the half-wave parabola under-reads the swing by ~2%: a small bias in alpha.
  const double err0 = RadToDeg(k0.mean_alpha_rad - alpha);
  EXPECT_LT(std::abs(err0), 0.5);
  // Narrowing the regions to the top half of the swing (k given) removes most of it.
  o.k = 0.5 * std::sin(beta) * std::sin(alpha);
  const AxialAnalysis kh = AnalyzeAxialChannel(t, h, bias, o);
  const double errh = RadToDeg(kh.mean_alpha_rad - alpha);
  EXPECT_LT(std::abs(errh), 0.1);
  EXPECT_LT(std::abs(errh), std::abs(err0));
  EXPECT_NEAR(RadToDeg(kh.mean_beta_h_rad), 58.0, 0.1);
  EXPECT_NEAR(kh.precession_period_s, pp, 1e-3 * pp);
  for (const ConeAngleEstimate& c : kh.cones) {
    EXPECT_GT(c.h_max, c.h_min);
    EXPECT_NEAR(std::abs(c.t_max_s - c.t_min_s), pp / 2.0, 0.05 * pp);
  }
  std::printf(
      "[extrema] axial: alpha error k=0 %.3f deg, k=half swing %.3f deg; beta_H %.3f deg; "
      "precession period %.5f s (truth %.5f)\n",
      err0, errh, RadToDeg(kh.mean_beta_h_rad), kh.precession_period_s, pp);
}

}  // namespace
}  // namespace spinaxis
