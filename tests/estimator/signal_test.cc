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

}  // namespace
}  // namespace spinaxis
