// \brief The 1974 report's closed-form attitude equations (sections 1.4, 2.6, 3.1-3.4, 4.2) as
// pure functions: axis at a lunar readout, axis of precession, generated axis and simulated
// cosines, critical values, cone from the axial extrema, and the phase-shift table.
//
// Conventions (models/frames.h): every vector is in the launcher's NEU components, the report's
// (e_theta_c, e_phi_c, e_r_c). NEU is LEFT-handed as a triad, and the report's cross-product
// components, e.g. (He_N e_r_c) = y_m cos th cos ph - x_m cos th sin ph, are those of the
// PHYSICAL cross product, i.e. CrossN(H, e_N) (checked in the tests against TRIAD in NED).
// H = (x_m, y_m, z_m) is the unit field vector, M = (m1, m2, m3) the unit vector to the Moon;
// both are normalised on entry (they only need to be nonzero). Radians everywhere.
//
// Sensor frame of section 3.1: X = rocket axis, U = unit vector perpendicular to X toward the
// lunar sensor, W = X x U (physical, right-handed). The lunar sensor reads out when the Moon is
// in the X-U half plane on the sensor's side, so M = M_x X + M_u U with M_u >= 0.
//
// Typesetting errors of the report fixed here (each also noted at its use in the .cc):
//   (3.3-1) and (3.4.2-1): "sin alpha (sin w0 t + chi)" is sin alpha sin(w0 t + chi).
//   (3.3-1): the third unit vector "e_phi_c" is the precession frame's e_phi (as in 3.3-2, whose
//            a31..a33 are the components of e_phi).
//   (3.4.2-1): "H . alpha''" is H . e_r''.
//   (3.4.2) derivative: "[h_theta - sin(w0 t + chi) + h_phi cos(...)]" is
//            [-h_theta sin(w0 t + chi) + h_phi cos(w0 t + chi)], and "= h_phi/h_theta =
//            -h_phi/h_theta" is just tan(w0 t + chi) = h_phi / h_theta.
//   3.3 chi: the report writes chi = atan((H.e_theta)/(H.e_phi)) - w0 t0, but the maximum of
//            H.e_r'' = h_r cos a + sin a (h_theta cos psi + h_phi sin psi) is at (cos psi, sin psi)
//            = (h_theta, h_phi)/sin(beta_H), Eqs. (3.4.2-2/3): tan(w0 t0 + chi) = h_phi/h_theta.
//            The 3.3 argument order is inverted; chi = atan2(h_phi, h_theta) - w0 t0 is used.
//   3.1 text: "if the magnetometer parallel to the axis reads a zero magnetic field (refer to
//            section 2.6) ... M_x = (H.M)_2 / H_x" only follows from (3.1-7) when H_u, the
//            section-2.6 channel parallel to the lunar sensor, reads zero (with H_x = 0 it
//            divides by zero). MoonFromZeroLunarAxisChannel implements the formula as written
//            under that precondition; section 4.2's MoonFromZeroAxialChannel is the H_x = 0 case.
// Quadrants: the report's tan/atan forms (3.1-9, 3.2-2, 3.3-4) are evaluated with atan2 of the
// written numerator and denominator, which are cos(elevation) (sin az, cos az) times a positive
// factor, so atan2 gives the azimuth in the right quadrant. asin arguments that leave [-1, 1]
// through noise are clamped and flagged.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "models/frames.h"

namespace spinaxis::legacy {

// ---------------------------------------------------------------------------------------------
// Section 2.6 and 3.1: the Moon and the field in the sensor frame.
// ---------------------------------------------------------------------------------------------

/// The Moon's components in the X-U plane of the sensor frame.
struct MoonInSensorPlane {
  double m_x = 0.0;       ///< M_x: cos of the Moon's angle from the rocket axis [-]
  double m_u = 0.0;       ///< M_u: component along the lunar sensor's lateral direction [-], >= 0
  bool clamped = false;   ///< true when a ratio outside [-1, 1] (noise) was clamped
};

/// M_x = sin L, M_u = cos L for a lunar sensor angle L [rad] measured from the sensor centre
/// line toward the nose (section 2.1: -26 to +70 deg on A09.209-1). Throws InputError when L is
/// not finite or |L| > pi/2 (the Moon would be behind the sensor, M_u < 0).
MoonInSensorPlane MoonFromLunarSensorAngle(double lunar_angle_rad);

/// Section 3.1 (as written): when the channel parallel to the lunar sensor (H_u of section 2.6)
/// reads zero, (3.1-7) gives M_x = (H.M)_2 / H_x and M_u = sin(acos(M_x)).
/// field_N, moon_N: NEU, nonzero. h_x: normalised axial magnetometer [-].
/// Throws InputError on non-finite input, ComputationError when |H_x| < 1e-6 (the formula
/// divides by H_x) or when |(H.M)_2 / H_x| > 1.05 (the channel is not really zero, or the data
/// are inconsistent); a ratio in (1, 1.05] is clamped and flagged.
MoonInSensorPlane MoonFromZeroLunarAxisChannel(const Eigen::Vector3d& field_N,
                                               const Eigen::Vector3d& moon_N, double h_x);

/// Section 4.2: when the axial magnetometer reads zero (H_x ~ 0), (3.1-7) gives
/// M_u = (H.M)_2 / H_u and M_x = sin(acos(M_u)) (so M_x >= 0: the Moon toward the nose; the
/// report's form cannot give a Moon toward the tail). Same exceptions as above with H_u.
MoonInSensorPlane MoonFromZeroAxialChannel(const Eigen::Vector3d& field_N,
                                           const Eigen::Vector3d& moon_N, double h_u);

/// Field components along U and W from the lateral magnetometers (section 2.6):
/// U = Y cos chi + Z sin chi, W = X x U = -Y sin chi + Z cos chi, so
/// H_u = H_y cos chi + H_z sin chi (the report's equation) and H_w = -H_y sin chi + H_z cos chi.
struct LateralComponents {
  double h_u = 0.0;  ///< H_u [-] (same normalisation as the inputs)
  double h_w = 0.0;  ///< H_w [-]
};
/// h_y, h_z: normalised Y and Z magnetometer outputs [-]; chi_rad: angle from the Y magnetometer
/// axis to the lunar sensor axis about +X (45 deg on A09.209-1) [rad].
LateralComponents LateralComponentsFromYZ(double h_y, double h_z, double chi_rad);

/// Readings at a lunar readout time, in the sensor frame (normalised, unitless).
struct LunarReadoutReadings {
  double h_x = 0.0;  ///< H_x: axial magnetometer, cos of the field's angle from the axis [-]
  double m_x = 0.0;  ///< M_x [-] (e.g. from MoonFromLunarSensorAngle)
  double m_u = 0.0;  ///< M_u [-], >= 0; M_x^2 + M_u^2 must be 1 within 1e-6
  /// H_u [-] from the phase-shifted channel (section 2.6). When set, |H_w| = sqrt(1 - H_x^2 -
  /// H_u^2); when empty, |H_w| follows from the geometry alone (the Gram determinant of X, H, M:
  /// (HM_x)^2 = 1 - (H.M)^2 - H_x^2 - M_x^2 + 2 (H.M) H_x M_x).
  std::optional<double> h_u;
};

/// One of the two roots of Eqs. (3.1-8)/(3.1-9).
struct ReadoutAxisRoot {
  double h_w = 0.0;     ///< H_w of this root [-] (roots[0]: >= 0, roots[1]: <= 0)
  double hm_x = 0.0;    ///< (HM_x) = -H_w M_u = X . (H x M) (physical cross product) [-]
  ElAz axis;            ///< theta_x, phi_x [rad]
  Eigen::Vector3d axis_N = Eigen::Vector3d::Zero();  ///< unit axis from (theta_x, phi_x), NEU
  /// Norm of the unnormalised vector whose components are the numerators of (3.1-8)/(3.1-9)
  /// over 1 - (H.M)^2: 1 for consistent data; its departure measures the inconsistency.
  double raw_norm = 0.0;
  bool sin_el_clamped = false;  ///< the right side of (3.1-8) left [-1, 1] and was clamped
};

/// Both roots of the rocket axis at a lunar readout, Eqs. (3.1-6) to (3.1-9).
struct ReadoutAxisSolution {
  double hm_dot = 0.0;          ///< (H.M)_2 of Eq. (3.1-6) [-]
  double hw_radicand = 0.0;     ///< the radicand of |H_w| (or of |HM_x|) before clamping [-]
  bool radicand_clamped = false;  ///< the radicand was slightly negative (noise) and set to 0
  std::array<ReadoutAxisRoot, 2> roots;  ///< [0]: H_w >= 0, [1]: H_w <= 0
  /// The sign rule: the root whose H_w has the sign of the measured H_w (e.g. from
  /// LateralComponentsFromYZ). A measured H_w of exactly 0 picks roots[0] (then both coincide).
  const ReadoutAxisRoot& ForMeasuredHw(double measured_h_w) const;
};

/// Rocket axis elevation theta_x and azimuth phi_x at a lunar readout time, Eqs. (3.1-6)-(3.1-9),
/// both roots of the sign of H_w.
/// field_N, moon_N: field and Moon directions, NEU, nonzero (normalised here).
/// Throws InputError on non-finite input, M_u < 0, M_x^2 + M_u^2 off 1 by more than 1e-6 or
/// |H_x| > 1 + 1e-6; ComputationError when 1 - (H.M)^2 < 1e-10 (field and Moon parallel: the
/// two-vector solution is singular), when the radicand is below -0.05 (inconsistent readings),
/// or, without H_u, when M_u < 1e-9 (then H_w is undefined).
/// A radicand in [-0.05, 0) is clamped to 0 and flagged.
ReadoutAxisSolution AxisAtLunarReadout(const Eigen::Vector3d& field_N,
                                       const Eigen::Vector3d& moon_N,
                                       const LunarReadoutReadings& readings);

// ---------------------------------------------------------------------------------------------
// Section 3.2: the axis of precession from one axis orientation.
// ---------------------------------------------------------------------------------------------

/// One root of Eqs. (3.2-1)/(3.2-2).
struct PrecessionAxisRoot {
  double he_n_e_r = 0.0;  ///< (He_N e_r) = (H x e_N) . e_r (physical) of this root [-]
  ElAz axis;              ///< theta_p, phi_p [rad]
  Eigen::Vector3d axis_N = Eigen::Vector3d::Zero();  ///< unit e_r from (theta_p, phi_p), NEU
  bool sin_el_clamped = false;  ///< the asin argument of (3.2-1) left [-1, 1] and was clamped
};

/// Both roots of the axis of precession.
struct PrecessionAxisSolution {
  double cos_gamma1 = 0.0;          ///< cos gamma_1 = H . e_N [-]
  double radicand = 0.0;            ///< sin^2 a sin^2 b - (cos g1 - cos b cos a)^2 before clamping
  bool radicand_clamped = false;    ///< the radicand was slightly negative (noise) and set to 0
  std::array<PrecessionAxisRoot, 2> roots;  ///< [0]: (He_N e_r) >= 0, [1]: <= 0
  /// Sign rule from the axial magnetometer's slope: for the coning of (3.3-1) (e_N turning
  /// right-handed about e_r at omega_0), d(H.e_N)/dt = omega_0 (e_r x e_N) . H
  /// = -omega_0 (He_N e_r). So the root has sign(He_N e_r) = -sign(omega_0 * slope).
  /// axial_slope_per_s: d(H_x)/dt at the time of e_N [1/s]; omega0_rad_s: coning rate [rad/s].
  /// Throws ComputationError when the product is 0 (at an extremum both roots coincide anyway;
  /// use either root).
  const PrecessionAxisRoot& ForAxialSlope(double axial_slope_per_s, double omega0_rad_s) const;
};

/// Axis of precession (theta_p, phi_p) from one axis orientation e_N = (theta_x, phi_x), the cone
/// half-angle alpha and beta_H (angle between H and the precession axis), Eqs. (3.2-1)/(3.2-2)
/// with (He_N e_r) = +-sqrt(sin^2 a sin^2 b_H - (cos g1 - cos b_H cos a)^2).
/// field_N: NEU, nonzero. alpha_rad in (0, pi), beta_H_rad in [0, pi].
/// Throws InputError on non-finite or out-of-range input; ComputationError when sin^2 gamma_1 <
/// 1e-10 (axis along the field: singular) or the radicand is below -0.05 (alpha, beta_H and
/// gamma_1 violate the triangle inequality: no such precession axis). A radicand in
/// [-0.05, 0) is clamped to 0 and flagged.
PrecessionAxisSolution PrecessionAxis(const Eigen::Vector3d& field_N, const ElAz& axis,
                                      double alpha_rad, double beta_H_rad);

// ---------------------------------------------------------------------------------------------
// Section 3.3: generation of the axis at any time; section 3.4: simulated cosines, critical
// values, and the cone from the axial extrema.
// ---------------------------------------------------------------------------------------------

/// The precession frame of section 3.3, NEU components: e_r = axis of precession,
/// e_theta = d e_r / d theta = (-sin tp cos pp, -sin tp sin pp, cos tp),
/// e_phi = (1/cos tp) d e_r / d phi = (-sin pp, cos pp, 0). (e_r, e_theta, e_phi) is a
/// right-handed orthonormal triad physically (e_r x e_theta = e_phi).
struct PrecessionFrame {
  Eigen::Vector3d e_r_N;
  Eigen::Vector3d e_theta_N;
  Eigen::Vector3d e_phi_N;
};
PrecessionFrame MakePrecessionFrame(const ElAz& precession_axis);

/// Parameters of the generated coning, Eq. (3.3-1):
/// e_r''(t) = e_r cos a + e_theta sin a cos(w0 t + chi) + e_phi sin a sin(w0 t + chi).
struct LegacyConeModel {
  ElAz precession_axis;       ///< theta_p, phi_p [rad]
  double alpha_rad = 0.0;     ///< cone half-angle [rad]
  double omega0_rad_s = 0.0;  ///< coning rate [rad/s]; > 0 turns the axis right-handed about e_r
  double chi_rad = 0.0;       ///< phase [rad] (PhaseChiFromAxialMaximum)
};

/// chi = atan2(H.e_phi, H.e_theta) - w0 t0 for a time t0 [s] of a maximum of the axial
/// magnetometer (the 3.3 formula with its argument order fixed, see the file header).
/// Throws InputError on non-finite input; ComputationError when h_theta^2 + h_phi^2 < 1e-12
/// (field along the precession axis: the axial channel has no maximum).
double PhaseChiFromAxialMaximum(const Eigen::Vector3d& field_N, const ElAz& precession_axis,
                                double omega0_rad_s, double t0_s);

/// Generated rocket axis e_r''(t) at time t [s], Eq. (3.3-2), unit vector in NEU.
Eigen::Vector3d GeneratedAxisN(const LegacyConeModel& model, double t_s);
/// Its elevation theta_a and azimuth phi_a, Eqs. (3.3-3)/(3.3-4) [rad].
ElAz GeneratedAxisElAz(const LegacyConeModel& model, double t_s);

/// H_r''(t) = H . e_r''(t), Eq. (3.4-1): cosine of the field's angle from the generated axis.
double SimulatedMagneticCosine(const LegacyConeModel& model, const Eigen::Vector3d& field_N,
                               double t_s);
/// M_r''(t) = M . e_r''(t), Eq. (3.4-2): cosine of the Moon's angle from the generated axis.
double SimulatedLunarCosine(const LegacyConeModel& model, const Eigen::Vector3d& moon_N,
                            double t_s);

/// A critical value of a simulated cosine.
struct CriticalValue {
  double t_s = 0.0;       ///< time [s]
  double value = 0.0;     ///< the cosine there [-]: cos(beta -+ alpha), Eqs. (3.4.2-4/5)
  bool is_maximum = false;
};

/// Times and values of the maxima and minima of V . e_r''(t) (V = H gives H_r'', V = M gives
/// M_r'') in [t_begin_s, t_end_s], in time order: maxima where w0 t + chi = atan2(v_phi,
/// v_theta) + 2 pi k (Eqs. 3.4.2-2/3), minima half a turn later; values cos(beta_V - alpha)
/// and cos(beta_V + alpha) with cos beta_V = V . e_r.
/// Throws InputError on non-finite input, w0 = 0 or t_end < t_begin; ComputationError when
/// v_theta^2 + v_phi^2 < 1e-12 or sin(alpha) < 1e-12 (the cosine is constant).
std::vector<CriticalValue> CriticalValues(const LegacyConeModel& model,
                                          const Eigen::Vector3d& unit_vector_N, double t_begin_s,
                                          double t_end_s);

/// Extreme values of H_r'': max = cos(beta_H - alpha) (3.4.2-4), min = cos(beta_H + alpha)
/// (3.4.2-5).
struct AxialExtremes {
  double max = 0.0;  ///< [-]
  double min = 0.0;  ///< [-]
};
AxialExtremes AxialExtremesFromCone(double alpha_rad, double beta_H_rad);

/// Inverse use of (3.4.2-4/5): alpha = (acos(min) - acos(max))/2,
/// beta_H = (acos(min) + acos(max))/2.
/// Valid when alpha <= beta_H and alpha + beta_H <= pi: otherwise acos folds the angles and the
/// result is another (alpha, beta_H) pair with the same extremes (for alpha > beta_H the two
/// swap), which the axial channel alone cannot tell apart.
struct ConeFromExtremes {
  double alpha_rad = 0.0;   ///< cone half-angle [rad]
  double beta_H_rad = 0.0;  ///< field angle from the precession axis [rad]
  bool clamped = false;     ///< an extreme in (1, 1 + 0.05] in magnitude was clamped to +-1
};
/// max_cos, min_cos: maximum and minimum of the normalised axial magnetometer [-].
/// Throws InputError when not finite, max < min, or a magnitude exceeds 1.05.
ConeFromExtremes ConeFromAxialExtremes(double max_cos, double min_cos);

// ---------------------------------------------------------------------------------------------
// Section 1.4: the phase-shift table between measured and generated extrema.
// ---------------------------------------------------------------------------------------------

/// One row of an extremum table (Appendix A output or generated data).
struct ExtremumRecord {
  double t_s = 0.0;        ///< time of the maximum (or minimum) [s]
  double value_deg = 0.0;  ///< data value there [deg] (e.g. magnetic pitch angle)
  double delta_t_s = 0.0;  ///< associated Delta T [s] (the period to the next like extremum)
};

/// Which signal lags (section 1.4, Figure 15).
enum class PhaseRelation {
  kPredictedLagsOrCoincides,  ///< 0 <= chi <= 180 deg: predicted lags measured by chi
  kMeasuredLags,              ///< 180 < chi <= 360 deg: measured lags predicted by 360 - chi
};

/// A merged row: a measured extremum and the next generated one.
struct PhaseShiftRow {
  ExtremumRecord measured;
  ExtremumRecord generated;
  double chi_deg = 0.0;  ///< [(T_gen - T_meas) / Delta T_meas] x 360, in [0, 360] [deg]
  PhaseRelation relation = PhaseRelation::kPredictedLagsOrCoincides;
  double lag_deg = 0.0;  ///< chi for kPredictedLagsOrCoincides, 360 - chi for kMeasuredLags [deg]
};

/// chi = (T_gen - T_meas) / Delta T_meas * 360 [deg] (section 1.4). Throws InputError when
/// delta_t_meas_s <= 0 or an input is not finite.
double PhaseShiftDeg(double t_gen_s, double t_meas_s, double delta_t_meas_s);
/// The lag/lead rule for a chi [deg] in [0, 360].
PhaseRelation PhaseRelationFromChi(double chi_deg);

/// Merges the two tables in time order and pairs each measured extremum with the next
/// generated one at or after it; the pair is kept when T_gen <= T_meas + Delta T_meas (the
/// report's condition), so chi is in [0, 360]. Measured rows with no such partner are left out.
/// Throws InputError when a table is not in nondecreasing time order, a time is not finite or a
/// measured Delta T is not positive.
std::vector<PhaseShiftRow> PhaseShiftTable(const std::vector<ExtremumRecord>& measured,
                                           const std::vector<ExtremumRecord>& generated);

}  // namespace spinaxis::legacy
