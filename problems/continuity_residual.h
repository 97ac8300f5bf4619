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

}  // namespace spinaxis
