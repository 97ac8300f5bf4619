// \brief Refinement fits of the 1974 report (sections 1.3.2-1.3.3): the Fourier form
//        Y = A + B t + C sin(w t) + D cos(w t) (Eq. 1.3-2) with w refined, polynomials up to
//        degree 20 (minimum-RMS choice and a BIC choice), the straight line with the
//        correlation coefficient rho, and the report's "prefer the linear fit" decision.
//
// Units: t in seconds [s], y in whatever unit the caller's series has (the report's yaw and
// pitch are in degrees), w in [rad/s]; A, C, D and the RMS in y's unit, B in [y unit / s].
// RMS everywhere is Eq. 1.3-3: the standard deviation (divisor N) of the residual
// X_i = y_i - fit_i about its mean, which for these least-squares fits (all with a constant
// term) equals the root mean square of the residual (Eq. 1.3-4 is the same number).
// Standard errors are s * sqrt(diag((J^T J)^-1)) with s^2 = sum(X_i^2) / (N - p), p the number
// of fitted parameters: honest for independent Gaussian noise, optimistic for correlated noise.
#pragma once

#include <string>
#include <vector>

#include "models/errors.h"

namespace spinaxis {

/// Result of FitFourier (Eq. 1.3-2).
struct FourierFit {
  double A = 0, B = 0, C = 0, D = 0;  ///< [y], [y/s], [y], [y]; t is the caller's absolute t
  double omega_rad_s = 0;             ///< w [rad/s] (refined, or the given one when not refined)
  double omega_start_rad_s = 0;       ///< w the search started from [rad/s]
  bool omega_from_spectrum = false;   ///< start taken from the periodogram (omega0 <= 0)
  bool omega_refined = false;         ///< w was fitted (then its stderr is meaningful)
  /// Standard errors of A, B, C, D, w (same units); se_omega is 0 when w was not refined.
  double se_A = 0, se_B = 0, se_C = 0, se_D = 0, se_omega_rad_s = 0;
  double rms = 0;             ///< Eq. 1.3-3 RMS of the residual [y]
  double residual_sigma = 0;  ///< sqrt(RSS / (N - p)) [y], p = 5 (4 when w fixed)
  std::vector<double> fitted;  ///< the fitted series at the input times [y]
};

/// Fit Eq. 1.3-2 to (t_s, y). A..D come from a linear least-squares solve at fixed w. When
/// `refine_omega` is true w is refined by variable projection: the profile residual sum of
/// squares RSS(w) (A..D solved inside) is scanned on a grid over w0 +- 3 (2 pi / T) (T the time
/// span, step 2 pi / (16 T)) and its best grid cell is refined with Brent's method; the standard
/// errors then come from the full 5-parameter Jacobian at the optimum. The start w0 is `omega0`
/// [rad/s] or, when omega0 <= 0, the highest peak of the periodogram of the linearly detrended
/// series (frequencies from 2 pi / T to the median-step Nyquist, oversampled 4x).
/// Throws InputError when the sizes differ, there are fewer than 8 points, a value is not
/// finite, t is not strictly increasing, or omega0 is not finite; ComputationError when the
/// system is singular (e.g. w t aliased to a constant).
FourierFit FitFourier(const std::vector<double>& t_s, const std::vector<double>& y,
                      double omega0_rad_s, bool refine_omega = true);

/// One degree of FitPolynomial.
struct PolynomialDegreeFit {
  int degree = 0;
  double rms = 0;             ///< Eq. 1.3-3 [y]
  double rss = 0;             ///< residual sum of squares [y^2]
  double bic = 0;             ///< N ln(RSS / N) + (degree + 1) ln N
  /// Coefficients of P_0..P_degree (Legendre polynomials of x = (2 t - t_min - t_max) /
  /// (t_max - t_min), x in [-1, 1]) [y], and their standard errors [y].
  std::vector<double> coefficients, stderr_coefficients;
};

/// Result of FitPolynomial: every degree 0..max_degree.
struct PolynomialFit {
  double t_min_s = 0, t_max_s = 0;         ///< the mapping of t to x in [-1, 1]
  std::vector<PolynomialDegreeFit> degrees;  ///< degrees[k].degree == k
  /// The report's choice (1.3.2.2): the minimum RMS (first degree reaching it). The RMS of
  /// nested least-squares fits never increases with degree, so this tends to max_degree.
  int min_rms_degree = 0;
  /// Bayesian information criterion choice: the degree of minimum BIC (penalises each extra
  /// coefficient by ln N, so it stops at the degree the data support).
  int bic_degree = 0;
  /// Value of the degree-`degree` fit at t [s]. Throws InputError for a degree not fitted.
  double Evaluate(int degree, double t_s) const;
};

/// Least-squares polynomials of degree 0..max_degree (0..20) in the Legendre basis on t mapped
/// to [-1, 1] (Householder QR per degree, so degree 20 stays well conditioned). Throws
/// InputError for max_degree outside 0..20, fewer than max_degree + 2 points, sizes that
/// differ, non-finite values or t not strictly increasing.
PolynomialFit FitPolynomial(const std::vector<double>& t_s, const std::vector<double>& y,
                            int max_degree);

/// Result of FitLinear: Y = A + B t.
struct LinearFit {
  double A = 0, B = 0;        ///< [y], [y/s]
  double se_A = 0, se_B = 0;  ///< standard errors [y], [y/s]
  double rms = 0;             ///< Eq. 1.3-3 [y]
  /// Correlation coefficient of 1.3.3.2: (N sum t y - sum t sum y) /
  /// sqrt((N sum t^2 - (sum t)^2)(N sum y^2 - (sum y)^2)), in [-1, 1] (0 when y is constant).
  double rho = 0;
  std::vector<double> fitted;  ///< [y]
};

/// Fit Y = A + B t (t centred internally for accuracy). Throws InputError like FitFourier
/// (fewer than 3 points).
LinearFit FitLinear(const std::vector<double>& t_s, const std::vector<double>& y);

/// Correlation coefficient rho of 1.3.3.2 (computed on centred sums, same value). Throws
/// InputError when sizes differ or there are fewer than 2 points.
double CorrelationCoefficient(const std::vector<double>& t_s, const std::vector<double>& y);

/// The report's linear-or-Fourier decision (1.3.3, 1.3.3.2) and why.
struct LinearDecision {
  bool prefer_linear = false;
  bool strong_correlation = false;  ///< |rho| >= min_abs_rho or rho significant (see below)
  bool sinusoid_negligible = false;  ///< |C| <= k se_C and |D| <= k se_D
  std::string reason;                ///< one sentence for the user
};

/// Rule (documented choice): prefer the linear fit when the Fourier fit's sinusoid is nil
/// within its errors, |C| <= k se_C and |D| <= k se_D, AND the correlation is "strong": either
/// |rho| >= min_abs_rho or rho is significant, |rho| sqrt(N - 2) / sqrt(1 - rho^2) >= k (the
/// t statistic of the slope). The second form is needed because with the report's own A18.116-1
/// numbers (slope -1.55e-4 deg/s over 250 s, RMS 0.06 deg) |rho| of white-noise data is only
/// about 0.2; the report's "strong" plots cannot be reproduced from its numbers. For the
/// honest se_C, se_D fit the Fourier form with w fixed (refine_omega = false): searching w over
/// noise finds the largest noise peak. `n` is the number of points.
LinearDecision DecideLinear(const LinearFit& linear, const FourierFit& fourier, size_t n,
                            double k = 3.0, double min_abs_rho = 0.7);

}  // namespace spinaxis
