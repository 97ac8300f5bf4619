// \brief Section 3.5's TxL search of the 1974 report: every pair (readout time near a photometer
// time, lunar angle near the photometer's L_pk) gives a rocket axis (Eqs. 3.1-7..9 with the sign
// rule), its axis of precession (Eqs. 3.2) and a generated cone (Eqs. 3.3); the pair whose
// generated magnetic pitch angle best matches the measured one (least RMS, section 1.3.3.1) and
// that passes the behavioural checks is chosen. A readable table of the candidates is produced.
//
// Sets (section 3.5), for each photometer time t_ph with derived lunar angle L_pk:
//   T = { readout times t_k : |t_k - t_ph| <= time_half_width_s }            (+-0.5 s)
//   L = { L_pk + j * step : |j * step| <= angle_half_width }                 (+-4 deg, 1 deg)
//   TxL = T x L. The search runs over the union of TxL over all given photometer times.
// For a pair (t_k, L):
//   M_x = sin L, M_u = cos L (MoonFromLunarSensorAngle);
//   axis e_N at t_k = AxisAtLunarReadout(H(t_k), M(t_k), {H_x, M_x, M_u, H_u}).ForMeasuredHw(H_w);
//   precession axis e_r = PrecessionAxis(H(t_k), e_N, alpha, beta_H).ForAxialSlope(dH_x/dt, w0);
//   chi from the measured axial maximum nearest t_k (PhaseChiFromAxialMaximum, Eq. 3.3);
//   generated pitch acos(H . e_r''(t)) vs measured acos(H_x / H) over the comparison samples.
//
// Behavioural checks (the report names them without numbers; these are our readings of them):
//   1. geometry: Eqs. 3.1/3.2 have a real solution for the pair (no throw);
//   2. phase (section 1.4, 3.4): the mean |lag| between the measured axial maxima and the
//      generated ones (PhaseShiftTable) is at most max_phase_lag_rad;
//   3. lunar ("the experimenter's lunar criteria"): at every photometer time, the generated lunar
//      sensor angle 90 deg - acos(M . e_r'') comes within lunar_tolerance_rad of L_pk at some time
//      within +-time_half_width_s (the photometer's own +-0.5 s); at least min_lunar_fraction of
//      the photometer times must pass.
// The chosen candidate is the least pitch RMS among those passing every check; when none passes,
// the least RMS overall is chosen and TxlResult::all_checks_passed is false (the table says so).
// Ties: for a constant cone with alpha, beta_H, omega_0 and chi (from the axial maximum) fixed,
// H . e_r''(t) = cos b cos a + sin b sin a cos(w0 t + chi - psi_H) does not depend on where the
// precession axis lies on its circle about H: the magnetic pitch cannot tell those cones apart
// (pairs differ only by noise in their pitch RMS). So candidates whose pitch RMS is within
// pitch_tie_rad of the best passing one are ranked by their lunar RMS at the nominal photometer
// times (generated lunar sensor angle minus L_pk, no time shift): the lunar criteria decide, as
// the report's "and all the experimenter's lunar criteria" implies.
#pragma once

#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/legacy_closed_forms.h"

namespace spinaxis {

/// Normalised magnetometer readings at one lunar readout time (section 3.1's sensor frame).
struct TxlReadout {
  double t_s = 0.0;                ///< readout time [s]
  double h_x = 0.0;                ///< H_x / |H| [-]
  double h_u = 0.0;                ///< H_u / |H| (section 2.6 channel) [-]
  double h_w = 0.0;                ///< H_w / |H| [-] (sign rule of Eq. 3.1-9)
  double axial_slope_per_s = 0.0;  ///< d(H_x/|H|)/dt at t_s [1/s] (sign rule of Eqs. 3.2)
};

/// One photometer-derived lunar angle (lunar_angles.csv row): the centre L_pk of the set L.
struct TxlLunarAngle {
  double t_s = 0.0;        ///< photometer time [s]
  double angle_rad = 0.0;  ///< L_pk: lunar sensor angle [rad], + toward the nose
};

/// Everything the search needs. Vectors are in the launcher's NEU components.
struct TxlProblem {
  std::function<Eigen::Vector3d(double)> field_N;  ///< field at t [s] (any scale, nonzero)
  std::function<Eigen::Vector3d(double)> moon_N;   ///< Moon direction at t [s] (nonzero)
  std::vector<TxlReadout> readouts;                ///< increasing t_s
  std::vector<TxlLunarAngle> lunar_angles;         ///< the photometer times to search around
  std::vector<double> pitch_t_s;                   ///< comparison times [s]
  std::vector<double> measured_pitch_rad;          ///< acos(H_x/|H|) at pitch_t_s [rad]
  double alpha_rad = 0.0;                          ///< cone half-angle (Appendix A) [rad]
  double beta_H_rad = 0.0;                         ///< field angle from the precession axis [rad]
  double omega0_rad_s = 0.0;                       ///< coning rate, signed [rad/s]
  std::vector<double> axial_maxima_t_s;            ///< measured axial maxima T_M [s], increasing
  /// Throws InputError when a function is missing, the lengths differ, a vector is empty,
  /// omega0 is 0, alpha is outside (0, pi/2] or a time list is not increasing.
  void Check() const;
};

/// Options of the search (radians inside; LegacyOptions carries the degrees of the CLI).
struct TxlOptions {
  double time_half_width_s = 0.5;      ///< T: +-[s] about each photometer time, > 0
  double angle_half_width_rad = 4.0 * kDegToRad;  ///< L: +-[rad] about L_pk, >= 0
  double angle_step_rad = 1.0 * kDegToRad;        ///< L grid step [rad], > 0
  double max_phase_lag_rad = 45.0 * kDegToRad;    ///< check 2 bound [rad], > 0
  double lunar_tolerance_rad = 4.0 * kDegToRad;   ///< check 3 bound [rad], > 0
  double min_lunar_fraction = 1.0;                ///< check 3: fraction in [0, 1]
  double pitch_tie_rad = 0.05 * kDegToRad;        ///< pitch RMS tie margin (see above) [rad], >= 0
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// One pair of TxL with what it generated.
struct TxlCandidate {
  double t_photometer_s = 0.0;  ///< t_ph [s]
  double l_pk_rad = 0.0;        ///< L_pk [rad]
  double t_readout_s = 0.0;     ///< t_k [s]
  double lunar_angle_rad = 0.0; ///< L [rad]
  bool geometry_ok = false;     ///< Eqs. 3.1 / 3.2 solvable
  std::string failure;          ///< why a check failed ("" when all passed)
  ElAz axis;                    ///< e_N at t_k [rad]
  legacy::LegacyConeModel model;  ///< the generated cone (valid when geometry_ok)
  double pitch_rms_rad = std::numeric_limits<double>::infinity();  ///< RMS generated-measured [rad]
  double mean_abs_lag_rad = std::numeric_limits<double>::quiet_NaN();  ///< check 2 measure [rad]
  double lunar_fraction = std::numeric_limits<double>::quiet_NaN();    ///< check 3 measure [-]
  double lunar_rms_rad = std::numeric_limits<double>::quiet_NaN();  ///< RMS of the best misses [rad]
  /// RMS of generated lunar sensor angle - L_pk at the nominal photometer times [rad] (tie-break)
  double lunar_rms_nominal_rad = std::numeric_limits<double>::quiet_NaN();
  bool passes = false;          ///< geometry_ok and checks 2 and 3 passed
  bool chosen = false;
};

/// Result of the search.
struct TxlResult {
  std::vector<TxlCandidate> candidates;  ///< every pair, sorted by pitch RMS (failed geometry last)
  size_t chosen_index = 0;               ///< index in candidates
  bool all_checks_passed = false;        ///< the chosen one passed every check
  size_t n_geometry_failures = 0;
  size_t n_passing = 0;
  size_t n_photometer_times = 0;         ///< photometer times with at least one readout in T
  const TxlCandidate& chosen() const { return candidates[chosen_index]; }
};

/// Runs the search. Throws InputError (bad problem/options) or ComputationError when no pair has
/// a solvable geometry (or no readout lies within +-time_half_width of any photometer time).
TxlResult TxlSearch(const TxlProblem& problem, const TxlOptions& options);

/// The analyst's table: the top_n candidates by RMS (plus the chosen one if below), one line each:
/// photometer time, L_pk, readout time, L, axis el/az, precession axis el/az, pitch RMS, lag,
/// lunar fraction, verdict; the chosen row is marked with '*'. Degrees on screen.
std::string TxlTable(const TxlResult& result, size_t top_n);

}  // namespace spinaxis
