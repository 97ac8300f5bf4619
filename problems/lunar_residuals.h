// \brief Lunar sensor residuals of the joint estimator: readout time (plane residual) and lunar angle.
//
// A readout stamped t_k on the lunar sensor clock happened at t = t_k - clock on the magnetometer
// time base (clock[1], problems/joint_parameters.h). With the Moon direction moon_NED at t_k (unit,
// NED components, converted once from the environment's NEU with NedFromNeu; constant here):
//   R       = R_NED_B(t_k - clock)                      models/coning.h (a Jet time: clock is estimated)
//   m_B     = R^T moon_NED                              Moon in body components
//   u_B     = InstrumentAxisB(lambda, mu)               sensor axis, lambda constant, mu = lunar_mu[0]
//   n_B     = (0, -sin mu, cos mu)                      unit normal of the plane (rocket axis, u_B)
//   g       = m_B . n_B / |m_B|                         models/lunar_sensor.h LunarSensorGeometry
//                                                       (section 2.1: the sensor reads out when the
//                                                       Moon crosses the plane of x_B and u_B)
// Readout time:  e = g                       [dimensionless, ~rad]; a readout means g = 0. Near a
//                readout g(t_k + dt) ~ -(omega_x m_y - omega_y m_x) dt ~ -omega_x cos(angle) dt, so
//                a timing sigma sigma_t [s] maps to sigma_g ~ |omega_x| sigma_t (plus a floor for
//                the sensor's slit width): the caller gives sigma_g.
// Lunar angle:   e = wrap(angle_pred - angle_meas)   [rad], angle_pred = atan2(m_B . x_B, m_B . up_B)
//                - (pi/2 - lambda), the Moon's angle from the sensor centre line toward the nose
//                (the report's lunar angle, section 2.1; photometer-derived angles of section 3.5's
//                set L use the same residual). wrap takes the difference to [-pi, pi) on its value.
// Both are weighted in problems/residual_utils.h: Create(DiagonalNoise<1>::FromSigma(sigma), ...).
//
// Parameter blocks: L_NED[3], motion[5], clock[1], lunar_mu[1].
// A readout residual has TWO zeros per spin (the Moon crossing the plane on the sensor's side,
// side > 0, and on the opposite side): the initialisation must put the spin phase within a
// quarter turn, as for the magnetometer fit.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>

#include "models/coning.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/lunar_sensor.h"
#include "problems/joint_parameters.h"
#include "problems/residual_utils.h"

namespace spinaxis {

namespace lunar_residual_detail {

/// Throws InputError unless the lunar residual's inputs are usable.
inline void CheckInputs(const char* name, double t_stamp_s, const Eigen::Vector3d& moon_NED,
                        double lambda_rad) {
  if (!std::isfinite(t_stamp_s)) throw InputError(std::string(name) + ": non-finite readout time stamp");
  if (!moon_NED.allFinite() || !(moon_NED.norm() > 0.0))
    throw InputError(std::string(name) + " at t = " + std::to_string(t_stamp_s) +
                     " s: the Moon direction must be finite and nonzero");
  if (!(lambda_rad > 0.0 && lambda_rad < kPi))
    throw InputError(std::string(name) + ": lunar sensor lambda = " + std::to_string(lambda_rad) +
                     " rad; need 0 < lambda < pi");
}

/// Moon geometry at the readout stamped t_stamp_s for the blocks (time t_stamp_s - clock).
template <typename T>
LunarGeometryT<T> GeometryAt(const T* L_NED, const T* motion, const T* clock, const T* lunar_mu,
                             double segment_t_ref_s, double t_stamp_s, const Eigen::Vector3d& moon_NED,
                             double lambda_rad) {
  const ConingParams<T> coning = ConingFromBlocks(L_NED, motion, segment_t_ref_s);
  const T t_mag_s = T(t_stamp_s) - clock[0];
  const Eigen::Matrix<T, 3, 3> R_NED_B = RotationNedFromBody(coning, t_mag_s);
  const Eigen::Matrix<T, 3, 1> moon_B = R_NED_B.transpose() * moon_NED.template cast<T>();
  return LunarSensorGeometry(T(lambda_rad), lunar_mu[0], moon_B);
}

}  // namespace lunar_residual_detail

/// Readout-time residual: the plane residual g at the readout (see the file comment).
class LunarReadoutResidual
    : public AutoDiffResidual<LunarReadoutResidual, 1, kConingLSize, kConingMotionSize, 1, 1> {
 public:
  static constexpr const char* kName = "lunar readout residual";

  /// t_stamp_s: readout time on the lunar sensor clock [s]; moon_NED: Moon direction at t_stamp_s
  /// (NED components, nonzero); lambda_rad: sensor axis angle from the rocket axis [rad], in
  /// (0, pi); segment_t_ref_s: the coning segment's t_ref [s]. Throws InputError on bad input.
  LunarReadoutResidual(double t_stamp_s, const Eigen::Vector3d& moon_NED, double lambda_rad,
                       double segment_t_ref_s)
      : t_stamp_s_(t_stamp_s), moon_NED_(moon_NED), lambda_rad_(lambda_rad), segment_t_ref_s_(segment_t_ref_s) {
    lunar_residual_detail::CheckInputs(kName, t_stamp_s, moon_NED, lambda_rad);
    moon_NED_.normalize();
  }

  /// sigma_g [dimensionless] for a timing sigma [s] at a spin rate [rad/s], with a floor:
  /// sqrt((|spin| sigma_t)^2 + floor^2). Throws InputError unless the result is finite and > 0.
  static double SigmaG(double spin_rate_rad_s, double timing_sigma_s, double floor) {
    const double s = std::hypot(spin_rate_rad_s * timing_sigma_s, floor);
    if (!(s > 0.0 && std::isfinite(s)))
      throw InputError("lunar readout residual: sigma_g = " + std::to_string(s) + " must be finite and > 0");
    return s;
  }

  template <typename T>
  bool operator()(const T* L_NED, const T* motion, const T* clock, const T* lunar_mu, T* error) const {
    error[0] = lunar_residual_detail::GeometryAt(L_NED, motion, clock, lunar_mu, segment_t_ref_s_,
                                                 t_stamp_s_, moon_NED_, lambda_rad_)
                   .plane_residual;
    return true;
  }

 private:
  double t_stamp_s_;
  Eigen::Vector3d moon_NED_;
  double lambda_rad_;
  double segment_t_ref_s_;
};

/// Lunar-angle residual: predicted minus measured angle from the sensor centre line toward the
/// nose [rad], wrapped to [-pi, pi) (see the file comment).
class LunarAngleResidual
    : public AutoDiffResidual<LunarAngleResidual, 1, kConingLSize, kConingMotionSize, 1, 1> {
 public:
  static constexpr const char* kName = "lunar angle residual";

  /// As LunarReadoutResidual, plus the measured angle [rad] (finite). Throws InputError on bad input.
  LunarAngleResidual(double t_stamp_s, double angle_measured_rad, const Eigen::Vector3d& moon_NED,
                     double lambda_rad, double segment_t_ref_s)
      : t_stamp_s_(t_stamp_s),
        angle_measured_rad_(angle_measured_rad),
        moon_NED_(moon_NED),
        lambda_rad_(lambda_rad),
        segment_t_ref_s_(segment_t_ref_s) {
    lunar_residual_detail::CheckInputs(kName, t_stamp_s, moon_NED, lambda_rad);
    if (!std::isfinite(angle_measured_rad))
      throw InputError(std::string(kName) + " at t = " + std::to_string(t_stamp_s) +
                       " s: non-finite measured angle");
    moon_NED_.normalize();
  }

  template <typename T>
  bool operator()(const T* L_NED, const T* motion, const T* clock, const T* lunar_mu, T* error) const {
    const T diff = lunar_residual_detail::GeometryAt(L_NED, motion, clock, lunar_mu, segment_t_ref_s_,
                                                     t_stamp_s_, moon_NED_, lambda_rad_)
                       .angle_rad -
                   T(angle_measured_rad_);
    // Wrap on the value part only (a constant shift: derivatives unchanged).
    const double d = vendor_curve_detail::ScalarPart(diff);
    error[0] = diff - T(2.0 * kPi * std::floor((d + kPi) / (2.0 * kPi)));
    return true;
  }

 private:
  double t_stamp_s_;
  double angle_measured_rad_;
  Eigen::Vector3d moon_NED_;
  double lambda_rad_;
  double segment_t_ref_s_;
};

}  // namespace spinaxis
