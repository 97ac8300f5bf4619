// \brief Attitude continuity between two coning segments at their split time (a 3-vector rotation difference).
//
// Segment a (blocks L_a, motion_a, t_ref_a) and segment b (L_b, motion_b, t_ref_b) must give the
// same attitude at the split time t_s [s] (the rocket does not jump between segments):
//   R_a = R_NED_B^a(t_s),  R_b = R_NED_B^b(t_s)          models/coning.h (each segment's closed form)
//   D   = R_a^T R_b                                      body-frame rotation from b's to a's attitude
//   e   = Log(D) = theta * axis                          [rad], body components, |theta| <= pi
// Log is ceres::RotationMatrixToAngleAxis: it goes through the quaternion (sqrt(1 + trace) with the
// branch on the largest diagonal, never sqrt(0)) and takes theta = 2 atan2(|q_v|, q_w) with the
// exact small-angle branch e = 2 q_v at |q_v| = 0, so both values and Jets are finite at and near
// D = I (no acos). The residual is weighted with DiagonalNoise<3>::FromSigma(sigma [rad]).
// Only the attitude is tied; the rates may jump (segments exist where the motion changes).
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>
#include <ceres/rotation.h>

#include "models/coning.h"
#include "models/errors.h"
#include "problems/joint_parameters.h"
#include "problems/residual_utils.h"

namespace spinaxis {

/// Rotation difference Log(R_a(t_s)^T R_b(t_s)) [rad] of two segments (see the file comment).
/// Parameter blocks: L_a[3], motion_a[5], L_b[3], motion_b[5].
class AttitudeContinuityResidual
    : public AutoDiffResidual<AttitudeContinuityResidual, 3, kConingLSize, kConingMotionSize, kConingLSize,
                              kConingMotionSize> {
 public:
  static constexpr const char* kName = "attitude continuity residual";

  /// t_split_s: split time [s]; t_ref_a_s, t_ref_b_s: the segments' reference times [s] (all
  /// finite). Throws InputError otherwise.
  AttitudeContinuityResidual(double t_split_s, double t_ref_a_s, double t_ref_b_s)
      : t_split_s_(t_split_s), t_ref_a_s_(t_ref_a_s), t_ref_b_s_(t_ref_b_s) {
    if (!std::isfinite(t_split_s) || !std::isfinite(t_ref_a_s) || !std::isfinite(t_ref_b_s))
      throw InputError(std::string(kName) + ": non-finite split or reference time");
  }

  /// The weighted residual with an isotropic sigma [rad] (> 0). Throws InputError.
  static ceres::CostFunction* Create(double t_split_s, double t_ref_a_s, double t_ref_b_s, double sigma_rad) {
    return Base::Create(DiagonalNoise<3>::FromSigma(sigma_rad), t_split_s, t_ref_a_s, t_ref_b_s);
  }

  template <typename T>
  bool operator()(const T* L_a, const T* motion_a, const T* L_b, const T* motion_b, T* error) const {
    const Eigen::Matrix<T, 3, 3> R_a = RotationNedFromBody(ConingFromBlocks(L_a, motion_a, t_ref_a_s_), t_split_s_);
    const Eigen::Matrix<T, 3, 3> R_b = RotationNedFromBody(ConingFromBlocks(L_b, motion_b, t_ref_b_s_), t_split_s_);
    const Eigen::Matrix<T, 3, 3> D = R_a.transpose() * R_b;  // column-major, as ceres expects
    ceres::RotationMatrixToAngleAxis(D.data(), error);
    return true;
  }

 private:
  using Base = AutoDiffResidual<AttitudeContinuityResidual, 3, kConingLSize, kConingMotionSize, kConingLSize,
                                kConingMotionSize>;
  double t_split_s_;
  double t_ref_a_s_;
  double t_ref_b_s_;
};

/// Random-walk prior between the coning parameters of two consecutive pieces of a drifting
/// segment (the osculating torque-free motion changes slowly under a torque):
///   e = [ L_b/|L_b| - L_a/|L_a| (3, NED) , alpha_b - alpha_a , w_p,b - w_p,a , w_r,b - w_r,a ]
/// in [rad] and [rad/s], weighted by 1 / (sigma_k sqrt(dt)) with dt [s] the time between the
/// pieces' centres and sigma_k the random-walk densities [rad/sqrt(s)], [rad/s/sqrt(s)]. The phases
/// are not tied here: the attitude continuity residual ties them at the join.
/// Parameter blocks: L_a[3], motion_a[5], L_b[3], motion_b[5].
class ConingDriftResidual
    : public AutoDiffResidual<ConingDriftResidual, 6, kConingLSize, kConingMotionSize, kConingLSize,
                              kConingMotionSize> {
 public:
  static constexpr const char* kName = "coning drift prior";

  /// Random-walk densities of the drift (all finite, > 0).
  struct Densities {
    double L_rad_per_sqrt_s = 0.02;            ///< direction of L [rad/sqrt(s)]
    double half_cone_rad_per_sqrt_s = 0.01;    ///< alpha [rad/sqrt(s)]
    double rate_rad_s_per_sqrt_s = 0.005;      ///< w_p and w_r [rad/s/sqrt(s)]
  };

  /// dt_s > 0 [s]. Throws InputError on a bad dt or density.
  static ceres::CostFunction* Create(double dt_s, const Densities& d) {
    if (!(dt_s > 0.0 && std::isfinite(dt_s)))
      throw InputError(std::string(kName) + ": dt = " + std::to_string(dt_s) + " s must be > 0");
    const double sq = std::sqrt(dt_s);
    DiagonalNoise<6> noise;
    for (double v : {d.L_rad_per_sqrt_s, d.half_cone_rad_per_sqrt_s, d.rate_rad_s_per_sqrt_s}) {
      if (!(v > 0.0 && std::isfinite(v)))
        throw InputError(std::string(kName) + ": random-walk densities must be finite and > 0");
    }
    for (int i = 0; i < 3; ++i) noise.weights(i) = 1.0 / (d.L_rad_per_sqrt_s * sq);
    noise.weights(3) = 1.0 / (d.half_cone_rad_per_sqrt_s * sq);
    noise.weights(4) = noise.weights(5) = 1.0 / (d.rate_rad_s_per_sqrt_s * sq);
    return DriftBase::Create(noise);
  }

  template <typename T>
  bool operator()(const T* L_a, const T* motion_a, const T* L_b, const T* motion_b, T* error) const {
    const Eigen::Matrix<T, 3, 1> a(L_a[0], L_a[1], L_a[2]);
    const Eigen::Matrix<T, 3, 1> b(L_b[0], L_b[1], L_b[2]);
    const Eigen::Matrix<T, 3, 1> d = b / b.norm() - a / a.norm();
    error[0] = d(0);
    error[1] = d(1);
    error[2] = d(2);
    error[3] = motion_b[0] - motion_a[0];
    error[4] = motion_b[1] - motion_a[1];
    error[5] = motion_b[2] - motion_a[2];
    return true;
  }

 private:
  using DriftBase = AutoDiffResidual<ConingDriftResidual, 6, kConingLSize, kConingMotionSize,
                                     kConingLSize, kConingMotionSize>;
};

}  // namespace spinaxis
