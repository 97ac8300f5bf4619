// \brief Residuals of the gyro fusion (beyond the report): gyro gimbal angles with a drift model,
// and magnetometer samples, both against an attitude R_NED_B(t) = Exp(c(t)) R_gyro(t) that is the
// gyro attitude corrected by a slowly varying rotation vector c(t) in NED (a cubic B-spline).
//
// ---- Why the correction is on the left, in NED (the platform's frame) ---------------------------
// A gyro platform drifts as a slow rotation of its inertially fixed reference: in NED it is a few
// deg/h, smooth; seen in body axes it would spin with the rocket (2 Hz), so a body-frame correction
// would need knots every few ms. Pitch and yaw drift rotate the gimbal axes, which are inertial;
// roll drift is a rotation about e_r(t), which cones slowly (precession 10-20 s): a spline with
// knots every 1-2 s follows it.
//
// ---- The gimbal model, templated (models/gyro_platform.h, file comment) ---------------------------
// R_NED_B(g) = R_NED_P * P(y, p, q),  q = r + (TDC angle) - (notch - pi/2),
// P's columns are e_r, e_1, e_2 in platform components X, Y, Z:
//   e_r = (cp cy, sy, sp cy),  Y'' = (-cp sy, cy, -sp sy),  Z'' = (-sp, 0, cp),
//   e_1 = Y'' cos q + Z'' sin q,  e_2 = Z'' cos q - Y'' sin q,
// R_NED_P = NedFromNeu * a_N^T (a_N = GyroAxesN, rows X, Y, Z in NEU; det a_N = -1, so R_NED_P is
// a proper rotation). GimbalModel::RotationNedFromGimbal<T> reproduces AttitudeNedFromGyro for
// double and ceres::Jet (the test checks it against the model).
//
// ---- Gyro angle residual (GyroAngleResidual) -------------------------------------------------------
// Measured gimbal angles g_k (roll, pitch, yaw [rad]) = angles of the true attitude + drift d(t_k)
// + white noise, with the drift model d(t) = b + w (t - t_ref) per channel (b [rad], w [rad/s]).
// Estimated attitude at t_k: R_k = Exp(c(t_k)) R_gyro,k (R_gyro,k = R_NED_B(g_k), a constant).
//   R_dc   = R_NED_B(g_k - d(t_k))                        the drift-corrected gyro attitude
//   phi_B  = Log(R_dc^T R_k)                              body rotation vector between them [rad]
//   e      = G_k phi_B                                    in gimbal-angle units [rad]
// with G_k = (d phi_B / d g)^-1 at g_k (3x3, precomputed numerically from the model), so that e is
// the gimbal-angle error to first order in the (noise-sized) residual, and is weighted by the
// gimbal angle noise sigma. Exact in the drift (no small-drift approximation). Not valid near
// gimbal lock (|yaw| -> 90 deg, G_k singular): the caller skips such samples.
//
// ---- Magnetometer residual on the corrected gyro attitude (GyroMagnetometerResidual) ---------------
// The chain of problems/magnetometer_residual.h (MagnetometerChainConstants, bias and induced blocks
// of problems/joint_parameters.h, the same vendor curves), with the attitude above instead of a cone:
//   b_i = R_gyro(t_i)^T Exp(-c(t_i)) f_NED_i     true field in body components [mG]
//   m_i = (I + Bmat) A b_i + c0 + c1 tau + c2 tau^2                          Eq. (2.5-1)
//   e_i = VendorCurve_j(m_ij) - V_meas_ij [V]     (kVolts)   or m_ij - m_meas_ij [mG] (kFieldMg)
// R_gyro(t_i) is the gyro attitude interpolated (slerp) to the magnetometer time by the caller.
// The motor line is not modelled: the caller low-passes it away (as the joint estimator does).
//
// ---- The spline (UniformCubicSpline3) ----------------------------------------------------------------
// c(t) = sum_{j=0..3} B_j(u) c_{i+j}, s = (t - t0)/h, i = floor(s), u = s - i, the uniform cubic
// B-spline basis B_0 = (1-u)^3/6, B_1 = (3u^3 - 6u^2 + 4)/6, B_2 = (-3u^3 + 3u^2 + 3u + 1)/6,
// B_3 = u^3/6. Control points c_i [rad] are parameter blocks of size 3; knots span [t0, t1] with
// n = ceil((t1 - t0)/h) + 3 control points.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <ceres/rotation.h>

#include "models/errors.h"
#include "models/frames.h"
#include "models/gyro_platform.h"
#include "models/magnetometer_model.h"
#include "problems/joint_parameters.h"
#include "problems/magnetometer_residual.h"
#include "problems/residual_utils.h"

namespace spinaxis {

inline constexpr int kSplineKnotSize = 3;  ///< rotation-vector control point [rad], NED
inline constexpr int kGyroDriftSize = 6;   ///< [b_roll b_pitch b_yaw] [rad], [w_r w_p w_y] [rad/s]

/// Uniform cubic B-spline basis weights B_0..B_3 at u in [0, 1].
inline std::array<double, 4> CubicBSplineWeights(double u) {
  const double u2 = u * u, u3 = u2 * u, v = 1.0 - u;
  return {v * v * v / 6.0, (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0, (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0,
          u3 / 6.0};
}

/// Layout of a uniform cubic spline of a 3-vector over [t0_s, t1_s] (file comment).
struct UniformCubicSpline3 {
  double t0_s = 0.0;       ///< first knot [s]
  double spacing_s = 1.0;  ///< knot spacing h [s], > 0
  int num_control = 4;     ///< control points, >= 4

  /// Layout covering [t0_s, t1_s] with spacing h [s]. Throws InputError unless t1 > t0 and h > 0.
  static UniformCubicSpline3 Covering(double t0_s, double t1_s, double spacing_s) {
    if (!(std::isfinite(t0_s) && std::isfinite(t1_s) && t1_s > t0_s))
      throw InputError("spline: need a finite interval with t1 > t0");
    if (!(spacing_s > 0.0 && std::isfinite(spacing_s))) throw InputError("spline: knot spacing must be > 0 s");
    UniformCubicSpline3 s;
    s.t0_s = t0_s;
    s.spacing_s = spacing_s;
    s.num_control = static_cast<int>(std::ceil((t1_s - t0_s) / spacing_s - 1e-9)) + 3;
    return s;
  }
  /// First control point index i and basis weights at t [s] (t clamped to the covered span).
  int Locate(double t_s, std::array<double, 4>* weights) const {
    const int segments = num_control - 3;
    double s = (t_s - t0_s) / spacing_s;
    int i = static_cast<int>(std::floor(s));
    if (i < 0) i = 0;
    if (i > segments - 1) i = segments - 1;
    double u = s - i;
    u = std::clamp(u, 0.0, 1.0);
    *weights = CubicBSplineWeights(u);
    return i;
  }
};

/// The templated gimbal model (file comment): constant parts of AttitudeNedFromGyro.
struct GimbalModel {
  Eigen::Matrix3d R_NED_P = Eigen::Matrix3d::Identity();  ///< platform components -> NED
  double roll_offset_rad = 0.0;                           ///< q - r [rad]

  /// From the references. Throws InputError from ref.Check().
  static GimbalModel FromReference(const GyroReference& ref) {
    GimbalModel m;
    const Eigen::Matrix3d a_N = GyroAxesN(ref);
    m.R_NED_P = Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal() * a_N.transpose();
    m.roll_offset_rad = ref.TdcAngleRad() - (ref.notch_angle_rad - kPi / 2);
    return m;
  }

  /// R_NED_B for gimbal angles roll, pitch, yaw [rad] (AttitudeNedFromGyro, templated).
  template <typename T>
  Eigen::Matrix<T, 3, 3> RotationNedFromGimbal(const T& roll, const T& pitch, const T& yaw) const {
    using std::cos;
    using std::sin;
    const T cy = cos(yaw), sy = sin(yaw), cp = cos(pitch), sp = sin(pitch);
    const T q = roll + T(roll_offset_rad);
    const T cq = cos(q), sq = sin(q);
    const Eigen::Matrix<T, 3, 1> er(cp * cy, sy, sp * cy);
    const Eigen::Matrix<T, 3, 1> y2(-cp * sy, cy, -sp * sy);
    const Eigen::Matrix<T, 3, 1> z2(-sp, T(0.0), cp);
    Eigen::Matrix<T, 3, 3> P;
    P.col(0) = er;
    P.col(1) = y2 * cq + z2 * sq;
    P.col(2) = z2 * cq - y2 * sq;
    return R_NED_P.template cast<T>() * P;
  }

  /// G = (d phi_B / d g)^-1 at g = (roll, pitch, yaw) [rad], by central differences: maps a small
  /// body rotation vector between two attitudes to gimbal-angle differences. Throws
  /// ComputationError near gimbal lock (|det| <= 1e-6).
  Eigen::Matrix3d GimbalFromBodyRotation(double roll, double pitch, double yaw) const {
    const Eigen::Matrix3d R0 = RotationNedFromGimbal<double>(roll, pitch, yaw);
    Eigen::Matrix3d J;
    const double h = 1e-6;
    for (int j = 0; j < 3; ++j) {
      double gp[3] = {roll, pitch, yaw}, gm[3] = {roll, pitch, yaw};
      gp[j] += h;
      gm[j] -= h;
      const Eigen::Matrix3d Rp = R0.transpose() * RotationNedFromGimbal<double>(gp[0], gp[1], gp[2]);
      const Eigen::Matrix3d Rm = R0.transpose() * RotationNedFromGimbal<double>(gm[0], gm[1], gm[2]);
      const Eigen::AngleAxisd ap(Rp), am(Rm);
      J.col(j) = (ap.axis() * ap.angle() - am.axis() * am.angle()) / (2.0 * h);
    }
    // |det J| = cos(yaw) for this gimbal order (columns are unit rotation axes): ~0 at gimbal lock.
    if (!(std::abs(J.determinant()) > 1e-6))
      throw ComputationError("gyro residual: gimbal lock (|yaw| near 90 deg), sample unusable");
    return J.inverse();
  }
};

/// Spline value sum_j w_j c_j of four control points (templated).
template <typename T>
Eigen::Matrix<T, 3, 1> SplineValue(const std::array<double, 4>& w, const T* c0, const T* c1, const T* c2,
                                   const T* c3) {
  Eigen::Matrix<T, 3, 1> v;
  for (int k = 0; k < 3; ++k) v(k) = T(w[0]) * c0[k] + T(w[1]) * c1[k] + T(w[2]) * c2[k] + T(w[3]) * c3[k];
  return v;
}

/// Gyro gimbal-angle residual (file comment). Blocks: 4 spline control points [3] and drift [6].
/// Error [rad], rows roll, pitch, yaw.
class GyroAngleResidual
    : public AutoDiffResidual<GyroAngleResidual, 3, kSplineKnotSize, kSplineKnotSize, kSplineKnotSize,
                              kSplineKnotSize, kGyroDriftSize> {
 public:
  static constexpr const char* kName = "gyro angle residual";

  /// t_s [s]: sample time; measured_rad: roll, pitch, yaw [rad]; weights: spline basis at t_s;
  /// drift_t_ref_s [s]. Throws InputError for non-finite inputs, ComputationError at gimbal lock.
  GyroAngleResidual(const GimbalModel& model, double t_s, const Eigen::Vector3d& measured_rad,
                    const std::array<double, 4>& weights, double drift_t_ref_s)
      : model_(model), t_s_(t_s), measured_(measured_rad), weights_(weights), drift_t_ref_s_(drift_t_ref_s) {
    if (!std::isfinite(t_s) || !measured_rad.allFinite() || !std::isfinite(drift_t_ref_s))
      throw InputError("gyro angle residual: non-finite time, angle or drift reference time");
    R_gyro_ = model_.RotationNedFromGimbal<double>(measured_(0), measured_(1), measured_(2));
    G_ = model_.GimbalFromBodyRotation(measured_(0), measured_(1), measured_(2));
  }

  template <typename T>
  bool operator()(const T* c0, const T* c1, const T* c2, const T* c3, const T* drift, T* error) const {
    using Mat3 = Eigen::Matrix<T, 3, 3>;
    const Eigen::Matrix<T, 3, 1> c = SplineValue<T>(weights_, c0, c1, c2, c3);
    Mat3 Rc;
    ceres::AngleAxisToRotationMatrix(c.data(), ceres::ColumnMajorAdapter3x3(Rc.data()));
    const Mat3 R_est = Rc * R_gyro_.template cast<T>();
    const T tau = T(t_s_ - drift_t_ref_s_);
    const Mat3 R_dc = model_.RotationNedFromGimbal<T>(T(measured_(0)) - drift[0] - drift[3] * tau,
                                                      T(measured_(1)) - drift[1] - drift[4] * tau,
                                                      T(measured_(2)) - drift[2] - drift[5] * tau);
    const Mat3 D = R_dc.transpose() * R_est;
    Eigen::Matrix<T, 3, 1> phi;
    ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(D.data()), phi.data());
    const Eigen::Matrix<T, 3, 1> e = G_.template cast<T>() * phi;
    for (int k = 0; k < 3; ++k) error[k] = e(k);
    return true;
  }

  const Eigen::Matrix3d& RotationGyro() const { return R_gyro_; }  ///< R_NED_B(g_k)

 private:
  GimbalModel model_;
  double t_s_;
  Eigen::Vector3d measured_;
  std::array<double, 4> weights_;
  double drift_t_ref_s_;
  Eigen::Matrix3d R_gyro_, G_;
};

/// Magnetometer sample residual on the corrected gyro attitude (file comment). Blocks: 4 spline
/// control points [3], bias [9], induced [9] (problems/joint_parameters.h). Error [V] or [mG].
template <MagnetometerOutput kOutput = MagnetometerOutput::kVolts>
class GyroMagnetometerResidual
    : public AutoDiffResidual<GyroMagnetometerResidual<kOutput>, 3, kSplineKnotSize, kSplineKnotSize,
                              kSplineKnotSize, kSplineKnotSize, kBiasSize, kInducedSize> {
 public:
  static constexpr const char* kName = "gyro magnetometer residual";

  /// sample: time, measured output and field (NED) [mG]; R_gyro_NED_B: the gyro attitude at
  /// sample.t_s; weights: spline basis there. Throws InputError on bad constants or non-finite
  /// values.
  GyroMagnetometerResidual(const MagnetometerResidualSample& sample, const Eigen::Matrix3d& R_gyro_NED_B,
                           const std::array<double, 4>& weights, const MagnetometerChainConstants& constants)
      : sample_(sample), R_gyro_(R_gyro_NED_B), weights_(weights), constants_(constants) {
    constants_.Check(kOutput);
    if (!std::isfinite(sample.t_s) || !sample.measured.allFinite() || !sample.field_NED_mG.allFinite() ||
        !R_gyro_NED_B.allFinite())
      throw InputError("gyro magnetometer residual: non-finite time, measurement, field or attitude");
  }

  template <typename T>
  bool operator()(const T* c0, const T* c1, const T* c2, const T* c3, const T* bias, const T* induced,
                  T* error) const {
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Vec3 minus_c = -SplineValue<T>(weights_, c0, c1, c2, c3);
    const Vec3 f = sample_.field_NED_mG.template cast<T>();
    Vec3 f_rot;
    ceres::AngleAxisRotatePoint(minus_c.data(), f.data(), f_rot.data());
    const Vec3 field_B = R_gyro_.transpose().template cast<T>() * f_rot;
    Eigen::Matrix<T, 3, 3> gain = Eigen::Matrix<T, 3, 3>::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) gain(r, c) += induced[3 * r + c];
    const T tau = T(sample_.t_s - constants_.bias_t_ref_s);
    const Vec3 m = gain * (constants_.axes_B.template cast<T>() * field_B) + Vec3(bias[0], bias[1], bias[2]) +
                   Vec3(bias[3], bias[4], bias[5]) * tau + Vec3(bias[6], bias[7], bias[8]) * (tau * tau);
    for (int j = 0; j < 3; ++j) {
      if constexpr (kOutput == MagnetometerOutput::kVolts) {
        error[j] = (*constants_.curves)[static_cast<std::size_t>(j)].VoltsFromField(m(j)) - T(sample_.measured(j));
      } else {
        error[j] = m(j) - T(sample_.measured(j));
      }
    }
    return true;
  }

 private:
  MagnetometerResidualSample sample_;
  Eigen::Matrix3d R_gyro_;
  std::array<double, 4> weights_;
  MagnetometerChainConstants constants_;
};

}  // namespace spinaxis
