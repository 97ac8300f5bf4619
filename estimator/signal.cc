// \brief Signal-processing helpers (see signal.h).
#include "estimator/signal.h"

#include <algorithm>
#include <cmath>

#include "models/frames.h"

namespace spinaxis {

std::vector<double> LowpassKernel(double cutoff_hz, double sample_rate_hz, int half_taps) {
  std::vector<double> h(2 * half_taps + 1);
  const double fc = cutoff_hz / sample_rate_hz;  // cycles per sample
  double sum = 0.0;
  for (int k = -half_taps; k <= half_taps; ++k) {
    const double x = 2.0 * fc * k;
    const double sinc = k == 0 ? 1.0 : std::sin(kPi * x) / (kPi * x);
    const double r = half_taps == 0 ? 0.5 : static_cast<double>(k + half_taps) / (2.0 * half_taps);
    const double w = 0.42 - 0.5 * std::cos(2.0 * kPi * r) + 0.08 * std::cos(4.0 * kPi * r);
    h[k + half_taps] = 2.0 * fc * sinc * w;
    sum += h[k + half_taps];
  }
  for (double& v : h) v /= sum;
  return h;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - static_cast<double>(i)) * (v[j] - v[i]);
}

}  // namespace spinaxis
