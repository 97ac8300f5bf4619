// \brief Vendor calibration curve: table validation, PCHIP slopes, inverse (see vendor_curve.h).
#include "models/vendor_curve.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

double Sign(double x) { return (x > 0.0) - (x < 0.0); }

/// Shape-preserving three-point end slope (Fritsch-Butland / pchip): h0, h1 the first two
/// intervals from the end, d0, d1 their secant slopes.
double EndSlope(double h0, double h1, double d0, double d1) {
  double d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
  if (Sign(d) != Sign(d0)) {
    d = 0.0;
  } else if (Sign(d0) != Sign(d1) && std::abs(d) > std::abs(3.0 * d0)) {
    d = 3.0 * d0;
  }
  return d;
}

}  // namespace

VendorCurve::VendorCurve(std::vector<double> field_mG, std::vector<double> volts_V)
    : field_mG_(std::move(field_mG)), volts_V_(std::move(volts_V)) {
  const std::size_t n = field_mG_.size();
  if (n != volts_V_.size()) {
    std::ostringstream msg;
    msg << "vendor calibration table: " << n << " field values but " << volts_V_.size()
        << " voltages; every row needs a field [mG] and a voltage [V]";
    throw InputError(msg.str());
  }
  if (n < 2) {
    throw InputError("vendor calibration table: needs at least 2 rows (field [mG], volts [V]), got " +
                     std::to_string(n));
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(field_mG_[i]) || !std::isfinite(volts_V_[i])) {
      std::ostringstream msg;
      msg << "vendor calibration table row " << i + 1 << ": field " << field_mG_[i] << " mG, "
          << volts_V_[i] << " V is not finite";
      throw InputError(msg.str());
    }
    if (i > 0 && !(field_mG_[i] > field_mG_[i - 1])) {
      std::ostringstream msg;
      msg << "vendor calibration table row " << i + 1 << ": field " << field_mG_[i]
          << " mG is not greater than the previous row's " << field_mG_[i - 1]
          << " mG; list the rows in strictly increasing field";
      throw InputError(msg.str());
    }
    if (i > 0 && !(volts_V_[i] > volts_V_[i - 1])) {
      std::ostringstream msg;
      msg << "vendor calibration table row " << i + 1 << ": output " << volts_V_[i]
          << " V is not greater than the previous row's " << volts_V_[i - 1]
          << " V; the curve must be strictly increasing to be invertible";
      throw InputError(msg.str());
    }
  }

  // The segment index by buckets (SegmentOfField): 2 per segment over the field range, each
  // holding the segment of its lower edge.
  const std::size_t buckets = 2 * (n - 1);
  bucket_per_mG_ = static_cast<double>(buckets) / (field_mG_.back() - field_mG_.front());
  bucket_segment_.resize(buckets);
  std::size_t seg = 0;
  for (std::size_t b = 0; b < buckets; ++b) {
    const double edge = field_mG_.front() + static_cast<double>(b) / bucket_per_mG_;
    while (seg + 2 < n && field_mG_[seg + 1] <= edge) ++seg;
    bucket_segment_[b] = seg;
  }

  // Secant slopes and PCHIP node slopes.
  std::vector<double> h(n - 1), delta(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    h[k] = field_mG_[k + 1] - field_mG_[k];
    delta[k] = (volts_V_[k + 1] - volts_V_[k]) / h[k];
  }
  slope_V_per_mG_.assign(n, 0.0);
  if (n == 2) {
    slope_V_per_mG_[0] = slope_V_per_mG_[1] = delta[0];
    return;
  }
  for (std::size_t k = 1; k + 1 < n; ++k) {
    if (delta[k - 1] * delta[k] <= 0.0) {
      slope_V_per_mG_[k] = 0.0;
    } else {
      // Fritsch-Butland weighted harmonic mean (monotone for any spacing).
      const double w1 = 2.0 * h[k] + h[k - 1];
      const double w2 = h[k] + 2.0 * h[k - 1];
      slope_V_per_mG_[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
    }
  }
  slope_V_per_mG_[0] = EndSlope(h[0], h[1], delta[0], delta[1]);
  slope_V_per_mG_[n - 1] = EndSlope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
}

VendorCurve VendorCurve::Figure19() {
  // Report Figure 19 (Schonstedt RAM-5C calibration data), listed here in increasing field.
  std::vector<double> field_mG, volts_V;
  const double table[25][2] = {
      {-600, 0.02}, {-550, 0.19}, {-500, 0.38}, {-450, 0.58}, {-400, 0.79}, {-350, 1.00},
      {-300, 1.21}, {-250, 1.41}, {-200, 1.61}, {-150, 1.81}, {-100, 2.01}, {-50, 2.21},
      {0, 2.40},    {50, 2.60},   {100, 2.80},  {150, 3.00},  {200, 3.20},  {250, 3.40},
      {300, 3.61},  {350, 3.81},  {400, 4.02},  {450, 4.23},  {500, 4.43},  {550, 4.62},
      {600, 4.80}};
  for (const auto& row : table) {
    field_mG.push_back(row[0]);
    volts_V.push_back(row[1]);
  }
  return VendorCurve(std::move(field_mG), std::move(volts_V));
}

VendorCurve VendorCurve::Dithered(double amplitude_mG, int points, double spacing_mG) const {
  if (!(amplitude_mG >= 0.0 && std::isfinite(amplitude_mG)) || points < 1 ||
      !(spacing_mG > 0.0 && std::isfinite(spacing_mG))) {
    std::ostringstream msg;
    msg << "dithered vendor curve: amplitude " << amplitude_mG << " mG, " << points << " points, spacing "
        << spacing_mG << " mG; need amplitude >= 0, points >= 1, spacing > 0";
    throw InputError(msg.str());
  }
  if (amplitude_mG == 0.0) return *this;
  const double lo = MinFieldMg() - 0.9 * amplitude_mG, hi = MaxFieldMg() + 0.9 * amplitude_mG;
  const int rows = std::max(2, static_cast<int>(std::ceil((hi - lo) / spacing_mG)) + 1);
  std::vector<double> field(static_cast<size_t>(rows)), volts(static_cast<size_t>(rows));
  for (int r = 0; r < rows; ++r) {
    const double h = lo + (hi - lo) * r / (rows - 1);
    double sum = 0.0;
    for (int n = 0; n < points; ++n) sum += VoltsFromField(h + amplitude_mG * std::sin(2.0 * kPi * (n + 0.5) / points));
    field[static_cast<size_t>(r)] = h;
    volts[static_cast<size_t>(r)] = sum / points;
  }
  return VendorCurve(std::move(field), std::move(volts));
}

VendorCurve VendorCurve::Linear(double bias_v, double gain_v_per_mG, double range_mG) {
  if (!std::isfinite(bias_v) || !std::isfinite(gain_v_per_mG) || !std::isfinite(range_mG) ||
      !(gain_v_per_mG > 0.0) || !(range_mG > 0.0)) {
    std::ostringstream msg;
    msg << "linear vendor curve: bias " << bias_v << " V, gain " << gain_v_per_mG
        << " V/mG, range " << range_mG
        << " mG; need a finite bias, a positive gain and a positive range";
    throw InputError(msg.str());
  }
  return VendorCurve({-range_mG, range_mG},
                     {bias_v - gain_v_per_mG * range_mG, bias_v + gain_v_per_mG * range_mG});
}

std::size_t VendorCurve::SegmentOfField(double field_mG) const {
  // The last node not above the field (at most the last segment's first): from the field's
  // bucket, a step or two along the nodes (the same index as a binary search, in O(1) on the
  // dithered curves' uniform 1 mG rows, which the magnetometer residuals look up per sample).
  const std::size_t last = field_mG_.size() - 2;
  const double u = (field_mG - field_mG_.front()) * bucket_per_mG_;
  const std::size_t top = bucket_segment_.size() - 1;  // (a NaN or infinite u is clamped, never cast)
  const std::size_t b = !(u > 0.0) ? 0 : u >= static_cast<double>(top) ? top : static_cast<std::size_t>(u);
  std::size_t k = bucket_segment_[b];
  while (k < last && field_mG_[k + 1] <= field_mG) ++k;
  while (k > 0 && field_mG_[k] > field_mG) --k;
  return k;
}

double VendorCurve::SlopeVoltsPerMg(double field_mG) const {
  double slope = 0.0;
  VoltsAndSlope(field_mG, &slope);
  return slope;
}

double VendorCurve::FieldFromVolts(double volts_V, bool* out_of_range) const {
  if (std::isnan(volts_V)) {
    if (out_of_range) *out_of_range = true;
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (volts_V < volts_V_.front() || volts_V > volts_V_.back()) {
    if (out_of_range) *out_of_range = true;
    return volts_V < volts_V_.front() ? field_mG_.front() : field_mG_.back();
  }
  if (out_of_range) *out_of_range = false;
  auto it = std::upper_bound(volts_V_.begin(), volts_V_.end(), volts_V);
  std::size_t k = static_cast<std::size_t>(it - volts_V_.begin());
  k = std::min(k == 0 ? 0 : k - 1, volts_V_.size() - 2);
  if (volts_V == volts_V_[k]) return field_mG_[k];
  if (volts_V == volts_V_[k + 1]) return field_mG_[k + 1];

  // Solve p(x) = volts_V on [x_lo, x_hi]: p is increasing there, so keep a bracket and take Newton
  // steps that stay inside it, bisecting otherwise. p and p' are segment k's cubic, as
  // VoltsFromField and SlopeVoltsPerMg evaluate it inside the segment (the same arithmetic, without
  // their segment lookups: those were half of this function's time, which the preprocessing and
  // the initialisation spend on every raw sample).
  const double x0 = field_mG_[k], dx = field_mG_[k + 1] - x0;
  const double v0 = volts_V_[k], v1 = volts_V_[k + 1], m0 = slope_V_per_mG_[k], m1 = slope_V_per_mG_[k + 1];
  const auto p = [&](double field) {
    const double s = (field - x0) / dx, s2 = s * s, s3 = s2 * s;
    const double h00 = 2.0 * s3 - 3.0 * s2 + 1.0, h10 = s3 - 2.0 * s2 + s, h01 = -2.0 * s3 + 3.0 * s2, h11 = s3 - s2;
    return h00 * v0 + h10 * (dx * m0) + h01 * v1 + h11 * (dx * m1);
  };
  const auto dp = [&](double field) {
    const double s = (field - x0) / dx, s2 = s * s;
    const double dh00 = 6.0 * s2 - 6.0 * s, dh10 = 3.0 * s2 - 4.0 * s + 1.0;
    const double dh01 = -6.0 * s2 + 6.0 * s, dh11 = 3.0 * s2 - 2.0 * s;
    return (dh00 * v0 + dh01 * v1) / dx + dh10 * m0 + dh11 * m1;
  };
  double lo = field_mG_[k], hi = field_mG_[k + 1];
  double x = lo + (hi - lo) * (volts_V - volts_V_[k]) / (volts_V_[k + 1] - volts_V_[k]);
  for (int iter = 0; iter < 100; ++iter) {
    const double f = p(x) - volts_V;
    if (f == 0.0) return x;
    if (f < 0.0) {
      lo = x;
    } else {
      hi = x;
    }
    const double slope = dp(x);
    double next = slope > 0.0 ? x - f / slope : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (next == x || hi - lo <= 4.0 * std::numeric_limits<double>::epsilon() * (1.0 + std::abs(x))) {
      return next;
    }
    x = next;
  }
  return x;  // 100 safeguarded steps always reach the bracket's resolution long before this.
}

}  // namespace spinaxis
