// \brief Residual plumbing: a CRTP base giving every functor Create(noise, args...), and the one noise-weighting wrapper.
//
// Every residual functor of problems/ computes an UNWEIGHTED error e = prediction - measurement in
// physical units ([V], [mG], [rad], dimensionless sine). The noise model is applied in exactly one
// place, the wrappers below (COLMAP's CovarianceWeightedCostFunctor pattern):
//   DiagonalNoise<N>   r_i = w_i * e_i           w_i = weight_i / sigma_i [1/unit]; w_i = 0 removes
//                                                the row (its value and Jacobian are exactly 0)
//   SqrtInformation<N> r   = S * e               S = upper-triangular (or any) square root of the
//                                                information, S^T S = Sigma^-1
// so that the cost 1/2 |r|^2 is the negative log-likelihood of Gaussian noise.
//
// A functor declares itself with
//   struct MyResidual : AutoDiffResidual<MyResidual, kNumResiduals, kBlock0, kBlock1, ...> {
//     template <typename T> bool operator()(const T* block0, const T* block1, ..., T* e) const;
//   };
// and is created with MyResidual::Create(noise, constructor args...), which returns a
// ceres::AutoDiffCostFunction owned by the caller (or by the ceres::Problem it is added to).
#pragma once

#include <cmath>
#include <sstream>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>

#include "models/errors.h"

namespace spinaxis {

/// Diagonal noise model: residual row i is multiplied by weights(i) = (IRLS / despiking weight) /
/// sigma_i [1/unit of the error]. A weight of 0 removes the row.
template <int N>
struct DiagonalNoise {
  Eigen::Matrix<double, N, 1> weights = Eigen::Matrix<double, N, 1>::Ones();

  /// Every row with the same sigma [unit of the error] (> 0, finite). Throws InputError otherwise.
  static DiagonalNoise FromSigma(double sigma) {
    if (!(sigma > 0.0 && std::isfinite(sigma)))
      throw InputError("noise model: sigma = " + std::to_string(sigma) + " must be finite and > 0");
    DiagonalNoise noise;
    noise.weights.setConstant(1.0 / sigma);
    return noise;
  }
  /// Throws InputError (naming `what`) unless every weight is finite and >= 0.
  void Check(const std::string& what) const {
    for (int i = 0; i < N; ++i) {
      if (!(weights(i) >= 0.0 && std::isfinite(weights(i)))) {
        std::ostringstream msg;
        msg << what << ": noise weight of row " << i << " is " << weights(i)
            << "; need a finite value >= 0 (weight / sigma)";
        throw InputError(msg.str());
      }
    }
  }
};

/// Dense noise model: residual = sqrt_information * error, with
/// sqrt_information^T sqrt_information = covariance^-1 [1/unit of the error].
template <int N>
struct SqrtInformation {
  Eigen::Matrix<double, N, N> sqrt_information = Eigen::Matrix<double, N, N>::Identity();

  /// Throws InputError (naming `what`) unless every entry is finite.
  void Check(const std::string& what) const {
    if (!sqrt_information.allFinite())
      throw InputError(what + ": the square-root information matrix has a non-finite entry");
  }
};

namespace residual_detail {

template <typename... Args>
auto LastArgument(Args... args) {
  return std::get<sizeof...(Args) - 1>(std::make_tuple(args...));
}

}  // namespace residual_detail

/// The weighting wrapper: calls the unweighted functor, then applies the noise model in place.
template <class Functor, class Noise>
class WeightedFunctor {
 public:
  static constexpr int kNumResiduals = Functor::kNumResiduals;

  template <typename... Args>
  explicit WeightedFunctor(const Noise& noise, Args&&... args)
      : noise_(noise), functor_(std::forward<Args>(args)...) {}

  template <typename... Args>
  bool operator()(Args... args) const {
    if (!functor_(args...)) return false;
    auto* residuals = residual_detail::LastArgument(args...);
    using T = std::remove_pointer_t<decltype(residuals)>;
    Eigen::Map<Eigen::Matrix<T, kNumResiduals, 1>> r(residuals);
    if constexpr (std::is_same_v<Noise, DiagonalNoise<kNumResiduals>>) {
      for (int i = 0; i < kNumResiduals; ++i) {
        // A zero weight gives an exact 0 (and 0 derivatives), even for a non-finite error.
        r(i) = noise_.weights(i) == 0.0 ? T(0.0) : r(i) * noise_.weights(i);
      }
    } else {
      const Eigen::Matrix<T, kNumResiduals, 1> e = r;
      r = noise_.sqrt_information.template cast<T>() * e;
    }
    return true;
  }

  const Functor& Inner() const { return functor_; }  ///< the unweighted functor

 private:
  Noise noise_;
  Functor functor_;
};

/// CRTP base: Derived has a templated operator()(const T* block..., T* error) producing the
/// unweighted error of size NumResiduals, and parameter blocks of sizes ParameterDims...
template <class Derived, int NumResiduals, int... ParameterDims>
struct AutoDiffResidual {
  static constexpr int kNumResiduals = NumResiduals;

  /// Weighted by a diagonal noise model (weight_i / sigma_i). Throws InputError on a bad weight
  /// and whatever Derived's constructor throws.
  template <typename... Args>
  static ceres::CostFunction* Create(const DiagonalNoise<NumResiduals>& noise, Args&&... args) {
    noise.Check(Derived::kName);
    using W = WeightedFunctor<Derived, DiagonalNoise<NumResiduals>>;
    return new ceres::AutoDiffCostFunction<W, NumResiduals, ParameterDims...>(
        new W(noise, std::forward<Args>(args)...));
  }

  /// Weighted by a square-root information matrix. Throws InputError on a non-finite matrix.
  template <typename... Args>
  static ceres::CostFunction* Create(const SqrtInformation<NumResiduals>& noise, Args&&... args) {
    noise.Check(Derived::kName);
    using W = WeightedFunctor<Derived, SqrtInformation<NumResiduals>>;
    return new ceres::AutoDiffCostFunction<W, NumResiduals, ParameterDims...>(
        new W(noise, std::forward<Args>(args)...));
  }

  /// The raw (unweighted) error in physical units, e.g. for residual statistics after a solve.
  template <typename... Args>
  static ceres::CostFunction* CreateUnweighted(Args&&... args) {
    return new ceres::AutoDiffCostFunction<Derived, NumResiduals, ParameterDims...>(
        new Derived(std::forward<Args>(args)...));
  }
};

}  // namespace spinaxis
