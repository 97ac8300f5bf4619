// \brief Prior residuals of the joint estimator: a Gaussian prior on any block, a tangent-plane prior on a unit vector.
//
// GaussianPrior<N> (any N-block: bias, induced field, motor, clock, lunar_mu, motion ...):
//   e = x - mean                                      [units of the block]
//   r = S e,  S^T S = Sigma^-1                        (SqrtInformation<N>, problems/residual_utils.h)
// so 1/2 |r|^2 = 1/2 (x - mean)^T Sigma^-1 (x - mean): the prior the design asks for wherever a
// parameter is weakly observable (e.g. the induced field along the spin axis, or clock vs lunar_mu).
//
// UnitVectorPrior (L_NED[3] on ceres::SphereManifold<3>) about a unit mean L0:
//   l   = L / |L|
//   e_k = 2 (t_k . l) / (1 + L0 . l),   k = 1, 2      [rad]
// with the tangent basis t_1, t_2 = columns 1, 2 of ConingReferenceFrame(L0) (models/coning.h:
// t_1 = the "up" direction perpendicular to L0, t_2 = L0 x t_1; "north" for a vertical L0).
// This is the stereographic projection from -L0: |e| = 2 tan(theta / 2) = theta + theta^3/12 + ...
// for the angle theta between l and L0, so e is the small-angle offset in radians, exact to
// first order, smooth at theta = 0 (no acos, no sqrt(0)), and growing without bound toward the
// antipode (which is therefore never a false minimum). A sqrt-information 2x2 in the (t_1, t_2)
// basis expresses an anisotropic prior; TangentBasis() returns that basis.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>

#include "models/coning.h"
#include "models/errors.h"
#include "problems/residual_utils.h"

namespace spinaxis {

/// Gaussian prior on an N-parameter block: error x - mean (weight it with SqrtInformation<N>).
template <int N>
class GaussianPrior : public AutoDiffResidual<GaussianPrior<N>, N, N> {
 public:
  static constexpr const char* kName = "Gaussian prior";

  /// mean: prior mean [units of the block] (finite). Throws InputError otherwise.
  explicit GaussianPrior(const Eigen::Matrix<double, N, 1>& mean) : mean_(mean) {
    if (!mean_.allFinite()) throw InputError("Gaussian prior: non-finite mean");
  }

  /// The weighted prior with mean and square-root information S (S^T S = covariance^-1).
  static ceres::CostFunction* Create(const Eigen::Matrix<double, N, 1>& mean,
                                     const Eigen::Matrix<double, N, N>& sqrt_information) {
    return Base::Create(SqrtInformation<N>{sqrt_information}, mean);
  }
  /// The weighted prior with independent sigmas [units of the block] (> 0). Throws InputError.
  static ceres::CostFunction* CreateDiagonal(const Eigen::Matrix<double, N, 1>& mean,
                                             const Eigen::Matrix<double, N, 1>& sigma) {
    DiagonalNoise<N> noise;
    for (int i = 0; i < N; ++i) {
      if (!(sigma(i) > 0.0 && std::isfinite(sigma(i))))
        throw InputError("Gaussian prior: sigma of element " + std::to_string(i) + " = " +
                         std::to_string(sigma(i)) + "; need a finite value > 0");
      noise.weights(i) = 1.0 / sigma(i);
    }
    return Base::Create(noise, mean);
  }

  template <typename T>
  bool operator()(const T* x, T* error) const {
    for (int i = 0; i < N; ++i) error[i] = x[i] - T(mean_(i));
    return true;
  }

 private:
  using Base = AutoDiffResidual<GaussianPrior<N>, N, N>;
  Eigen::Matrix<double, N, 1> mean_;
};

/// Prior on a unit 3-vector (e.g. L_NED) as a 2-vector tangent-plane offset [rad] from its mean.
class UnitVectorPrior : public AutoDiffResidual<UnitVectorPrior, 2, 3> {
 public:
  static constexpr const char* kName = "unit-vector prior";

  /// mean: prior direction (nonzero, finite; normalised here). Throws InputError otherwise.
  explicit UnitVectorPrior(const Eigen::Vector3d& mean) {
    if (!mean.allFinite() || !(mean.norm() > 0.0))
      throw InputError("unit-vector prior: the mean direction must be finite and nonzero");
    mean_ = mean.normalized();
    basis_ = TangentBasis(mean_);
  }

  /// The tangent basis [t_1 t_2] (3x2, columns) at a unit direction (see the file comment).
  static Eigen::Matrix<double, 3, 2> TangentBasis(const Eigen::Vector3d& mean) {
    const Eigen::Matrix3d C = ConingReferenceFrame<double>(mean);
    return C.rightCols<2>();
  }

  /// The weighted prior, isotropic sigma [rad] (> 0). Throws InputError.
  static ceres::CostFunction* Create(const Eigen::Vector3d& mean, double sigma_rad) {
    return Base::Create(DiagonalNoise<2>::FromSigma(sigma_rad), mean);
  }
  /// The weighted prior with a 2x2 square-root information [1/rad] in the TangentBasis(mean).
  static ceres::CostFunction* Create(const Eigen::Vector3d& mean, const Eigen::Matrix2d& sqrt_information) {
    return Base::Create(SqrtInformation<2>{sqrt_information}, mean);
  }

  template <typename T>
  bool operator()(const T* L, T* error) const {
    using std::sqrt;
    const Eigen::Matrix<T, 3, 1> v(L[0], L[1], L[2]);
    const Eigen::Matrix<T, 3, 1> l = v / sqrt(v.squaredNorm());
    const T denom = T(1.0) + mean_.template cast<T>().dot(l);
    for (int k = 0; k < 2; ++k) error[k] = T(2.0) * basis_.col(k).template cast<T>().dot(l) / denom;
    return true;
  }

 private:
  using Base = AutoDiffResidual<UnitVectorPrior, 2, 3>;
  Eigen::Vector3d mean_;
  Eigen::Matrix<double, 3, 2> basis_;
};

}  // namespace spinaxis
