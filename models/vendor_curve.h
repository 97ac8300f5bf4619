// \brief Vendor calibration curve of a magnetometer axis: field [mG] <-> output [V], monotone PCHIP.
//
// The RAM-5C vendor table (report Figure 19: 25 rows, -600 .. +600 mG -> 0.02 .. 4.80 V) is close to
// but not exactly E = 2.40 + 0.004 H (section 2.3). Between the nodes the curve is the monotone
// piecewise-cubic Hermite interpolant of Fritsch and Carlson with the Fritsch-Butland weighted
// harmonic-mean node slopes and the shape-preserving three-point end slopes (the algorithm of
// MATLAB's / SciPy's pchip). It reproduces the table at the nodes, is C1 and strictly increasing for a
// strictly increasing table, and has no overshoot.
//
// Directions:
//   VoltsFromField  evaluates the cubic; templated so that the estimator can fit raw volts with
//                   ceres::Jet (the segment is chosen from the scalar part, the cubic is evaluated in T).
//   FieldFromVolts  inverts THE SAME cubic (safeguarded Newton inside the bracketing segment), so the
//                   two are exact inverses of each other (to ~1e-12 mG / V), not two separate fits.
// Out of range:
//   VoltsFromField  saturates: a field beyond the table's ends gives the end voltage (the sensor
//                   clips) with zero slope, and sets *saturated = true.
//   FieldFromVolts  never extrapolates: a voltage outside [volts(first row), volts(last row)] returns
//                   the end field and sets *out_of_range = true. NaN in gives NaN out, flagged.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

namespace spinaxis {

namespace vendor_curve_detail {
/// Scalar part of a double or of a (possibly nested) ceres::Jet, without including Ceres:
/// a Jet's value is its public member `a`.
template <typename T>
double ScalarPart(const T& x) {
  if constexpr (std::is_arithmetic_v<T>) {
    return static_cast<double>(x);
  } else {
    return ScalarPart(x.a);
  }
}
}  // namespace vendor_curve_detail

/// One axis's monotone calibration table field [mG] -> output [V] and its PCHIP interpolant.
class VendorCurve {
 public:
  /// Table rows (field_mG[i], volts_V[i]). Throws InputError unless there are >= 2 rows of equal
  /// length, all finite, with strictly increasing field and strictly increasing volts.
  VendorCurve(std::vector<double> field_mG, std::vector<double> volts_V);

  /// The RAM-5C vendor calibration of report Figure 19 (25 rows, -600 .. +600 mG, 0.02 .. 4.80 V).
  static VendorCurve Figure19();

  /// The ideal linear curve E = bias_v + gain_v_per_mG * H on [-range_mG, +range_mG] (two rows),
  /// e.g. Linear(2.40, 0.004, 600) for the nominal RAM-5C. Throws InputError unless
  /// gain_v_per_mG > 0 and range_mG > 0 (all finite).
  static VendorCurve Linear(double bias_v, double gain_v_per_mG, double range_mG);

  /// This curve averaged over a fast line of amplitude_mG through it, tabulated every
  /// spacing_mG [mG]: V'(H) = (1/N) sum_n V(H + A sin(theta_n)), theta_n = 2 pi (n + 1/2) / N,
  /// over [MinFieldMg() - 0.9 A, MaxFieldMg() + 0.9 A] (strictly increasing there), as its PCHIP.
  /// The curve a low-passed output follows when a line of amplitude A passed through the sensor
  /// before the low-pass (problems/magnetometer_residual.h). Throws InputError unless A >= 0,
  /// N >= 1 and spacing > 0 (finite).
  VendorCurve Dithered(double amplitude_mG, int points, double spacing_mG) const;

  /// Output [V] for a field component [mG]. Saturates outside [MinFieldMg(), MaxFieldMg()]: returns
  /// the end voltage (constant, zero derivative) and sets *saturated (if given) to true; otherwise
  /// sets it to false. T is double or ceres::Jet.
  template <typename T>
  T VoltsFromField(const T& field_mG, bool* saturated = nullptr) const;

  /// Slope dV/dH [V/mG] of the curve at a field [mG] (0 outside the table: saturated).
  double SlopeVoltsPerMg(double field_mG) const;

  /// VoltsFromField(field_mG) and, in *slope_V_per_mG, SlopeVoltsPerMg(field_mG) (which calls
  /// this), with one segment lookup: the per-sample Jacobians ask for both.
  double VoltsAndSlope(double field_mG, double* slope_V_per_mG) const {
    if (!(field_mG >= field_mG_.front() && field_mG <= field_mG_.back())) {
      *slope_V_per_mG = 0.0;
      return VoltsFromField(field_mG);
    }
    const std::size_t k = SegmentOfField(field_mG);
    const double x0 = field_mG_[k], dx = field_mG_[k + 1] - x0;
    const double s = (field_mG - x0) / dx;
    const double s2 = s * s, s3 = s2 * s;
    const double h00 = 2.0 * s3 - 3.0 * s2 + 1.0, h10 = s3 - 2.0 * s2 + s;
    const double h01 = -2.0 * s3 + 3.0 * s2, h11 = s3 - s2;
    // d/ds of the Hermite basis (divided by dx below) for the slope.
    const double dh00 = 6.0 * s2 - 6.0 * s, dh10 = 3.0 * s2 - 4.0 * s + 1.0;
    const double dh01 = -6.0 * s2 + 6.0 * s, dh11 = 3.0 * s2 - 2.0 * s;
    *slope_V_per_mG = (dh00 * volts_V_[k] + dh01 * volts_V_[k + 1]) / dx + dh10 * slope_V_per_mG_[k] +
                      dh11 * slope_V_per_mG_[k + 1];
    return h00 * volts_V_[k] + h10 * (dx * slope_V_per_mG_[k]) + h01 * volts_V_[k + 1] +
           h11 * (dx * slope_V_per_mG_[k + 1]);
  }

  /// Field [mG] for an output [V]: the exact inverse of VoltsFromField inside the table. Outside
  /// [MinVolts(), MaxVolts()] returns the end field and sets *out_of_range (if given) to true; a NaN
  /// input returns NaN with *out_of_range = true.
  double FieldFromVolts(double volts_V, bool* out_of_range = nullptr) const;

  double MinFieldMg() const { return field_mG_.front(); }  ///< first row's field [mG]
  double MaxFieldMg() const { return field_mG_.back(); }   ///< last row's field [mG]
  double MinVolts() const { return volts_V_.front(); }     ///< first row's output [V]
  double MaxVolts() const { return volts_V_.back(); }      ///< last row's output [V]
  const std::vector<double>& FieldNodesMg() const { return field_mG_; }   ///< table fields [mG]
  const std::vector<double>& VoltsNodes() const { return volts_V_; }      ///< table outputs [V]
  const std::vector<double>& NodeSlopesVPerMg() const { return slope_V_per_mG_; }  ///< PCHIP [V/mG]

 private:
  /// Index k of the segment [field_k, field_k+1] holding an in-range field.
  std::size_t SegmentOfField(double field_mG) const;

  std::vector<double> field_mG_;        ///< nodes [mG], strictly increasing
  std::vector<double> volts_V_;         ///< values [V], strictly increasing
  std::vector<double> slope_V_per_mG_;  ///< PCHIP node slopes [V/mG]
  double bucket_per_mG_ = 0.0;          ///< buckets of SegmentOfField's index per mG [1/mG]
  std::vector<std::size_t> bucket_segment_;  ///< per bucket, the segment of its lower edge
};

/// FieldFromVolts of one curve behind a direct-mapped memo of the last conversions (kSlots, keyed
/// by the volts' bits): telemetry volts are quantised (A09.209-1: 10 bits over 0-5 V, ~1000
/// values), so that a channel's hundred thousand samples need about a thousand inversions. The
/// results are FieldFromVolts's, bit for bit. Holds the curve by reference (it must outlive
/// the memo); not thread-safe (one per loop).
class VendorCurveInverseMemo {
 public:
  explicit VendorCurveInverseMemo(const VendorCurve& curve) : curve_(curve) {}
  double FieldFromVolts(double volts_V, bool* out_of_range = nullptr) {
    std::uint64_t bits;
    std::memcpy(&bits, &volts_V, sizeof bits);
    Slot& s = slots_[(bits ^ (bits >> 29) ^ (bits >> 41)) & (kSlots - 1)];
    if (!s.used || s.bits != bits) {
      s.field_mG = curve_.FieldFromVolts(volts_V, &s.out_of_range);
      s.bits = bits;
      s.used = true;
    }
    if (out_of_range) *out_of_range = s.out_of_range;
    return s.field_mG;
  }

 private:
  static constexpr std::size_t kSlots = 4096;
  struct Slot {
    std::uint64_t bits = 0;
    double field_mG = 0.0;
    bool out_of_range = false, used = false;
  };
  const VendorCurve& curve_;
  std::vector<Slot> slots_ = std::vector<Slot>(kSlots);
};

// ---- Template implementation. ----

template <typename T>
T VendorCurve::VoltsFromField(const T& field_mG, bool* saturated) const {
  const double h = vendor_curve_detail::ScalarPart(field_mG);
  if (std::isnan(h)) {
    if (saturated) *saturated = false;
    return field_mG;  // NaN propagates
  }
  if (h < field_mG_.front() || h > field_mG_.back()) {
    if (saturated) *saturated = true;
    return T(h < field_mG_.front() ? volts_V_.front() : volts_V_.back());
  }
  if (saturated) *saturated = false;
  const std::size_t k = SegmentOfField(h);
  const double x0 = field_mG_[k], dx = field_mG_[k + 1] - x0;
  const T s = (field_mG - x0) / dx;  // [0, 1] inside the segment
  const T s2 = s * s, s3 = s2 * s;
  // Cubic Hermite basis.
  const T h00 = T(2.0) * s3 - T(3.0) * s2 + T(1.0);
  const T h10 = s3 - T(2.0) * s2 + s;
  const T h01 = T(-2.0) * s3 + T(3.0) * s2;
  const T h11 = s3 - s2;
  return h00 * volts_V_[k] + h10 * (dx * slope_V_per_mG_[k]) + h01 * volts_V_[k + 1] +
         h11 * (dx * slope_V_per_mG_[k + 1]);
}

}  // namespace spinaxis
