// \brief Magnetometer residual of the joint estimator: K consecutive samples of the three axes in one functor.
//
// For sample i (time t_i [s] on the magnetometer time base, true field f_NED_i [mG] at the rocket,
// NED components, precomputed by the caller from the environment with NedFromNeu):
//   R_i    = R_NED_B(t_i) = C_L Rot_x(phi_i) Rot_z(alpha) Rot_x(psi_i)         models/coning.h,
//            phi_i = w_p (t_i - t_ref) + phi0, psi_i = w_r (t_i - t_ref) + psi0  (Eq. 3.3-1 for the axis)
//   b_i    = R_i^T f_NED_i                                true field, body components [mG]
//   s_i    = A b_i                                        A rows = unit sensor axes a_x, a_y, a_z in
//                                                         body components (constant, from the config)
//   m_i    = (I + Bmat) s_i + c0 + c1 tau + c2 tau^2      Eq. (2.5-1) with perm = 0 (c0 IS the
//                                                         permanent field + constant bias), tau = t_i -
//                                                         bias_t_ref [s]; Bmat = induced[9] row-major
//            + amp_j sin(Phi(t_i) + phase_j)              motor line, Phi from models/magnetometer_model.h
//                                                         with f0 = motor[6] (rate/wobble: constants)
//   volts output:  e_i = VendorCurve_j(m_ij) - V_meas_ij  [V]   (report Figure 19 curve per axis)
//   field output:  e_i = m_ij - m_meas_ij                 [mG]  (calibrated input, no vendor curve)
// The residual is e weighted by DiagonalNoise (problems/residual_utils.h): r_ij = w_i e_ij / sigma_j
// with the caller's IRLS / despiking weight w_i (0 excludes a spike or a saturated sample) and the
// per-axis sigma_j [V or mG]; MagnetometerBatchResidual::Noise builds it from the samples.
//
// Parameter blocks (problems/joint_parameters.h): L_NED[3], motion[5], bias[9], induced[9],
// motor[7]. Batching: C_L, Rot_z(alpha), I + Bmat and the motor constants are formed once per
// K samples (they dominate a single sample's cost with 33-dimensional Jets). The estimator solves
// with MagnetometerBatchCost, the same weighted residual with the chain rule written out (8-slot
// Jets for the coning only), the autodiff functor its reference.
// A saturated axis (|m| beyond the vendor table) has zero slope: the caller should give it w = 0.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <sstream>
#include <string>

#include <Eigen/Core>

#include "models/coning.h"
#include "models/errors.h"
#include "models/magnetometer_model.h"
#include "models/vendor_curve.h"
#include "problems/joint_parameters.h"
#include "problems/residual_utils.h"

namespace spinaxis {

/// What the magnetometer residual compares: raw telemetered volts through the vendor curve, or
/// fields already converted to mG (calibrated input).
enum class MagnetometerOutput { kVolts, kFieldMg };

/// One sample of the three axes as the residual sees it.
struct MagnetometerResidualSample {
  double t_s = 0.0;  ///< sample time on the magnetometer time base [s] after launch
  /// Measured output: volts [V] (kVolts) or calibrated field [mG] (kFieldMg), axes x, y, z.
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();
  Eigen::Vector3d field_NED_mG = Eigen::Vector3d::Zero();  ///< true field at the rocket, NED [mG]
  double weight = 1.0;  ///< IRLS / despiking weight [dimensionless], >= 0; 0 excludes the sample
};

/// Constants of the magnetometer chain shared by every batch of a flight.
struct MagnetometerChainConstants {
  Eigen::Matrix3d axes_B = Eigen::Matrix3d::Identity();  ///< rows: unit sensor axes, body comps
  double segment_t_ref_s = 0.0;  ///< t_ref of the coning segment's phases [s]
  double bias_t_ref_s = 0.0;     ///< t_ref of the bias polynomial [s]
  double motor_t_ref_s = 0.0;    ///< t_ref of the motor phases [s]
  double motor_frequency_rate_hz_per_s = 0.0;  ///< fixed linear motor frequency drift [Hz/s]
  double motor_wobble_amplitude_hz = 0.0;      ///< fixed sinusoidal drift amplitude [Hz]
  double motor_wobble_period_s = 60.0;         ///< its period [s] (> 0)
  double motor_wobble_phase_rad = 0.0;         ///< its phase at motor_t_ref_s [rad]
  /// Vendor curves of the x, y, z axes (kVolts only; may be null for kFieldMg). Shared, constant.
  std::shared_ptr<const std::array<VendorCurve, 3>> curves;
  /// Per-axis noise sigma [V] (kVolts) or [mG] (kFieldMg), > 0.
  Eigen::Vector3d sigma = Eigen::Vector3d::Constant(0.002);
  /// kVolts on low-passed volts: per-axis amplitude [mG] (>= 0) of a fast line (the ~50 Hz motor)
  /// that the low-pass removed AFTER the vendor curve. Through the curve's curvature it leaves a
  /// field-dependent offset; the prediction is then the curve averaged over that line's phase,
  /// (1/N) sum_n V(m + A sin(theta_n)), theta_n = 2 pi (n + 1/2) / N, N = kDitherPoints. 0: none.
  Eigen::Vector3d dither_amplitude_mG = Eigen::Vector3d::Zero();
  static constexpr int kDitherPoints = 8;

  /// The constants of a magnetometer parameter set (axes from its mounting, t_refs and motor drift
  /// from its bias and motor), with the Figure 19 curve on all axes.
  static MagnetometerChainConstants FromParams(const MagnetometerParams& params,
                                               double segment_t_ref_s, const Eigen::Vector3d& sigma) {
    MagnetometerChainConstants c;
    c.axes_B = MagnetometerAxesB(params);
    c.segment_t_ref_s = segment_t_ref_s;
    c.bias_t_ref_s = params.bias.t_ref_s;
    c.motor_t_ref_s = params.motor.t_ref_s;
    c.motor_frequency_rate_hz_per_s = params.motor.frequency_rate_hz_per_s;
    c.motor_wobble_amplitude_hz = params.motor.wobble_amplitude_hz;
    c.motor_wobble_period_s = params.motor.wobble_period_s;
    c.motor_wobble_phase_rad = params.motor.wobble_phase_rad;
    auto curves = std::make_shared<std::array<VendorCurve, 3>>(
        std::array<VendorCurve, 3>{VendorCurve::Figure19(), VendorCurve::Figure19(), VendorCurve::Figure19()});
    c.curves = curves;
    c.sigma = sigma;
    return c;
  }

  /// Throws InputError naming the bad value (non-finite axes or times, sigma <= 0, wobble period
  /// <= 0, missing curves for kVolts).
  void Check(MagnetometerOutput output) const {
    if (!axes_B.allFinite()) throw InputError("magnetometer residual: non-finite sensor axes");
    if (!std::isfinite(segment_t_ref_s) || !std::isfinite(bias_t_ref_s) || !std::isfinite(motor_t_ref_s))
      throw InputError("magnetometer residual: non-finite reference time (segment, bias or motor t_ref)");
    for (int j = 0; j < 3; ++j) {
      if (!(sigma(j) > 0.0 && std::isfinite(sigma(j)))) {
        std::ostringstream msg;
        msg << "magnetometer residual: sigma of axis " << "xyz"[j] << " = " << sigma(j)
            << "; need a finite value > 0 ([V] for volts, [mG] for calibrated fields)";
        throw InputError(msg.str());
      }
    }
    if (!(motor_wobble_period_s > 0.0 && std::isfinite(motor_wobble_period_s)) ||
        !std::isfinite(motor_frequency_rate_hz_per_s) || !std::isfinite(motor_wobble_amplitude_hz) ||
        !std::isfinite(motor_wobble_phase_rad))
      throw InputError("magnetometer residual: bad fixed motor drift (need finite values, period > 0 s)");
    if (output == MagnetometerOutput::kVolts && !curves)
      throw InputError("magnetometer residual: volts output needs the vendor curves of the three axes");
    if (!dither_amplitude_mG.allFinite() || dither_amplitude_mG.minCoeff() < 0.0)
      throw InputError("magnetometer residual: the low-passed line amplitudes must be finite and >= 0 mG");
  }
};

/// The calibration chain of the file comment from the body field on: A' = (I + Bmat) A, the bias
/// polynomial and the motor line, formed once from the blocks (bias[9], induced[9], motor[7]);
/// Error() gives one sample's three unweighted errors [V] or [mG]. Shared by every magnetometer
/// residual (problems/dynamic_residuals.h too).
template <typename T>
class MagnetometerChain {
 public:
  using Vec3 = Eigen::Matrix<T, 3, 1>;
  using Mat3 = Eigen::Matrix<T, 3, 3>;
  MagnetometerChain(const MagnetometerChainConstants& constants, const T* bias, const T* induced,
                    const T* motor)
      : constants_(constants) {
    Mat3 gain = Mat3::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) gain(r, c) += induced[3 * r + c];
    gain_axes_ = gain * constants.axes_B.template cast<T>();
    drift_.c0_mG = Vec3(bias[0], bias[1], bias[2]);
    drift_.c1_mG_per_s = Vec3(bias[3], bias[4], bias[5]);
    drift_.c2_mG_per_s2 = Vec3(bias[6], bias[7], bias[8]);
    drift_.t_ref_s = constants.bias_t_ref_s;
    line_.amplitude_mG = Vec3(motor[0], motor[1], motor[2]);
    line_.phase_rad = Vec3(motor[3], motor[4], motor[5]);
    line_.frequency_hz = motor[6];
    line_.frequency_rate_hz_per_s = T(constants.motor_frequency_rate_hz_per_s);
    line_.wobble_amplitude_hz = T(constants.motor_wobble_amplitude_hz);
    line_.wobble_period_s = constants.motor_wobble_period_s;
    line_.wobble_phase_rad = T(constants.motor_wobble_phase_rad);
    line_.t_ref_s = constants.motor_t_ref_s;
  }

  /// (I + Bmat) A: body field [mG] -> sensor field before the offsets [mG].
  const Mat3& gain_axes() const { return gain_axes_; }
  /// The motor line formed from the motor block and the constants.
  const MotorInterferenceT<T>& motor_line() const { return line_; }
  /// The field-independent part at t [s]: bias polynomial + motor line [mG].
  Vec3 OffsetMg(const T& t_s) const { return BiasDriftMg(drift_, t_s) + MotorInterferenceMg(line_, t_s); }

  /// The bias polynomial at t [s] [mG].
  Vec3 BiasMg(const T& t_s) const { return BiasDriftMg(drift_, t_s); }

  /// Predicted minus measured output of sample s for the body field field_B_mG [mG]: 3 values.
  template <MagnetometerOutput kOutput>
  void Error(const MagnetometerResidualSample& s, const Vec3& field_B_mG, T* error) const {
    ErrorWithLine<kOutput>(s, field_B_mG, MotorInterferenceMg(line_, T(s.t_s)), error);
  }
  /// The same with the motor line's value at s.t_s given (line_mG [mG]: a motor block held
  /// constant, evaluated once per sample).
  template <MagnetometerOutput kOutput>
  void ErrorWithLine(const MagnetometerResidualSample& s, const Vec3& field_B_mG, const Vec3& line_mG, T* error) const {
    const T t_s(s.t_s);
    const Vec3 m_mG = gain_axes_ * field_B_mG + BiasDriftMg(drift_, t_s) + line_mG;
    for (int j = 0; j < 3; ++j) {
      if constexpr (kOutput == MagnetometerOutput::kVolts) {
        const VendorCurve& curve = (*constants_.curves)[static_cast<std::size_t>(j)];
        const double a = constants_.dither_amplitude_mG(j);
        if (a > 0.0) {
          constexpr int kN = MagnetometerChainConstants::kDitherPoints;
          T sum(0.0);
          for (int n = 0; n < kN; ++n)
            sum += curve.VoltsFromField(m_mG(j) + a * std::sin(2.0 * kPi * (n + 0.5) / kN));
          error[j] = sum / double(kN) - T(s.measured(j));
        } else {
          error[j] = curve.VoltsFromField(m_mG(j)) - T(s.measured(j));
        }
      } else {
        error[j] = m_mG(j) - T(s.measured(j));
      }
    }
  }

 private:
  const MagnetometerChainConstants& constants_;
  Mat3 gain_axes_;
  BiasDriftT<T> drift_;
  MotorInterferenceT<T> line_;
};

/// Residual of K consecutive magnetometer samples (3K rows: x, y, z of sample 0, then sample 1 ...).
template <int K, MagnetometerOutput kOutput = MagnetometerOutput::kVolts>
class MagnetometerBatchResidual
    : public AutoDiffResidual<MagnetometerBatchResidual<K, kOutput>, 3 * K, kConingLSize,
                              kConingMotionSize, kBiasSize, kInducedSize, kMotorSize> {
 public:
  static_assert(K >= 1, "a batch holds at least one sample");
  static constexpr const char* kName = "magnetometer residual";
  using Samples = std::array<MagnetometerResidualSample, K>;

  /// Throws InputError on bad constants, a non-finite time, a negative or non-finite weight, or a
  /// non-finite field or measurement of a sample with weight > 0 (a weight-0 sample's values are
  /// ignored and may be NaN).
  MagnetometerBatchResidual(const Samples& samples, const MagnetometerChainConstants& constants)
      : samples_(samples), constants_(constants) {
    constants_.Check(kOutput);
    for (int i = 0; i < K; ++i) {
      MagnetometerResidualSample& s = samples_[static_cast<std::size_t>(i)];
      // (The message only when thrown: a stream per sample had been ~3% of a whole-flight run.)
      const auto where = [&] {
        std::ostringstream w;
        w << "magnetometer residual: sample " << i << " at t = " << s.t_s << " s: ";
        return w.str();
      };
      if (!std::isfinite(s.t_s)) throw InputError(where() + "non-finite time");
      if (!(s.weight >= 0.0 && std::isfinite(s.weight)))
        throw InputError(where() + "weight must be finite and >= 0");
      if (s.weight == 0.0) {
        if (!s.measured.allFinite()) s.measured.setZero();
        if (!s.field_NED_mG.allFinite()) s.field_NED_mG.setZero();
      } else if (!s.measured.allFinite() || !s.field_NED_mG.allFinite()) {
        throw InputError(where() + "non-finite measurement or field (give it weight 0 to exclude it)");
      }
    }
  }

  /// The diagonal noise model w_i / sigma_j of these samples (see the file comment).
  static DiagonalNoise<3 * K> Noise(const Samples& samples, const MagnetometerChainConstants& constants) {
    DiagonalNoise<3 * K> noise;
    for (int i = 0; i < K; ++i)
      for (int j = 0; j < 3; ++j)
        noise.weights(3 * i + j) = samples[static_cast<std::size_t>(i)].weight / constants.sigma(j);
    return noise;
  }

  /// The weighted cost function of these samples (Create(Noise(samples, constants), ...)).
  static ceres::CostFunction* CreateWeighted(const Samples& samples,
                                             const MagnetometerChainConstants& constants) {
    return MagnetometerBatchResidual::Create(Noise(samples, constants), samples, constants);
  }

  /// Rot_x(angle)^T v [body], without forming the matrix.
  template <typename T>
  static Eigen::Matrix<T, 3, 1> RotXTransposeTimes(const T& angle_rad, const Eigen::Matrix<T, 3, 1>& v) {
    using std::cos;
    using std::sin;
    const T c = cos(angle_rad), s = sin(angle_rad);
    return Eigen::Matrix<T, 3, 1>(v(0), c * v(1) + s * v(2), c * v(2) - s * v(1));
  }

  const Samples& samples() const { return samples_; }

  /// Unweighted error [V] or [mG], 3K rows.
  template <typename T>
  bool operator()(const T* L_NED, const T* motion, const T* bias, const T* induced, const T* motor,
                  T* error) const {
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    using Mat3 = Eigen::Matrix<T, 3, 3>;
    const ConingParams<T> coning = ConingFromBlocks(L_NED, motion, constants_.segment_t_ref_s);
    // Once per batch: C_L^T, Rot_z(alpha)^T, the calibration chain.
    const Mat3 C_L_T = ConingReferenceFrame(coning.L_NED).transpose();
    const Mat3 RotZ_T = coning_internal::RotZ(coning.half_cone_rad).transpose();
    const MagnetometerChain<T> chain(constants_, bias, induced, motor);
    for (int i = 0; i < K; ++i) {
      const MagnetometerResidualSample& s = samples_[static_cast<std::size_t>(i)];
      const T dt = coning_internal::TimeSinceRef(coning, s.t_s);
      const T phi = coning.precession_rate_rad_s * dt + coning.precession_phase_rad;
      const T psi = coning.relative_spin_rate_rad_s * dt + coning.spin_phase_rad;
      // b = R^T f = Rot_x(psi)^T Rot_z(alpha)^T Rot_x(phi)^T C_L^T f (the x rotations written out:
      // Rot_x(a)^T v = (v0, c v1 + s v2, -s v1 + c v2); the test checks this against the model)
      const Vec3 c_mG = C_L_T * s.field_NED_mG.template cast<T>();
      const Vec3 z_mG = RotZ_T * RotXTransposeTimes<T>(phi, c_mG);
      const Vec3 field_B_mG = RotXTransposeTimes<T>(psi, z_mG);
      chain.template Error<kOutput>(s, field_B_mG, error + 3 * i);
    }
    return true;
  }

 private:
  Samples samples_;
  MagnetometerChainConstants constants_;
};

/// MagnetometerBatchResidual weighted by its Noise() (w_i / sigma_j), with the chain rule written
/// out: the body field of each sample in 8-slot Jets of the coning blocks (L, motion), the
/// calibration chain after it in doubles (linear in bias and induced; the motor line's
/// derivatives and the vendor curve's slope exact). The residuals and Jacobians are the weighted
/// functor's to rounding (tests/problems/magnetometer_residual_test.cc); autodiff
/// through the functor's 33-slot Jets was ~90% of the torque-free anchor's solves.
template <int K, MagnetometerOutput kOutput = MagnetometerOutput::kVolts>
class MagnetometerBatchCost final
    : public ceres::SizedCostFunction<3 * K, kConingLSize, kConingMotionSize, kBiasSize, kInducedSize, kMotorSize> {
 public:
  using Model = MagnetometerBatchResidual<K, kOutput>;

  /// Throws InputError as MagnetometerBatchResidual.
  MagnetometerBatchCost(const typename Model::Samples& samples, const MagnetometerChainConstants& constants)
      : model_(samples, constants), noise_(Model::Noise(samples, constants)), constants_(constants) {
    noise_.Check(Model::kName);
  }

  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    constexpr int kRows = 3 * K;
    if (jacobians == nullptr) {
      if (!model_(p[0], p[1], p[2], p[3], p[4], residuals)) return false;
      for (int r = 0; r < kRows; ++r) residuals[r] = noise_.weights(r) == 0.0 ? 0.0 : residuals[r] * noise_.weights(r);
      return true;
    }
    constexpr int kSlots = kConingLSize + kConingMotionSize;
    using J = ceres::Jet<double, kSlots>;
    using Vec3J = Eigen::Matrix<J, 3, 1>;
    using Mat3J = Eigen::Matrix<J, 3, 3>;
    J L[kConingLSize], motion[kConingMotionSize];
    for (int k = 0; k < kConingLSize; ++k) L[k] = J(p[0][k], k);
    for (int k = 0; k < kConingMotionSize; ++k) motion[k] = J(p[1][k], kConingLSize + k);
    const ConingParams<J> coning = ConingFromBlocks(L, motion, constants_.segment_t_ref_s);
    const Mat3J C_L_T = ConingReferenceFrame(coning.L_NED).transpose();
    const Mat3J RotZ_T = coning_internal::RotZ(coning.half_cone_rad).transpose();
    const MagnetometerChain<double> chain(constants_, p[2], p[3], p[4]);
    const Eigen::Matrix3d& G = chain.gain_axes();
    const MotorInterferenceT<double>& line = chain.motor_line();
    constexpr int kSizes[5] = {kConingLSize, kConingMotionSize, kBiasSize, kInducedSize, kMotorSize};
    for (int b = 0; b < 5; ++b)
      if (jacobians[b]) std::fill(jacobians[b], jacobians[b] + kRows * kSizes[b], 0.0);
    for (int i = 0; i < K; ++i) {
      const MagnetometerResidualSample& s = model_.samples()[static_cast<std::size_t>(i)];
      double* r = residuals + 3 * i;
      if (noise_.weights(3 * i) == 0.0 && noise_.weights(3 * i + 1) == 0.0 && noise_.weights(3 * i + 2) == 0.0) {
        r[0] = r[1] = r[2] = 0.0;
        continue;
      }
      // The functor's body field (MagnetometerBatchResidual::operator()), in Jets.
      const J dt = coning_internal::TimeSinceRef(coning, s.t_s);
      const J phi = coning.precession_rate_rad_s * dt + coning.precession_phase_rad;
      const J psi = coning.relative_spin_rate_rad_s * dt + coning.spin_phase_rad;
      const Vec3J c_mG = C_L_T * s.field_NED_mG.template cast<J>();
      const Vec3J field_B = Model::template RotXTransposeTimes<J>(psi, RotZ_T * Model::template RotXTransposeTimes<J>(phi, c_mG));
      Eigen::Vector3d b;
      Eigen::Matrix<double, 3, kSlots> db;
      for (int a = 0; a < 3; ++a) {
        b(a) = field_B(a).a;
        db.row(a) = field_B(a).v.transpose();
      }
      const Eigen::Vector3d Ab = constants_.axes_B * b;
      const Eigen::Vector3d m = G * b + chain.OffsetMg(s.t_s);
      const double tau = s.t_s - constants_.bias_t_ref_s;
      const double motor_phase = MotorPhaseRad(line, s.t_s);
      const double dphase_dfreq = 2.0 * kPi * (s.t_s - line.t_ref_s);
      for (int j = 0; j < 3; ++j) {
        const int row = 3 * i + j;
        const double w = noise_.weights(row);
        if (w == 0.0) {
          r[j] = 0.0;
          continue;
        }
        double value = m(j), slope = 1.0;
        if constexpr (kOutput == MagnetometerOutput::kVolts) {
          const VendorCurve& curve = (*constants_.curves)[static_cast<std::size_t>(j)];
          const double a = constants_.dither_amplitude_mG(j);
          if (a > 0.0) {
            constexpr int kN = MagnetometerChainConstants::kDitherPoints;
            value = slope = 0.0;
            for (int n = 0; n < kN; ++n) {
              const double x = m(j) + a * std::sin(2.0 * kPi * (n + 0.5) / kN);
              double dv = 0.0;
              value += curve.VoltsAndSlope(x, &dv);
              slope += dv;
            }
            value /= kN;
            slope /= kN;
          } else {
            value = curve.VoltsAndSlope(m(j), &slope);
          }
        }
        r[j] = w * (value - s.measured(j));
        const double ks = w * slope;
        if (ks == 0.0) continue;
        const Eigen::Matrix<double, 1, kSlots> dm = G.row(j) * db;
        if (jacobians[0]) for (int c = 0; c < kConingLSize; ++c) jacobians[0][row * kConingLSize + c] = ks * dm(c);
        if (jacobians[1])
          for (int c = 0; c < kConingMotionSize; ++c)
            jacobians[1][row * kConingMotionSize + c] = ks * dm(kConingLSize + c);
        if (jacobians[2]) {
          jacobians[2][row * kBiasSize + j] = ks;
          jacobians[2][row * kBiasSize + 3 + j] = ks * tau;
          jacobians[2][row * kBiasSize + 6 + j] = ks * tau * tau;
        }
        if (jacobians[3]) for (int c = 0; c < 3; ++c) jacobians[3][row * kInducedSize + 3 * j + c] = ks * Ab(c);
        if (jacobians[4]) {  // amplitude_j sin(Phi(t) + phase_j), Phi linear in the frequency
          const double arg = motor_phase + line.phase_rad(j);
          const double c = line.amplitude_mG(j) * std::cos(arg);
          jacobians[4][row * kMotorSize + j] = ks * std::sin(arg);
          jacobians[4][row * kMotorSize + 3 + j] = ks * c;
          jacobians[4][row * kMotorSize + 6] = ks * c * dphase_dfreq;
        }
      }
    }
    return true;
  }

 private:
  Model model_;
  DiagonalNoise<3 * K> noise_;
  MagnetometerChainConstants constants_;
};

/// Raw telemetered volts through the vendor curves.
template <int K>
using MagnetometerVoltsResidual = MagnetometerBatchResidual<K, MagnetometerOutput::kVolts>;
/// Calibrated field input [mG] (no vendor curve).
template <int K>
using MagnetometerFieldResidual = MagnetometerBatchResidual<K, MagnetometerOutput::kFieldMg>;

}  // namespace spinaxis
