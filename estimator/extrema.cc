// \brief Appendix A extrema, Delta T_M and the axial cone angles (see extrema.h).
#include "estimator/extrema.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void CheckSeries(const std::vector<double>& t, const std::vector<double>& v,
                 const std::vector<double>& bias) {
  if (v.size() != t.size() || bias.size() != t.size()) {
    std::ostringstream msg;
    msg << "extrema: " << t.size() << " times, " << v.size() << " values and " << bias.size()
        << " bias values; the lengths must agree";
    throw InputError(msg.str());
  }
  for (size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]) || (i > 0 && !(t[i] > t[i - 1]))) {
      std::ostringstream msg;
      msg << "extrema: times must be finite and strictly increasing; sample " << i
          << " has t = " << t[i] << " s";
      throw InputError(msg.str());
    }
  }
}

/// Signed distance above the acceptance level: > 0 inside a region. Non-finite -> -inf (below).
double Excess(double v, double b, double k, double sign) {
  const double d = sign * (v - b) - k;
  return std::isfinite(d) ? d : -std::numeric_limits<double>::infinity();
}

double InterpolateAt(const std::vector<double>& t, const std::vector<double>& y, double t_q) {
  const size_t hi = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), t_q) - t.begin());
  if (hi == 0) return y.front();
  if (hi >= t.size()) return y.back();
  const double w = (t_q - t[hi - 1]) / (t[hi] - t[hi - 1]);
  return y[hi - 1] + w * (y[hi] - y[hi - 1]);
}

/// Least-squares parabola of the stored samples and the tolerance test.
Extremum FitRegion(const std::vector<double>& t, const std::vector<double>& v,
                   const std::vector<double>& bias, const std::vector<size_t>& stored, double sign,
                   const ExtremaOptions& options) {
  Extremum e;
  e.first_index = stored.front();
  e.last_index = stored.back();
  e.n_points = stored.size();
  double t0 = 0.0;
  for (size_t i : stored) t0 += t[i];
  t0 /= static_cast<double>(stored.size());
  e.fit_t0_s = t0;
  // Normal equations of [1, s, s^2], s = t - t0 (3x3, well conditioned after centring).
  Eigen::Matrix3d n = Eigen::Matrix3d::Zero();
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  e.measured = v[stored.front()];
  for (size_t i : stored) {
    const double s = t[i] - t0;
    const Eigen::Vector3d phi(1.0, s, s * s);
    n.noalias() += phi * phi.transpose();
    r += v[i] * phi;
    if (sign * v[i] > sign * e.measured) e.measured = v[i];
  }
  const Eigen::Vector3d c = n.ldlt().solve(r);
  e.fit_c = c(0);
  e.fit_b = c(1);
  e.fit_a = c(2);
  const double t_first = t[e.first_index], t_last = t[e.last_index];
  if (e.fit_a != 0.0 && std::isfinite(e.fit_a)) {
    e.t_s = t0 - e.fit_b / (2.0 * e.fit_a);
    e.value = e.fit_c - e.fit_b * e.fit_b / (4.0 * e.fit_a);
  } else {
    e.t_s = kNaN;
    e.value = kNaN;
  }
  e.proper = std::isfinite(e.t_s) && sign * e.fit_a < 0.0 && e.t_s >= t_first && e.t_s <= t_last;
  e.bias = e.proper ? InterpolateAt(t, bias, e.t_s) : kNaN;
  const double ref = options.tolerance_reference == ToleranceReference::kAmplitudeAboveBias
                         ? std::abs(e.value - e.bias)
                         : std::abs(e.value);
  e.relative_deviation = e.proper && ref > 0.0 ? std::abs(e.measured - e.value) / ref : kNaN;
  e.within_tolerance = e.proper && e.relative_deviation <= options.tolerance;
  return e;
}

/// One pass of Appendix A.B-C with a given k (no Delta T_M yet).
ExtremaResult Scan(const std::vector<double>& t, const std::vector<double>& v,
                   const std::vector<double>& bias, const ExtremaOptions& options, double k) {
  ExtremaResult res;
  res.kind = options.kind;
  res.k_used = k;
  const double sign = options.kind == ExtremumKind::kMaximum ? 1.0 : -1.0;
  const size_t n = t.size();
  std::vector<double> d(n);
  for (size_t i = 0; i < n; ++i) d[i] = Excess(v[i], bias[i], k, sign);

  bool storing = false;
  std::vector<size_t> stored;
  size_t noise = 0;
  auto close_region = [&]() {
    if (stored.size() >= options.min_region_points) {
      Extremum e = FitRegion(t, v, bias, stored, sign, options);
      e.n_noise_points = noise;
      if (!e.proper) ++res.n_improper;
      if (e.proper && !e.within_tolerance) ++res.n_tolerance_failures;
      res.extrema.push_back(e);
    } else {
      ++res.n_short_regions;
    }
    stored.clear();
    noise = 0;
    storing = false;
  };
  for (size_t i = 1; i < n; ++i) {
    if (!storing) {
      if (d[i] > 0.0 && d[i - 1] <= 0.0) {
        storing = true;
        stored.assign(1, i);
        noise = 0;
      }
      continue;
    }
    if (d[i] < 0.0 && d[i - 1] >= 0.0) {   // necessary condition for the end
      if (i + 1 < n && d[i + 1] >= 0.0) {  // V_i is a noise point: discard it, keep summing
        ++noise;
        continue;
      }
      close_region();
      continue;
    }
    stored.push_back(i);
  }
  if (storing) res.n_unclosed_regions = 1;
  return res;
}

/// Delta T_M, flags and the mean, in place.
void AddDeltas(ExtremaResult* res, const ExtremaOptions& options) {
  const double p = options.assumed_period_s;
  const double f = options.period_tolerance_fraction;
  double prev = kNaN;
  double sum = 0.0;
  res->n_delta_flagged = 0;
  res->n_deltas_in_mean = 0;
  for (Extremum& e : res->extrema) {
    if (!e.proper) continue;
    if (std::isfinite(prev)) {
      e.delta_t_s = e.t_s - prev;
      e.delta_flagged = p > 0.0 && std::abs(e.delta_t_s - p) > f * p;
      if (e.delta_flagged) ++res->n_delta_flagged;
      const bool in_window = !options.mean_window || (prev >= options.mean_window->start_s &&
                                                      e.t_s <= options.mean_window->end_s);
      if (!e.delta_flagged && in_window) {
        sum += e.delta_t_s;
        ++res->n_deltas_in_mean;
      }
    }
    prev = e.t_s;
  }
  res->mean_delta_t_s =
      res->n_deltas_in_mean > 0 ? sum / static_cast<double>(res->n_deltas_in_mean) : kNaN;
}

}  // namespace

void ExtremaOptions::Check() const {
  if (!(k >= 0.0) || !std::isfinite(k)) {
    throw InputError("extrema: the acceptance offset k must be finite and >= 0, got " +
                     std::to_string(k));
  }
  if (choose_k) {
    if (k_fractions.empty()) throw InputError("extrema: choose_k needs at least one k fraction");
    for (double fr : k_fractions) {
      if (!(fr >= 0.0 && fr < 1.0)) {
        throw InputError("extrema: k fractions must be in [0, 1), got " + std::to_string(fr));
      }
    }
  }
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) {
    throw InputError("extrema: the tolerance must be > 0 (0.04 for the report's 4%), got " +
                     std::to_string(tolerance));
  }
  if (min_region_points < 3) {
    throw InputError("extrema: min_region_points must be >= 3 to fit a parabola");
  }
  if (!(assumed_period_s >= 0.0) || !std::isfinite(assumed_period_s)) {
    throw InputError("extrema: assumed_period_s must be >= 0 (0 = no Delta T_M flags)");
  }
  if (!(period_tolerance_fraction > 0.0 && period_tolerance_fraction < 1.0)) {
    throw InputError("extrema: period_tolerance_fraction must be in (0, 1), got " +
                     std::to_string(period_tolerance_fraction));
  }
  if (mean_window && !(mean_window->start_s < mean_window->end_s)) {
    throw InputError("extrema: mean_window must have start < end");
  }
}

ExtremaResult FindExtrema(const std::vector<double>& t_s, const std::vector<double>& v,
                          const std::vector<double>& bias, const ExtremaOptions& options) {
  options.Check();
  CheckSeries(t_s, v, bias);
  ExtremaResult res;
  if (!options.choose_k) {
    res = Scan(t_s, v, bias, options, options.k);
  } else {
    const ExtremaResult base = Scan(t_s, v, bias, options, 0.0);
    std::vector<double> amp;
    for (const Extremum& e : base.extrema) {
      if (e.proper) amp.push_back(std::abs(e.value - e.bias));
    }
    if (amp.empty()) {
      res = base;
    } else {
      std::nth_element(amp.begin(), amp.begin() + static_cast<std::ptrdiff_t>(amp.size() / 2),
                       amp.end());
      const double median = amp[amp.size() / 2];
      std::vector<double> fractions = options.k_fractions;
      std::sort(fractions.begin(), fractions.end());
      bool have = false;
      for (double fr : fractions) {
        ExtremaResult trial = Scan(t_s, v, bias, options, fr * median);
        const size_t proper = trial.extrema.size() - trial.n_improper;
        if (proper == 0) continue;
        if (!have || trial.n_tolerance_failures < res.n_tolerance_failures) {
          res = std::move(trial);
          have = true;
        }
        if (res.n_tolerance_failures == 0) break;
      }
      if (!have) res = base;
    }
  }
  AddDeltas(&res, options);
  return res;
}

ExtremaResult FindExtrema(const std::vector<double>& t_s, const std::vector<double>& v,
                          const BiasQuadratic& bias, const ExtremaOptions& options) {
  return FindExtrema(t_s, v, bias.AtTimes(t_s), options);
}

ConeAngles ConeAnglesFromAxialExtrema(double h_max, double h_min) {
  ConeAngles out;
  auto clamp = [&](double h) {
    if (h > 1.0 || h < -1.0) {
      out.clamped = true;
      return std::clamp(h, -1.0, 1.0);
    }
    return h;
  };
  const double a_max = std::acos(clamp(h_max));  // |beta_H - alpha|   (Eq. 3.4.2-4)
  const double a_min = std::acos(clamp(h_min));  // beta_H + alpha     (Eq. 3.4.2-5)
  out.alpha_rad = 0.5 * (a_min - a_max);
  out.beta_h_rad = 0.5 * (a_min + a_max);
  return out;
}

AxialAnalysis AnalyzeAxialChannel(const std::vector<double>& t_s,
                                  const std::vector<double>& h_axial,
                                  const std::vector<double>& bias, const ExtremaOptions& options) {
  AxialAnalysis out;
  ExtremaOptions o = options;
  o.kind = ExtremumKind::kMaximum;
  out.maxima = FindExtrema(t_s, h_axial, bias, o);
  o.kind = ExtremumKind::kMinimum;
  out.minima = FindExtrema(t_s, h_axial, bias, o);

  // Merge the proper extrema in time order and pair adjacent ones of opposite kind.
  struct Tagged {
    const Extremum* e;
    bool is_max;
  };
  std::vector<Tagged> all;
  for (const Extremum& e : out.maxima.extrema) {
    if (e.proper) all.push_back({&e, true});
  }
  for (const Extremum& e : out.minima.extrema) {
    if (e.proper) all.push_back({&e, false});
  }
  std::sort(all.begin(), all.end(),
            [](const Tagged& a, const Tagged& b) { return a.e->t_s < b.e->t_s; });
  double sum_alpha = 0.0, sum_beta = 0.0;
  for (size_t i = 0; i + 1 < all.size(); ++i) {
    if (all[i].is_max == all[i + 1].is_max) continue;
    const Extremum& mx = all[i].is_max ? *all[i].e : *all[i + 1].e;
    const Extremum& mn = all[i].is_max ? *all[i + 1].e : *all[i].e;
    ConeAngleEstimate c;
    c.t_max_s = mx.t_s;
    c.t_min_s = mn.t_s;
    c.t_s = 0.5 * (mx.t_s + mn.t_s);
    c.h_max = mx.value;
    c.h_min = mn.value;
    c.angles = ConeAnglesFromAxialExtrema(c.h_max, c.h_min);
    sum_alpha += c.angles.alpha_rad;
    sum_beta += c.angles.beta_h_rad;
    out.cones.push_back(c);
  }
  if (!out.cones.empty()) {
    out.mean_alpha_rad = sum_alpha / static_cast<double>(out.cones.size());
    out.mean_beta_h_rad = sum_beta / static_cast<double>(out.cones.size());
  }
  const size_t n = out.maxima.n_deltas_in_mean + out.minima.n_deltas_in_mean;
  if (n > 0) {
    double sum = 0.0;
    if (out.maxima.n_deltas_in_mean > 0) {
      sum += out.maxima.mean_delta_t_s * static_cast<double>(out.maxima.n_deltas_in_mean);
    }
    if (out.minima.n_deltas_in_mean > 0) {
      sum += out.minima.mean_delta_t_s * static_cast<double>(out.minima.n_deltas_in_mean);
    }
    out.precession_period_s = sum / static_cast<double>(n);
  }
  return out;
}

}  // namespace spinaxis
