// \brief Extrema of a sinusoidal magnetometer channel (report Appendix A): bias-crossing regions,
//        a least-squares parabola per region, T_M = -B/2A and Y(T_M), the 4% tolerance test with
//        the acceptance offset k, Delta T_M and the rotation rate; for the axial channel the cone
//        angle and beta_H of Eqs. (3.4.2-4/5) and the precession period.
//
// Regions (Appendix A.B), written for maxima with d_i = V_i - (B(t_i) + k):
//   start storing at i when d_i > 0 and d_{i-1} <= 0;
//   a sample j with d_j < 0 and d_{j-1} >= 0 is a candidate end. Sufficiency (noise-point) test:
//   if d_{j+1} < 0 (or j is the last sample) the region ends and V_j is not stored; if
//   d_{j+1} >= 0, V_j is a noise point: it is discarded and storing goes on.
// Minima use d_i = (B(t_i) - k) - V_i with the same tests (the report's reversed inequalities).
// A region still open at the end of the series, or one with fewer than min_region_points stored
// samples, is not fitted (counted in the result).
//
// Fit (Appendix A.C): Y = A (t - t0)^2 + B (t - t0) + C by least squares over the stored samples,
// t0 = their mean time (for conditioning; the report writes the same parabola in t). Then
// T_M = t0 - B / (2A) and Y(T_M) = C - B^2 / (4A). Fitting a parabola over a whole half-cycle
// between bias crossings is not exact for a sinusoid (for a half-wave of amplitude a it predicts
// 0.980 a at the peak), which is what the tolerance test is for: as written, it compares the
// measured and predicted outputs and flags a deviation above `tolerance` (usually 4%); raising k
// narrows the regions toward the peak.
#pragma once

#include <cstddef>
#include <limits>
#include <optional>
#include <vector>

#include "estimator/flight_config.h"  // TimeInterval
#include "estimator/preprocess.h"     // BiasQuadratic

namespace spinaxis {

enum class ExtremumKind { kMaximum, kMinimum };

/// What the 4% tolerance is relative to.
enum class ToleranceReference {
  /// |measured - Y(T_M)| / |Y(T_M) - B(T_M)|: relative to the swing about the bias. Default: it
  /// does
  /// not depend on the channel's offset (volts near 2.4 V or mG near 0).
  kAmplitudeAboveBias,
  /// |measured - Y(T_M)| / |Y(T_M)|: relative to the output itself.
  kValue,
};

/// Options of FindExtrema. Units: those of the channel (V, mG or normalised) and [s].
struct ExtremaOptions {
  ExtremumKind kind = ExtremumKind::kMaximum;
  /// Acceptance offset k [channel unit], >= 0: maxima regions use V > B + k, minima V < B - k.
  double k = 0.0;
  /// Choose k instead: the smallest k = f * (median |Y(T_M) - B| of a k = 0 pass) over
  /// k_fractions for which no fitted extremum fails the tolerance test (else the one with the
  /// fewest failures). The report chose k from the oscillographs.
  bool choose_k = false;
  std::vector<double> k_fractions = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};  ///< each in [0, 1)
  double tolerance = 0.04;  ///< relative deviation measured vs predicted, > 0 (report: 4%)
  ToleranceReference tolerance_reference = ToleranceReference::kAmplitudeAboveBias;
  size_t min_region_points = 5;  ///< >= 3 stored samples to fit a region
  /// Assumed period between successive extrema [s]; > 0 enables the Delta T_M flags.
  double assumed_period_s = 0.0;
  /// Delta T_M is flagged outside [P (1 - f), P (1 + f)], P = assumed_period_s. In (0, 1).
  double period_tolerance_fraction = 0.1;
  /// Mean Delta T_M over the deltas whose both T_M lie in this closed window [s] (all if unset).
  std::optional<TimeInterval> mean_window;
  /// Throws InputError for values out of range.
  void Check() const;
};

/// One fitted region.
struct Extremum {
  double t_s = 0.0;                 ///< T_M [s]
  double value = 0.0;               ///< predicted output Y(T_M) [unit]
  double measured = 0.0;            ///< the region's extreme stored sample [unit]
  double bias = 0.0;                ///< B(T_M) [unit] (per-sample bias, linearly interpolated)
  size_t first_index = 0;           ///< first stored sample
  size_t last_index = 0;            ///< last stored sample
  size_t n_points = 0;              ///< stored samples (noise points excluded)
  size_t n_noise_points = 0;        ///< candidate ends discarded by the noise-point test
  double fit_t0_s = 0.0;            ///< t0 [s] of the fit
  double fit_a = 0.0;               ///< A [unit/s^2]
  double fit_b = 0.0;               ///< B [unit/s]
  double fit_c = 0.0;               ///< C [unit]
  double relative_deviation = 0.0;  ///< the tolerance test's measure
  bool within_tolerance = false;    ///< relative_deviation <= tolerance
  /// Curvature of the right sign (A < 0 for a maximum, > 0 for a minimum) and T_M inside
  /// [t(first_index), t(last_index)]. Improper extrema get no Delta T_M.
  bool proper = false;
  /// T_M minus the previous proper extremum's T_M [s]; NaN for the first or an improper one.
  double delta_t_s = std::numeric_limits<double>::quiet_NaN();
  bool delta_flagged = false;  ///< Delta T_M outside the interval about assumed_period_s
};

/// Output of FindExtrema.
struct ExtremaResult {
  ExtremumKind kind = ExtremumKind::kMaximum;
  double k_used = 0.0;              ///< the k applied [unit]
  std::vector<Extremum> extrema;    ///< fitted regions in time order
  size_t n_short_regions = 0;       ///< closed regions with too few samples (not fitted)
  size_t n_unclosed_regions = 0;    ///< a region still open at the end (0 or 1)
  size_t n_improper = 0;            ///< fitted, not proper
  size_t n_tolerance_failures = 0;  ///< proper extrema failing the tolerance test
  size_t n_delta_flagged = 0;       ///< flagged Delta T_M
  /// Mean Delta T_M [s] over the unflagged deltas in mean_window (the report's rotation rate,
  /// as a period); NaN when there is none.
  double mean_delta_t_s = std::numeric_limits<double>::quiet_NaN();
  size_t n_deltas_in_mean = 0;
};

/// Extrema of channel `v` sampled at `t_s` (strictly increasing) about the per-sample bias
/// `bias` (B(t_i); e.g. BiasQuadratic::AtTimes). Non-finite values never start, continue or end a
/// region: treat them as below the threshold. Throws InputError for bad options or lengths.
ExtremaResult FindExtrema(const std::vector<double>& t_s, const std::vector<double>& v,
                          const std::vector<double>& bias, const ExtremaOptions& options);

/// Same with B(t) from a quadratic (sections 2.5.1-2.5.2).
ExtremaResult FindExtrema(const std::vector<double>& t_s, const std::vector<double>& v,
                          const BiasQuadratic& bias, const ExtremaOptions& options);

// ---- Axial channel: cone angle and beta_H (section 3.4.2, Appendix A.3). ----

/// alpha (cone half-angle) and beta_H (angle of the precession axis to the field) from the
/// normalised axial field at a maximum and a minimum: h_max = cos(beta_H - alpha) (Eq. 3.4.2-4),
/// h_min = cos(beta_H + alpha) (Eq. 3.4.2-5), so
///   alpha = (acos h_min - acos h_max) / 2,   beta_H = (acos h_min + acos h_max) / 2.
/// Valid for alpha <= beta_H <= pi - alpha; when the cone contains the field (alpha > beta_H) the
/// formulas return the two angles swapped. Values outside [-1, 1] are clamped (flagged).
struct ConeAngles {
  double alpha_rad = 0.0;   ///< cone half-angle [rad]
  double beta_h_rad = 0.0;  ///< beta_H [rad]
  bool clamped = false;     ///< |h| > 1 was clamped
};
ConeAngles ConeAnglesFromAxialExtrema(double h_max, double h_min);

/// One cone estimate from an adjacent maximum/minimum pair of the axial channel.
struct ConeAngleEstimate {
  double t_s = 0.0;      ///< midpoint of the two T_M [s]
  double t_max_s = 0.0;  ///< T_M of the maximum [s]
  double t_min_s = 0.0;  ///< T_M of the minimum [s]
  double h_max = 0.0;    ///< Y(T_M) at the maximum (normalised)
  double h_min = 0.0;    ///< Y(T_M) at the minimum (normalised)
  ConeAngles angles;
};

/// The axial study: maxima and minima of h = X / |H| (normalised axial field), a cone estimate
/// for every pair of adjacent proper extrema of opposite kind (in time order), and the
/// precession period = mean Delta T_M over the maxima and minima together (the deltas of both
/// lists, pooled). `options.kind` is ignored. Throws InputError as FindExtrema.
struct AxialAnalysis {
  ExtremaResult maxima;
  ExtremaResult minima;
  std::vector<ConeAngleEstimate> cones;
  double precession_period_s = std::numeric_limits<double>::quiet_NaN();  ///< [s]
  double mean_alpha_rad = std::numeric_limits<double>::quiet_NaN();       ///< mean over cones [rad]
  double mean_beta_h_rad = std::numeric_limits<double>::quiet_NaN();      ///< mean over cones [rad]
};
AxialAnalysis AnalyzeAxialChannel(const std::vector<double>& t_s,
                                  const std::vector<double>& h_axial,
                                  const std::vector<double>& bias, const ExtremaOptions& options);

}  // namespace spinaxis
