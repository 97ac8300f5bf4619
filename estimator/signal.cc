// \brief Signal-processing helpers (see signal.h).
#include "estimator/signal.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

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

int SamplesAtRate(int samples_at_reference, double sample_rate_hz, int max_samples) {
  const double n = std::round(samples_at_reference * sample_rate_hz / kReferenceTelemetryRateHz);
  if (!(n >= 1.0)) return 1;  // also a NaN rate
  return n >= max_samples ? max_samples : static_cast<int>(n);
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - static_cast<double>(i)) * (v[j] - v[i]);
}

namespace {

double Median4(double a, double b, double c, double d) {
  double v[4] = {a, b, c, d};
  std::sort(v, v + 4);
  return 0.5 * (v[1] + v[2]);
}

}  // namespace

DespikedChannel DespikeChannel(const std::vector<double>& v, double line_hz, double dt_s,
                               const std::vector<char>& invalid, double min_limit) {
  constexpr double kRobustSigmas = 8.0;
  constexpr size_t kMaxSpikesPerCluster = 3;
  // Longer clusters are flagged without a fit (two single spikes 8 samples apart make one of 17).
  constexpr size_t kMaxClusterPositions = 24;
  const size_t n = v.size();
  DespikedChannel out;
  out.values = v;
  out.flagged.assign(n, 0);
  out.fitted.assign(n, 0);
  for (size_t i = 0; i < n && i < invalid.size(); ++i) out.flagged[i] = invalid[i] ? 1 : 0;
  if (n < 5) return out;
  const double c = std::cos(2.0 * kPi * line_hz * dt_s);
  const double w1 = 2.0 + 2.0 * c, w0 = 2.0 + 4.0 * c;
  const bool annihilate = std::abs(w0) > 0.5;
  std::vector<double> d(n, 0.0);
  for (size_t i = 2; i + 2 < n; ++i)
    d[i] = annihilate ? (v[i - 2] - w1 * (v[i - 1] + v[i + 1]) + w0 * v[i] + v[i + 2]) / w0
                      : v[i] - Median4(v[i - 2], v[i - 1], v[i + 1], v[i + 2]);
  std::vector<double> absd;
  for (size_t i = 2; i + 2 < n; i += 7) absd.push_back(std::abs(d[i]));
  const double limit = std::max(kRobustSigmas * 1.4826 * Percentile(absd, 0.5), min_limit);
  if (annihilate) {
    const double g[5] = {1.0 / w0, -w1 / w0, 1.0, -w1 / w0, 1.0 / w0};  // y at p-2..p+2 of a unit spike at p
    size_t i = 2;
    while (i + 2 < n) {
      if (!(std::abs(d[i]) > limit)) {
        ++i;
        continue;
      }
      // The cluster: rows above the limit with gaps of at most 4 (a spike's reach on y).
      size_t a = i, b = i;
      for (size_t k = i + 1; k + 2 < n && k <= b + 4; ++k)
        if (std::abs(d[k]) > limit) b = k;
      i = b + 1;
      const size_t p_lo = std::max<size_t>(a, 4) - 2, p_hi = std::min(b + 2, n - 3);
      const size_t r_lo = std::max<size_t>(p_lo, 4) - 2, r_hi = std::min(p_hi + 2, n - 3);
      const int rows = static_cast<int>(r_hi - r_lo + 1);
      Eigen::VectorXd y(rows);
      for (int r = 0; r < rows; ++r) y(r) = d[r_lo + static_cast<size_t>(r)];
      auto column = [&](size_t p) {
        Eigen::VectorXd col = Eigen::VectorXd::Zero(rows);
        for (int k = -2; k <= 2; ++k) {
          const long r = static_cast<long>(p) + k - static_cast<long>(r_lo);
          if (r >= 0 && r < rows) col(r) = g[k + 2];
        }
        return col;
      };
      // The least-squares fit of spikes at `at`: amplitudes and the residual left on y.
      auto fit = [&](const std::vector<size_t>& at, Eigen::VectorXd* amp, Eigen::VectorXd* residual) {
        Eigen::MatrixXd G(rows, static_cast<int>(at.size()));
        for (size_t k = 0; k < at.size(); ++k) G.col(static_cast<int>(k)) = column(at[k]);
        *amp = G.colPivHouseholderQr().solve(y);
        *residual = y - G * *amp;
      };
      // Every set of 1, 2, then 3 positions, the smallest residual of each size (two spikes one
      // apart look like one spike between them plus more to a greedy choice). More spikes than
      // that in one cluster are no longer spikes (a level shift needs 4 or more).
      std::vector<size_t> chosen;
      Eigen::VectorXd amp, residual = y;
      const size_t m = p_hi - p_lo + 1;
      for (size_t size = 1; m <= kMaxClusterPositions && size <= std::min(kMaxSpikesPerCluster, m) &&
                            residual.cwiseAbs().maxCoeff() > limit;
           ++size) {
        std::vector<size_t> idx(size);
        for (size_t k = 0; k < size; ++k) idx[k] = k;
        double best_norm = INFINITY;
        while (true) {
          std::vector<size_t> at(size);
          for (size_t k = 0; k < size; ++k) at[k] = p_lo + idx[k];
          Eigen::VectorXd a_try, r_try;
          fit(at, &a_try, &r_try);
          if (r_try.squaredNorm() < best_norm) {
            best_norm = r_try.squaredNorm();
            chosen = at;
            amp = a_try;
            residual = r_try;
          }
          size_t k = size;  // the next combination of `size` of the m positions
          while (k > 0 && idx[k - 1] == m - size + k - 1) --k;
          if (k == 0) break;
          ++idx[k - 1];
          for (size_t j = k; j < size; ++j) idx[j] = idx[j - 1] + 1;
        }
      }
      if (residual.cwiseAbs().maxCoeff() > limit) {  // not spikes: flag the cluster, change nothing
        for (size_t p = p_lo; p <= p_hi; ++p) out.flagged[p] = 1;
        continue;
      }
      for (size_t k = 0; k < chosen.size(); ++k) {
        out.values[chosen[k]] = v[chosen[k]] - amp(static_cast<int>(k));
        out.fitted[chosen[k]] = 1;
        ++out.spikes;
      }
    }
  } else {
    for (size_t i = 3; i + 3 < n; ++i) {
      const bool peak = std::abs(d[i]) >= std::abs(d[i - 1]) && std::abs(d[i]) >= std::abs(d[i + 1]);
      if (!(peak && std::abs(d[i]) > limit)) continue;
      out.values[i] = v[i] - d[i];
      out.fitted[i] = 1;
      ++out.spikes;
    }
  }
  for (size_t i = 2; i + 2 < n && i < invalid.size(); ++i)
    if (invalid[i] && !out.fitted[i])
      out.values[i] = Median4(out.values[i - 2], out.values[i - 1], out.values[i + 1], out.values[i + 2]);
  return out;
}

namespace {

// The dominant frequency [Hz] of v on the present rows within +-span rows of [g0, g1), from its
// crossings of the mean with hysteresis (+-0.3 sigma, so that the line does not add crossings);
// 0 when fewer than 4 crossings (a slow channel).
double CrossingFrequency(const std::vector<double>& t, const std::vector<double>& v, const std::vector<char>& present,
                         size_t g0, size_t g1, size_t span) {
  const size_t lo = g0 > span ? g0 - span : 0, hi = std::min(v.size(), g1 + span);
  double sum = 0.0, sum2 = 0.0;
  size_t count = 0;
  for (size_t r = lo; r < hi; ++r)
    if (present[r]) {
      sum += v[r];
      sum2 += v[r] * v[r];
      ++count;
    }
  if (count < 20) return 0.0;
  const double mean = sum / static_cast<double>(count);
  const double sd = std::sqrt(std::max(sum2 / static_cast<double>(count) - mean * mean, 0.0));
  int state = 0, crossings = 0;
  double t_first = 0.0, t_last = 0.0;
  for (size_t r = lo; r < hi; ++r) {
    if (!present[r]) continue;
    const double x = v[r] - mean;
    const int s = x > 0.3 * sd ? 1 : (x < -0.3 * sd ? -1 : 0);
    if (s == 0 || s == state) continue;
    if (state != 0) {
      if (crossings == 0) t_first = t[r];
      t_last = t[r];
      ++crossings;
    }
    state = s;
  }
  if (crossings < 4 || !(t_last > t_first)) return 0.0;
  return 0.5 * static_cast<double>(crossings - 1) / (t_last - t_first);
}

}  // namespace

GapFilledSeries FillGaps(const std::vector<double>& t_s, const std::vector<std::vector<double>>& channels,
                         double dt_s, double line_hz, int max_gap, double outlier_limit) {
  constexpr long kSide = 16, kMinSide = 8;
  constexpr size_t kFrequencySpan = 160;  // rows each side for the spin frequency
  GapFilledSeries out;
  const size_t n = t_s.size();
  auto as_given = [&] {
    out.t_s = t_s;
    out.values = channels;
    out.filled.assign(n, 0);
    out.unfilled.assign(n, 0);
    out.on_grid = false;
    return out;
  };
  if (n < 2 || !(dt_s > 0.0)) return as_given();
  std::vector<long> k(n);
  for (size_t i = 0; i < n; ++i) {
    const double u = (t_s[i] - t_s[0]) / dt_s;
    k[i] = std::lround(u);
    if (!(std::abs(u - static_cast<double>(k[i])) <= 0.25) || (i > 0 && k[i] <= k[i - 1])) return as_given();
  }
  const size_t m = static_cast<size_t>(k.back()) + 1;
  if (m > 2 * n) return as_given();  // more dropped than present: no grid worth filling
  out.on_grid = true;
  out.t_s.resize(m);
  for (size_t j = 0; j < m; ++j) out.t_s[j] = t_s[0] + static_cast<double>(j) * dt_s;
  std::vector<char> present(m, 0);
  out.values.assign(channels.size(), std::vector<double>(m, NAN));
  for (size_t i = 0; i < n; ++i) {
    const size_t j = static_cast<size_t>(k[i]);
    present[j] = 1;
    out.t_s[j] = t_s[i];
    for (size_t c = 0; c < channels.size(); ++c) out.values[c][j] = channels[c][i];
  }
  out.filled.assign(m, 0);
  out.unfilled.assign(m, 0);
  const double w_line = 2.0 * kPi * line_hz;
  size_t j = 0;
  while (j < m) {
    if (present[j]) {
      ++j;
      continue;
    }
    const size_t g0 = j;
    while (j < m && !present[j]) ++j;
    const size_t g1 = j;  // the gap is [g0, g1); g0 > 0 and g1 < m (the ends are present)
    std::vector<size_t> rows;
    long left = 0, right = 0;
    for (long r = static_cast<long>(g0) - 1; r >= 0 && r >= static_cast<long>(g0) - kSide; --r)
      if (present[static_cast<size_t>(r)]) {
        rows.push_back(static_cast<size_t>(r));
        ++left;
      }
    for (size_t r = g1; r < m && r < g1 + kSide; ++r)
      if (present[r]) {
        rows.push_back(r);
        ++right;
      }
    const double t_mid = 0.5 * (out.t_s[g0] + out.t_s[g1 - 1]);
    for (size_t c = 0; c < channels.size(); ++c) {
      std::vector<double>& v = out.values[c];
      // Model: a cubic, the spin (when the channel has one) and the line, each sinusoid with a
      // linearly varying amplitude.
      const double w_spin = 2.0 * kPi * CrossingFrequency(out.t_s, v, present, g0, g1, kFrequencySpan);
      const int terms = w_spin > 0.0 ? 12 : 8;
      auto basis = [&](double t, double* b) {
        const double tau = t - t_mid, u = tau / (kSide * dt_s);
        b[0] = 1.0;
        b[1] = u;
        b[2] = u * u;
        b[3] = u * u * u;
        b[4] = std::cos(w_line * tau);
        b[5] = std::sin(w_line * tau);
        b[6] = u * b[4];
        b[7] = u * b[5];
        if (terms == 12) {
          b[8] = std::cos(w_spin * tau);
          b[9] = std::sin(w_spin * tau);
          b[10] = u * b[8];
          b[11] = u * b[9];
        }
      };
      bool ok = static_cast<long>(g1 - g0) <= max_gap && left >= kMinSide && right >= kMinSide;
      std::vector<size_t> use = rows;
      Eigen::VectorXd coef;
      for (int attempt = 0; ok && attempt < 4; ++attempt) {
        if (static_cast<int>(use.size()) < terms + 8) {
          ok = false;
          break;
        }
        Eigen::MatrixXd A(static_cast<int>(use.size()), terms);
        Eigen::VectorXd y(static_cast<int>(use.size()));
        for (size_t r = 0; r < use.size(); ++r) {
          double b[12];
          basis(out.t_s[use[r]], b);
          for (int q = 0; q < terms; ++q) A(static_cast<int>(r), q) = b[q];
          y(static_cast<int>(r)) = v[use[r]];
        }
        coef = A.colPivHouseholderQr().solve(y);
        const Eigen::VectorXd res = (y - A * coef).cwiseAbs();
        int worst = 0;
        if (!(res.maxCoeff(&worst) > outlier_limit)) break;
        if (attempt == 3) ok = false;
        use.erase(use.begin() + worst);
      }
      if (ok && coef.allFinite()) {
        double b[12];
        for (size_t r = g0; r < g1; ++r) {
          basis(out.t_s[r], b);
          v[r] = 0.0;
          for (int q = 0; q < terms; ++q) v[r] += coef(q) * b[q];
          out.filled[r] = 1;
        }
      } else {
        for (size_t r = g0; r < g1; ++r) {
          const double u = static_cast<double>(r - g0 + 1) / static_cast<double>(g1 - g0 + 1);
          v[r] = v[g0 - 1] + u * (v[g1] - v[g0 - 1]);
          out.unfilled[r] = 1;
        }
      }
    }
  }
  for (size_t r = 0; r < m; ++r)
    if (out.unfilled[r]) out.filled[r] = 0;  // a row any channel could only bridge is unfilled
  for (size_t r = 0; r < m; ++r) {
    if (out.filled[r] && (r == 0 || !out.filled[r - 1])) ++out.gaps_filled;
    if (out.unfilled[r] && (r == 0 || !out.unfilled[r - 1])) ++out.gaps_bridged;
  }
  return out;
}

}  // namespace spinaxis
