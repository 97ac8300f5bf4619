// Tests of estimator/signal.h: the spike finder under a motor line.
#include "estimator/signal.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "models/frames.h"

namespace spinaxis {
namespace {

constexpr double kDt = 1.0 / 333.0;  // [s]
constexpr double kLineHz = 50.0;

// A lateral channel of the preset: 2.4 V offset, the 5.7 Hz spin at 1.5 V, a drifting 50 Hz line
// at 0.3 V (its frequency 0.3 Hz off the finder's) and 2 mV white noise [V].
std::vector<double> Channel(size_t n, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, 0.002);
  std::vector<double> v(n);
  for (size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * kDt;
    v[i] = 2.4 + 1.5 * std::sin(2.0 * kPi * 5.7 * t) + 0.3 * std::sin(2.0 * kPi * (kLineHz + 0.3) * t + 1.0) +
           noise(*rng);
  }
  return v;
}

TEST(DespikeChannel, SingleAdjacentAndOneApartSpikesAreTakenOutToTheNoise) {
  std::mt19937_64 rng(7);
  const std::vector<double> truth = Channel(6000, &rng);
  std::vector<double> v = truth;
  // Spikes of both signs: alone, two adjacent, two one apart (the pair whose largest prediction
  // error falls on the good sample between them), three in five samples.
  const std::vector<std::pair<size_t, double>> spikes = {
      {500, 0.5}, {1200, -0.5}, {1201, 0.4}, {2000, -0.5}, {2002, -0.5}, {3000, 0.5}, {3002, 0.5},
      {4000, 0.6}, {4002, -0.3}, {4004, 0.5}, {5000, 0.05}};
  for (const auto& [i, a] : spikes) v[i] += a;
  const DespikedChannel d = DespikeChannel(v, kLineHz, kDt, {}, 0.02);
  EXPECT_EQ(d.spikes, spikes.size());
  for (const auto& [i, a] : spikes) {
    EXPECT_TRUE(d.fitted[i]) << "spike at " << i;
    EXPECT_NEAR(d.values[i], truth[i], 0.01) << "spike at " << i << " of " << a << " V";
  }
  size_t wrong = 0;
  for (size_t i = 0; i < v.size(); ++i) {
    bool spiked = false;
    for (const auto& s : spikes) spiked = spiked || s.first == i;
    if (!spiked && (d.fitted[i] || d.values[i] != v[i])) ++wrong;
    if (d.flagged[i]) ++wrong;
  }
  EXPECT_EQ(wrong, 0u);
}

TEST(DespikeChannel, AStepIsNotASpikeAndInvalidSamplesAreReplaced) {
  std::mt19937_64 rng(8);
  std::vector<double> v = Channel(3000, &rng);
  for (size_t i = 1500; i < v.size(); ++i) v[i] += 1.0;  // a telemetry level shift
  std::vector<char> invalid(v.size(), 0);
  invalid[700] = 1;
  const double before = v[700];
  v[700] = 5.0;  // beyond the curve
  const DespikedChannel d = DespikeChannel(v, kLineHz, kDt, invalid, 0.02);
  EXPECT_TRUE(d.flagged[700]);
  EXPECT_NEAR(d.values[700], before, 0.5);  // the median of its neighbours, not the 5 V
  // The step is flagged around 1500, not explained by spikes.
  bool flagged_step = false;
  for (size_t i = 1495; i < 1505; ++i) flagged_step = flagged_step || d.flagged[i];
  EXPECT_TRUE(flagged_step);
  for (size_t i = 1490; i < 1510; ++i) EXPECT_EQ(d.values[i], v[i]) << i;
}

// A lateral channel in the field domain [mG]: 300 mG of spin at 5.7 Hz, a 35 mG line 0.3 Hz off
// the filler's 50 Hz, 0.5 mG of noise.
std::vector<double> LateralField(const std::vector<double>& t, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, 0.5);
  std::vector<double> v;
  for (double ti : t)
    v.push_back(20.0 + 300.0 * std::sin(2.0 * kPi * 5.7 * ti) + 35.0 * std::sin(2.0 * kPi * 50.3 * ti + 0.4) +
                noise(*rng));
  return v;
}

TEST(FillGaps, GapsUpTo16RowsAreFilledToAFewNoiseSigmasAndLongerOnesBridged) {
  std::mt19937_64 rng(11);
  std::vector<double> t_all;
  for (int k = 0; k < 4000; ++k) t_all.push_back(10.0 + k * kDt);
  const std::vector<double> truth = LateralField(t_all, &rng);
  // Gaps of 1, 4, 10 and 16 rows (filled) and of 30 (bridged).
  const std::vector<std::pair<int, int>> gaps = {{500, 1}, {1000, 4}, {1600, 10}, {2200, 16}, {3000, 30}};
  std::vector<double> t, v;
  for (int k = 0; k < 4000; ++k) {
    bool dropped = false;
    for (const auto& [g, len] : gaps) dropped = dropped || (k >= g && k < g + len);
    if (dropped) continue;
    t.push_back(t_all[static_cast<size_t>(k)]);
    v.push_back(truth[static_cast<size_t>(k)]);
  }
  const GapFilledSeries f = FillGaps(t, {v}, kDt, kLineHz, 16, 5.0);
  ASSERT_TRUE(f.on_grid);
  ASSERT_EQ(f.t_s.size(), t_all.size());
  EXPECT_EQ(f.gaps_filled, 4u);
  EXPECT_EQ(f.gaps_bridged, 1u);
  double worst = 0.0;
  for (size_t k = 0; k < t_all.size(); ++k) {
    EXPECT_NEAR(f.t_s[k], t_all[k], 1e-9);
    const bool long_gap = k >= 3000 && k < 3030;
    bool in_gap = false;
    for (const auto& [g, len] : gaps) in_gap = in_gap || (k >= static_cast<size_t>(g) && k < static_cast<size_t>(g + len));
    EXPECT_EQ(f.unfilled[k] != 0, long_gap) << k;
    EXPECT_EQ(f.filled[k] != 0, in_gap && !long_gap) << k;
    if (!in_gap) {
      EXPECT_EQ(f.values[0][k], truth[k]) << k;
    }
    if (f.filled[k]) worst = std::max(worst, std::abs(f.values[0][k] - truth[k]));
  }
  // Measured: 2.2 mG at most, on the 16-row gap (the noise is 0.5 mG; a line across those 48 ms
  // of a 300 mG spin would miss by ~100 mG).
  EXPECT_LT(worst, 3.0);
  // Times off the grid: returned as given.
  std::vector<double> t_off = t;
  t_off[100] += 0.4 * kDt;
  const GapFilledSeries g = FillGaps(t_off, {v}, kDt, kLineHz, 16, 5.0);
  EXPECT_FALSE(g.on_grid);
  EXPECT_EQ(g.t_s.size(), t.size());
}

}  // namespace
}  // namespace spinaxis
