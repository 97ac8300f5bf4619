// \brief Initialisation of the joint estimator from the data alone: ranked coning + calibration
//        hypotheses for one segment from magnetometer volts, lunar readout times and the
//        environment (IGRF field, Moon), never from truth.
//
// Notation (models/coning.h): R_NED_B(t) = C_L Rot_x(phi(t)) Rot_z(alpha) Rot_x(psi(t)),
// phi = w_p (t - t_ref) + phi0, psi = w_r (t - t_ref) + psi0. h = H / |H| (NED), beta_H = angle
// between h and L. In the frame C_L, h_L = C_L^T h = (cos b, sin b cos theta, sin b sin theta).
//
// The field in body components (derivation):
//   h_B = Rot_x(-psi) Rot_z(-alpha) Rot_x(-phi) h_L.   With g(t) = theta - phi(t) (dg/dt = -w_p):
//   u = Rot_z(-alpha) Rot_x(-phi) h_L = ( ca cb + sa sb cos g,
//                                        -sa cb + ca sb cos g,
//                                         sb sin g )               (ca = cos alpha, sb = sin b ...)
//   h_Bx = u_x                         axial: a pure sinusoid in t at the precession rate w_p with
//                                      max cos(b - alpha) (g = 0) and min cos(b + alpha) (g = pi):
//                                      Eqs. (3.4.2-4/5).
//   psi_lat = atan2(h_Bz, h_By) = chi(t) - psi(t),   chi = atan2(sb sin g, ca sb cos g - sa cb).
// The point (ca sb cos g - sa cb, sb sin g) runs round an ellipse centred at (-sa cb, 0) with
// semi-axes |ca| sb, sb; it encloses the origin iff |ca| sb > |sa cb|, i.e. iff the field lies
// OUTSIDE both cones that +x and -x sweep about L (min(a, pi-a) < b < pi - min(a, pi-a)). Then chi
// winds once per precession cycle, in the sense of sign(ca) g; otherwise it only oscillates. So the
// MEAN lateral rate is
//   <d psi_lat/dt> = -w_r - sign(cos alpha) w_p    (field outside the cone)
//                  = -w_r                          (field inside the cone)
// (with omega_x = w_p cos alpha + w_r, outside: -(omega_x + w_p (1 - cos alpha)) for alpha < 90
// deg). MeanLateralPhaseRate encodes it; tests/estimator/joint_init_test.cc checks it against
// the closed form numerically. The initialiser does not rely on the mean alone: for each
// (alpha, beta_H) hypothesis it computes chi(t) and fits psi(t) = chi(t) - psi_lat(t) by a line,
// which gives w_r and psi0 exactly (the oscillation of chi is removed, not averaged).
//
// Algorithm of InitialiseSegment (for [t0, t1]):
//  1. Volts -> mG by the config's vendor curve (FieldFromVolts; out-of-table samples dropped),
//     a centred windowed-sinc low-pass (removes the ~50 Hz motor line; zero phase), body
//     components h_B = A^-1 (m - c0) with A the mounting axes (rows). Lateral c0 from channel
//     means over whole lateral cycles; axial c0 by matching |h_B| to the IGRF |H| (1-D
//     Gauss-Newton).
//  2. Lateral phase: psi_lat unwrapped (rate-predicted, so gaps of less than half a spin do not
//     slip), fitted by a polynomial (LateralPhaseFit): the lateral rate.
//  3. Axial: u(t) = h_Bx / |H(t)| fitted by c + A cos(w t) + B sin(w t) (frequency by a grid over
//     the periodogram, then golden-section refinement): w_p, time of the maximum, and
//     max/min = c +- amplitude -> the (alpha, beta_H) pairs of Eqs. (3.4.2-4/5) (up to four
//     branches: b - alpha = +-d, b + alpha = s or 2 pi - s).
//  4. Per branch: chi(t), psi = chi - psi_lat fitted by a line -> w_r, psi0 (and the RMS of the
//     line fit, which rejects wrong branches: their chi has the wrong shape).
//  5. L = cos b h + sin b (cos eta e1 + sin eta e2): a 1-D family in the azimuth eta of L about h
//     (the magnetometers cannot see a rotation about H; this family contains the report's
//     sign hypotheses of sections 3.1-3.2). theta follows from L, phi0 = theta - g(t_ref). Each
//     eta is scored by the lunar readouts: the spin-phase error e_k = atan2(n . m, up . m) at each
//     readout (zero when the Moon is in the sensor plane on the sensor side, pi on the wrong side;
//     models/lunar_sensor.h) through 1 - cos(e_k). A grid in eta, its local minima refined by
//     golden section.
//  6. Each candidate is scored by score = mean((h_B,pred - h_B,meas)^2) / sigma_mag^2 / 3
//     + mean(2 (1 - cos e_k)) / sigma_lunar^2, duplicates (axis within distinct_axis_rad along the
//     window) removed, sorted (lower is better), truncated to max_hypotheses.
// Cost: O(N) in the samples (filter, fits, 4 branches' chi) plus branches x eta grid (720) x
// readouts for the search, with the per-readout trigonometry precomputed. Measured (Release, this
// 2-core machine, shared): 40 s window (13 300 samples, 229 readouts) 50-70 ms; 10 s ~15 ms.
// Environment is sampled every environment_step_s and interpolated.
// Validity: the window must be well described by ONE torque-free cone. On the A09.209-1 preset
// this holds from ~80 s to ~350 s; under aerodynamic torque (ascent below ~90 s, descent after
// ~350 s) or over windows spanning drifts, the axial channel is not one sinusoid and the result
// is wrong (see the report of this module): use shorter segments there.
//
// Not done here: induced field (b1..b9 = 0), bias drift (c1 = c2 = 0), motor phases (0; amplitudes
// and frequency from the config), clock (0), lunar mu (the config's mounting).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/environment.h"
#include "problems/joint_parameters.h"

namespace spinaxis {

/// Options of InitialiseSegment.
struct JointInitOptions {
  double lowpass_cutoff_hz = 20.0;   ///< low-pass cutoff [Hz] (spin ~5.7 Hz, motor ~50 Hz)
  int lowpass_half_taps = 40;        ///< kernel half-length [samples]; kernel has 2n+1 taps
  int lateral_poly_degree = 2;       ///< degree of the lateral-phase polynomial, 1..5
  double min_precession_period_s = 1.0;  ///< shortest precession period searched [s]
  /// Longest precession period searched [s]; 0: 2 x the window length.
  double max_precession_period_s = 0.0;
  /// Use about every n-th telemetry sample (>= 1) in the axial fit and in the magnetometer score
  /// (of the low-passed samples the initialisation keeps, at least 5 per cutoff period: every
  /// round(n / their decimation)-th, at least every one).
  int axial_decimation = 8;
  int score_decimation = 4;
  double eta_grid_step_rad = 0.5 * kDegToRad;  ///< grid step of the azimuth of L about H [rad]
  double environment_step_s = 0.5;   ///< spacing of the environment samples [s], > 0
  double magnetometer_sigma_mG = 5.0;    ///< scale of the magnetometer residual in the score [mG]
  double lunar_phase_sigma_rad = 0.05;   ///< scale of the readout spin-phase error in the score [rad]
  double distinct_axis_rad = 3.0 * kDegToRad;  ///< hypotheses closer than this (max axis
                                               ///< angle along the window) are duplicates [rad]
  std::size_t max_hypotheses = 6;    ///< at most this many returned, >= 1
  double t_ref_s = -1.0;             ///< t_ref [s]; < 0: the middle of the window
  /// Throws InputError naming the first bad value.
  void Check() const;
};

/// One initial hypothesis, with its score (lower is better).
struct InitHypothesis {
  SegmentBlocks segment;          ///< L_NED, motion = [alpha, w_p, w_r, phi0, psi0], t_ref
  CalibrationBlocks calibration;  ///< c0 biases estimated, the rest nominal (file comment)
  double score = 0.0;             ///< see the file comment, step 6 [-]
  double magnetometer_rms_mG = 0.0;  ///< RMS of the predicted minus measured h_B [mG]
  double lunar_phase_rms_rad = 0.0;  ///< RMS of the readout spin-phase errors [rad] (0: none)
  std::size_t n_readouts = 0;        ///< lunar readouts in the window used
  double beta_H_rad = 0.0;           ///< angle between L and H of this branch [rad]
  double eta_rad = 0.0;              ///< azimuth of L about H (step 5) [rad]
  bool field_outside_cone = false;   ///< the branch's winding case (file comment)
  double line_fit_rms_rad = 0.0;     ///< RMS of the psi line fit of the branch (step 4) [rad]
  std::string label;                 ///< e.g. "branch 0, eta 123.5 deg"
};

/// Polynomial fit of the unwrapped lateral phase (step 2).
struct LateralPhaseFit {
  double t_ref_s = 0.0;             ///< the polynomial's origin [s]
  std::vector<double> coefficients; ///< c_k of psi_lat(t) = sum c_k (t - t_ref)^k [rad/s^k]
  double rate_rad_s = 0.0;          ///< d psi_lat / dt at t_ref (= c_1) [rad/s]
  double rms_rad = 0.0;             ///< fit residual RMS [rad]
};

/// Sinusoid fit of the normalised axial channel (step 3): u = c + amp cos(w_p (t - t_max)).
struct AxialFit {
  double precession_rate_rad_s = 0.0;  ///< w_p > 0 [rad/s]
  double mean = 0.0;                   ///< c [-]
  double amplitude = 0.0;              ///< amp >= 0 [-]
  double t_max_s = 0.0;                ///< a time of a maximum, nearest t_ref [s]
  double rms = 0.0;                    ///< fit residual RMS [-]
};

/// Everything InitialiseSegment found, besides the hypotheses.
struct JointInitDiagnostics {
  double t0_s = 0.0, t1_s = 0.0, t_ref_s = 0.0;  ///< window and reference time [s]
  std::size_t n_samples = 0;         ///< magnetometer samples used
  std::size_t n_dropped = 0;         ///< samples dropped (out of the vendor table)
  Eigen::Vector3d bias_c0_mG = Eigen::Vector3d::Zero();  ///< estimated c0 per sensor axis [mG]
  LateralPhaseFit lateral;
  AxialFit axial;
  double mean_field_mG = 0.0;        ///< mean IGRF |H| over the window [mG]
  std::size_t n_branches = 0;        ///< (alpha, beta_H) branches tried
  std::size_t n_readouts = 0;        ///< lunar readouts in the window
  double seconds = 0.0;              ///< wall time of InitialiseSegment [s]
};

/// The ranked hypotheses (best first) and the diagnostics.
struct JointInitResult {
  std::vector<InitHypothesis> hypotheses;
  JointInitDiagnostics diagnostics;
};

/// Mean lateral field-phase rate <d atan2(h_Bz, h_By) / dt> [rad/s] of the coning motion with
/// half-cone alpha [rad] in [0, pi], rates w_p, w_r [rad/s], for a field at beta_H [rad] in
/// [0, pi] from L (file comment): -w_r - sign(cos alpha) w_p outside the cone, -w_r inside.
double MeanLateralPhaseRate(double half_cone_rad, double beta_H_rad, double precession_rate_rad_s,
                            double relative_spin_rate_rad_s);

/// Unwrap a phase series [rad] sampled at t_s [s] (strictly increasing) using a rate prediction:
/// the rate is first estimated from the median wrapped step, then each step is taken as the
/// wrapped deviation from rate * dt, so gaps shorter than half a cycle do not slip a turn.
/// Throws InputError when sizes differ or fewer than 3 samples.
std::vector<double> UnwrapPhasePredicted(const std::vector<double>& t_s,
                                         const std::vector<double>& wrapped_rad);

/// Least-squares polynomial of an unwrapped phase about t_ref_s (degree 1..5). Throws InputError
/// for a bad degree or too few samples.
LateralPhaseFit FitPhasePolynomial(const std::vector<double>& t_s,
                                   const std::vector<double>& phase_rad, double t_ref_s,
                                   int degree);

/// Sinusoid fit u = c + amp cos(w (t - t_max)) with w searched in [2 pi / max_period,
/// 2 pi / min_period] (periodogram grid, then golden section). t_max is chosen nearest t_ref_s.
/// Throws InputError for bad periods or fewer than 8 samples.
AxialFit FitAxialSinusoid(const std::vector<double>& t_s, const std::vector<double>& u,
                          double min_period_s, double max_period_s, double t_ref_s);

/// The hypotheses for the segment [t0_s, t1_s] of a bundle (module comment). `environment` must
/// cover the window. Throws InputError for a bad window or options, or when the window holds fewer
/// than 100 usable magnetometer samples; ComputationError when no branch can be formed (e.g. the
/// axial channel does not oscillate, or |H| is zero).
JointInitResult InitialiseSegment(const FlightBundle& bundle, const Environment& environment,
                                  double t0_s, double t1_s,
                                  const JointInitOptions& options = JointInitOptions());

}  // namespace spinaxis
