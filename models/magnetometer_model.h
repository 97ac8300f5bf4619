// \brief Magnetometer chain: axis mounting, Eq. (2.5-1), bias drift, motor line, vendor curve, telemetry.
//
// Deterministic part (templated on T = double or ceres::Jet, so that the estimator's residuals can
// use it with unknown calibration parameters), for the true field field_B [mG] in body components
// at time t [s]:
//   f_sensor_i = a_i . field_B                   a_i = InstrumentAxisB(lambda_i, mu_i), i = x, y, z
//                                                (unit vectors, not necessarily orthogonal)
//   m = (I + Bmat) f_sensor + perm               Eq. (2.5-1); Bmat = [b1 b2 b3; b4 b5 b6; b7 b8 b9]
//                                                (row i = axis i) [dimensionless], perm [mG]
//     + B(t)                                     slow bias drift, section 2.5.2's quadratic B(t):
//                                                c0 + c1 (t - t_ref) + c2 (t - t_ref)^2 per axis
//     + a_motor_i sin(Phi(t) + phase_i)          the motor line (below)
//   E_i = VendorCurve_i(m_i)                     [V]; clips (and flags) beyond +-600 mG
//
// The motor line (section 2.4). The Siemens brushless motor (Figure 1: lambda 30 deg, mu 90 deg)
// is fixed in the body and its rotor spins at f_motor ~ 3000 RPM = 50 Hz relative to the body. The
// magnetometers are fixed in the same body, so the rotor's field at each of them is a field of fixed
// geometry turning at f_motor: each axis sees a sinusoid at f_motor, amplitude a_motor_i [mG, peak]
// and phase phase_i, and the vehicle's spin and coning do NOT modulate it (they move motor and
// sensors together). Modelled: the fundamental only, with a frequency that may drift,
//   f_motor(t) = f0 + r tau + A_w sin(2 pi tau / P_w + phi_w),   tau = t - t_ref,
//   Phi(t) = 2 pi int_0^tau f_motor = 2 pi [f0 tau + r tau^2 / 2
//            + A_w P_w / (2 pi) (cos(phi_w) - cos(2 pi tau / P_w + phi_w))],
// so the phase is continuous however the frequency drifts. Not modelled: harmonics of the rotor's
// four magnets; the motor's static (DC) field, which is part of perm; its "second effect" (its
// field turning the magnetometer triad non-orthogonal), which the mounting and Bmat absorb.
// The report's amplitudes (section 2.4): 26.88, 35.28, 72 mG on x, y, z; the report gives no phases.
//
// Redundancy: bias c0 and perm add up; an estimator must fix one (or put a prior on it).
//
// Stochastic part (double only, a seeded std::mt19937_64 passed in), applied per sample:
//   t_actual = t_nominal + sigma_jitter * z0            sample-time jitter [s]: the field and the
//                                                       model are evaluated at t_actual, the telemetry
//                                                       labels the sample t_nominal
//   V_i = E_i(t_actual) + sigma_V * z_i                 white noise in VOLTS (electronics and telemetry,
//                                                       after the vendor curve) [V]
//   code_i = floor((V_i - V_min) / q), clipped to [0, 2^bits - 1],  q = (V_max - V_min) / 2^bits,
//   telemetered V_i = V_min + (code_i + 1/2) q          (mid-rise: error in [-q/2, q/2])
// Exactly four standard normals (z0, z_x, z_y, z_z) are drawn per sample, whatever the sigmas, so
// changing one sigma does not reshuffle the others' noise (common random numbers across sweeps).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

#include "models/errors.h"
#include "models/frames.h"
#include "models/vendor_curve.h"

namespace spinaxis {

/// Slow bias drift per axis [mG]: B_i(t) = c0_i + c1_i (t - t_ref) + c2_i (t - t_ref)^2.
template <typename T>
struct BiasDriftT {
  Eigen::Matrix<T, 3, 1> c0_mG = Eigen::Matrix<T, 3, 1>::Zero();         ///< [mG]
  Eigen::Matrix<T, 3, 1> c1_mG_per_s = Eigen::Matrix<T, 3, 1>::Zero();   ///< [mG/s]
  Eigen::Matrix<T, 3, 1> c2_mG_per_s2 = Eigen::Matrix<T, 3, 1>::Zero();  ///< [mG/s^2]
  double t_ref_s = 0.0;  ///< reference time [s] after launch (not an estimated parameter)
};

/// Interference of the spinning motor: one sinusoid per axis at the (drifting) motor frequency.
template <typename T>
struct MotorInterferenceT {
  Eigen::Matrix<T, 3, 1> amplitude_mG = Eigen::Matrix<T, 3, 1>::Zero();  ///< peak per axis [mG]
  Eigen::Matrix<T, 3, 1> phase_rad = Eigen::Matrix<T, 3, 1>::Zero();     ///< per axis at t_ref [rad]
  T frequency_hz = T(50.0);               ///< f0: motor frequency at t_ref [Hz] (3000 RPM)
  T frequency_rate_hz_per_s = T(0.0);     ///< r: linear drift of the frequency [Hz/s]
  T wobble_amplitude_hz = T(0.0);         ///< A_w: slow sinusoidal drift amplitude [Hz], < f0
  double wobble_period_s = 60.0;          ///< P_w: period of the sinusoidal drift [s]
  T wobble_phase_rad = T(0.0);            ///< phi_w: phase of the sinusoidal drift at t_ref [rad]
  double t_ref_s = 0.0;                   ///< reference time [s] after launch
};

/// Deterministic magnetometer parameters (see the file comment for the model).
/// Default: A09.209-1's mounting (report Figure 1: x at lambda 0; y at lambda 90 deg, mu 225 deg;
/// z at lambda 90 deg, mu 315 deg; a right-handed orthogonal triad) and an ideal instrument (no
/// induced or permanent field, no drift, no motor line).
template <typename T>
struct MagnetometerParamsT {
  std::array<T, 3> lambda_rad = {T(0.0), T(kPi / 2), T(kPi / 2)};  ///< angle from the rocket axis [rad]
  std::array<T, 3> mu_rad = {T(0.0), T(225.0 * kDegToRad), T(315.0 * kDegToRad)};  ///< azimuth [rad]
  /// Induced-field matrix of Eq. (2.5-1), [b1 b2 b3; b4 b5 b6; b7 b8 b9] [dimensionless].
  Eigen::Matrix<T, 3, 3> induced = Eigen::Matrix<T, 3, 3>::Zero();
  Eigen::Matrix<T, 3, 1> permanent_mG = Eigen::Matrix<T, 3, 1>::Zero();  ///< X/Y/Z_perm [mG]
  BiasDriftT<T> bias;                                                     ///< B(t) [mG]
  MotorInterferenceT<T> motor;                                            ///< motor line [mG]

  /// Figure 1 mounting plus the report's motor amplitudes (26.88, 35.28, 72 mG peak, 50 Hz, zero
  /// phases: the report gives none); no induced or permanent field.
  static MagnetometerParamsT A09209_1() {
    MagnetometerParamsT p;
    p.motor.amplitude_mG = Eigen::Matrix<T, 3, 1>(T(26.88), T(35.28), T(72.0));
    return p;
  }

  /// Throws InputError naming the first out-of-range value: lambda outside [0, pi], axes nearly
  /// coplanar, |b_ij| > 1 or I + Bmat nearly singular, |perm| > 1e4 mG, a non-finite coefficient,
  /// a negative motor amplitude, f0 <= 0, A_w < 0 or A_w >= f0, P_w <= 0.
  void Check() const;

  /// The same parameters with scalar type U (e.g. double -> ceres::Jet).
  template <typename U>
  MagnetometerParamsT<U> Cast() const;
};
using MagnetometerParams = MagnetometerParamsT<double>;
using BiasDrift = BiasDriftT<double>;
using MotorInterference = MotorInterferenceT<double>;

// ---- The deterministic chain, step by step (all templated on T). ----

/// Unit sensor axes in body components, one per row (row i = axis i).
template <typename T>
Eigen::Matrix<T, 3, 3> MagnetometerAxesB(const MagnetometerParamsT<T>& params) {
  Eigen::Matrix<T, 3, 3> axes_B;
  for (int i = 0; i < 3; ++i) axes_B.row(i) = InstrumentAxisB(params.lambda_rad[i], params.mu_rad[i]).transpose();
  return axes_B;
}

/// Eq. (2.5-1): m = (I + Bmat) f_sensor + perm [mG], for the true components f_sensor [mG].
template <typename T>
Eigen::Matrix<T, 3, 1> InducedAndPermanentMg(const Eigen::Matrix<T, 3, 3>& induced,
                                             const Eigen::Matrix<T, 3, 1>& permanent_mG,
                                             const Eigen::Matrix<T, 3, 1>& f_sensor_mG) {
  return f_sensor_mG + induced * f_sensor_mG + permanent_mG;
}

/// Bias drift B(t) [mG] at t [s].
template <typename T>
Eigen::Matrix<T, 3, 1> BiasDriftMg(const BiasDriftT<T>& bias, const T& t_s) {
  const T tau = t_s - T(bias.t_ref_s);
  return bias.c0_mG + bias.c1_mG_per_s * tau + bias.c2_mG_per_s2 * (tau * tau);
}

/// Instantaneous motor frequency f_motor(t) [Hz].
template <typename T>
T MotorFrequencyHz(const MotorInterferenceT<T>& motor, const T& t_s) {
  using std::sin;
  const T tau = t_s - T(motor.t_ref_s);
  return motor.frequency_hz + motor.frequency_rate_hz_per_s * tau +
         motor.wobble_amplitude_hz * sin(T(2.0 * kPi / motor.wobble_period_s) * tau + motor.wobble_phase_rad);
}

/// Motor phase Phi(t) = 2 pi int_{t_ref}^{t} f_motor [rad] (0 at t_ref; add phase_i per axis).
template <typename T>
T MotorPhaseRad(const MotorInterferenceT<T>& motor, const T& t_s) {
  using std::cos;
  const T tau = t_s - T(motor.t_ref_s);
  const double w = 2.0 * kPi / motor.wobble_period_s;  // [rad/s]
  const T wobble_cycles = motor.wobble_amplitude_hz / T(w) *
                          (cos(motor.wobble_phase_rad) - cos(T(w) * tau + motor.wobble_phase_rad));
  return T(2.0 * kPi) * (motor.frequency_hz * tau + T(0.5) * motor.frequency_rate_hz_per_s * tau * tau +
                         wobble_cycles);
}

/// Motor interference per axis [mG]: amplitude_i sin(Phi(t) + phase_i).
template <typename T>
Eigen::Matrix<T, 3, 1> MotorInterferenceMg(const MotorInterferenceT<T>& motor, const T& t_s) {
  using std::sin;
  const T phase = MotorPhaseRad(motor, t_s);
  Eigen::Matrix<T, 3, 1> out;
  for (int i = 0; i < 3; ++i) out(i) = motor.amplitude_mG(i) * sin(phase + motor.phase_rad(i));
  return out;
}

/// The whole deterministic field chain up to (not including) the vendor curve: what each axis
/// would read in mG, for the true field field_B_mG [mG, body components] at t [s].
template <typename T>
Eigen::Matrix<T, 3, 1> MagnetometerFieldMg(const MagnetometerParamsT<T>& params,
                                           const Eigen::Matrix<T, 3, 1>& field_B_mG, const T& t_s) {
  const Eigen::Matrix<T, 3, 1> f_sensor_mG = MagnetometerAxesB(params) * field_B_mG;
  return InducedAndPermanentMg(params.induced, params.permanent_mG, f_sensor_mG) +
         BiasDriftMg(params.bias, t_s) + MotorInterferenceMg(params.motor, t_s);
}

/// MagnetometerFieldMg through each axis's vendor curve: the noise-free output [V]. `saturated`
/// (optional) receives which axes the curve clipped.
template <typename T>
Eigen::Matrix<T, 3, 1> MagnetometerVolts(const MagnetometerParamsT<T>& params,
                                         const std::array<VendorCurve, 3>& curves,
                                         const Eigen::Matrix<T, 3, 1>& field_B_mG, const T& t_s,
                                         std::array<bool, 3>* saturated = nullptr) {
  const Eigen::Matrix<T, 3, 1> m_mG = MagnetometerFieldMg(params, field_B_mG, t_s);
  Eigen::Matrix<T, 3, 1> volts_V;
  for (int i = 0; i < 3; ++i) {
    bool clipped = false;
    volts_V(i) = curves[static_cast<std::size_t>(i)].VoltsFromField(m_mG(i), &clipped);
    if (saturated) (*saturated)[static_cast<std::size_t>(i)] = clipped;
  }
  return volts_V;
}

// ---- Telemetry and the stochastic part (double). ----

/// An N-bit telemetry word spanning [min_V, max_V].
struct TelemetryWord {
  int bits = 10;        ///< word length; 0 = no quantisation (only clipping to the range)
  double min_V = 0.0;   ///< voltage of the bottom of code 0 [V]
  double max_V = 5.0;   ///< voltage of the top of the last code [V]
  /// Throws InputError unless 0 <= bits <= 24 and min_V < max_V (finite).
  void Check() const;
  /// Quantisation step q = (max_V - min_V) / 2^bits [V] (0 when bits == 0).
  double StepV() const;
};

/// One quantised value.
struct QuantisedVolts {
  int code = -1;         ///< telemetry code in [0, 2^bits - 1]; -1 when bits == 0
  double volts_V = 0.0;  ///< reconstructed voltage [V]: min_V + (code + 1/2) q
  bool clipped = false;  ///< the input was outside [min_V, max_V] (or NaN)
};

/// Quantise a voltage [V] to the word (mid-rise, see the file comment). NaN -> code 0, clipped.
QuantisedVolts Quantise(double volts_V, const TelemetryWord& word);

/// Noise, telemetry and sampling of the magnetometer channels.
struct MagnetometerNoise {
  double white_noise_sigma_V = 0.002;  ///< white noise added after the vendor curve [V] (0.5 mG)
  TelemetryWord word;                  ///< telemetry word (default 10 bits over 0-5 V: q = 4.9 mV)
  double jitter_sigma_s = 0.0;         ///< Gaussian sample-time jitter [s]
  double sample_rate_hz = 333.0;       ///< nominal samples per second per axis [Hz]
  /// Throws InputError unless sigma_V >= 0, 0 <= jitter_sigma_s < 0.25 / sample_rate_hz,
  /// sample_rate_hz > 0 (all finite) and the word is valid.
  void Check() const;
};

/// One telemetered sample of the three axes.
struct MagnetometerSample {
  double t_nominal_s = 0.0;  ///< telemetry time stamp [s]
  double t_actual_s = 0.0;   ///< when the sample was really taken [s] (nominal + jitter)
  Eigen::Vector3d field_mG = Eigen::Vector3d::Zero();  ///< model field at t_actual, before the curve [mG]
  Eigen::Vector3d clean_V = Eigen::Vector3d::Zero();   ///< vendor-curve output at t_actual [V]
  Eigen::Vector3d volts_V = Eigen::Vector3d::Zero();   ///< telemetered (noisy, quantised) [V]
  std::array<int, 3> code = {-1, -1, -1};              ///< telemetry codes (-1: no quantisation)
  std::array<bool, 3> sensor_saturated = {false, false, false};   ///< the vendor curve clipped
  std::array<bool, 3> telemetry_clipped = {false, false, false};  ///< outside the word's range
};

/// True field in body components [mG] as a function of time [s] after launch.
using FieldBodyFunction = std::function<Eigen::Vector3d(double t_s)>;

/// The magnetometer chain with fixed (double) parameters: the simulator's model.
class MagnetometerModel {
 public:
  /// All three axes use VendorCurve::Figure19(). Throws InputError from params.Check() or
  /// noise.Check().
  explicit MagnetometerModel(MagnetometerParams params = MagnetometerParams(),
                             MagnetometerNoise noise = MagnetometerNoise());
  /// With one vendor curve per axis (x, y, z). Throws InputError as above.
  MagnetometerModel(MagnetometerParams params, MagnetometerNoise noise,
                    std::array<VendorCurve, 3> curves);

  const MagnetometerParams& Params() const { return params_; }
  const MagnetometerNoise& Noise() const { return noise_; }
  const std::array<VendorCurve, 3>& Curves() const { return curves_; }

  /// Deterministic field per axis before the curve [mG] (T = double or ceres::Jet).
  template <typename T>
  Eigen::Matrix<T, 3, 1> FieldMg(const Eigen::Matrix<T, 3, 1>& field_B_mG, const T& t_s) const {
    return MagnetometerFieldMg(params_.template Cast<T>(), field_B_mG, t_s);
  }
  /// Deterministic output [V]; `saturated` (optional) receives which axes the curve clipped.
  template <typename T>
  Eigen::Matrix<T, 3, 1> Volts(const Eigen::Matrix<T, 3, 1>& field_B_mG, const T& t_s,
                               std::array<bool, 3>* saturated = nullptr) const {
    return MagnetometerVolts(params_.template Cast<T>(), curves_, field_B_mG, t_s, saturated);
  }

  /// One noisy, quantised sample stamped t_nominal_s [s]; the field function is called once, at the
  /// jittered time. Draws exactly 4 standard normals from rng.
  MagnetometerSample Sample(const FieldBodyFunction& field_B_mG_at, double t_nominal_s,
                            std::mt19937_64& rng) const;

  /// `count` samples at t_start_s + k / sample_rate_hz, k = 0 .. count - 1.
  std::vector<MagnetometerSample> SampleSeries(const FieldBodyFunction& field_B_mG_at,
                                               double t_start_s, std::size_t count,
                                               std::mt19937_64& rng) const;

 private:
  MagnetometerParams params_;
  MagnetometerNoise noise_;
  std::array<VendorCurve, 3> curves_;
};

// ---- Template implementation. ----

template <typename T>
void MagnetometerParamsT<T>::Check() const {
  using vendor_curve_detail::ScalarPart;
  auto fail = [](const std::string& what, double value, const std::string& need) {
    std::ostringstream msg;
    msg << "magnetometer parameters: " << what << " = " << value << "; " << need;
    throw InputError(msg.str());
  };
  const char* axis_name[3] = {"x", "y", "z"};
  Eigen::Matrix3d axes_B;
  for (int i = 0; i < 3; ++i) {
    const double lambda = ScalarPart(lambda_rad[static_cast<std::size_t>(i)]);
    const double mu = ScalarPart(mu_rad[static_cast<std::size_t>(i)]);
    if (!(lambda >= 0.0 && lambda <= kPi)) {
      fail(std::string(axis_name[i]) + " axis lambda [rad]", lambda, "need 0 <= lambda <= pi");
    }
    if (!std::isfinite(mu)) fail(std::string(axis_name[i]) + " axis mu [rad]", mu, "need a finite azimuth");
    axes_B.row(i) = InstrumentAxisB(lambda, mu).transpose();
  }
  const double det_axes = axes_B.determinant();
  if (!(std::abs(det_axes) > 1e-3)) {
    fail("determinant of the three sensor axes", det_axes,
         "the axes are (nearly) coplanar: check the lambda/mu mountings");
  }
  Eigen::Matrix3d gain = Eigen::Matrix3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      const double b = ScalarPart(induced(r, c));
      if (!(std::abs(b) <= 1.0)) {
        fail("induced-field coefficient b" + std::to_string(3 * r + c + 1), b,
             "need |b| <= 1 (dimensionless, Eq. 2.5-1)");
      }
      gain(r, c) += b;
    }
  }
  const double det_gain = gain.determinant();
  if (!(std::abs(det_gain) > 1e-3)) {
    fail("determinant of I + Bmat", det_gain, "the induced-field matrix makes the triad singular");
  }
  for (int i = 0; i < 3; ++i) {
    const std::string axis(axis_name[i]);
    const double perm = ScalarPart(permanent_mG(i));
    if (!(std::abs(perm) <= 1e4)) fail(axis + " permanent field [mG]", perm, "need |perm| <= 10000 mG");
    const double c0 = ScalarPart(bias.c0_mG(i)), c1 = ScalarPart(bias.c1_mG_per_s(i)),
                 c2 = ScalarPart(bias.c2_mG_per_s2(i));
    if (!std::isfinite(c0)) fail(axis + " bias c0 [mG]", c0, "need a finite value");
    if (!std::isfinite(c1)) fail(axis + " bias c1 [mG/s]", c1, "need a finite value");
    if (!std::isfinite(c2)) fail(axis + " bias c2 [mG/s^2]", c2, "need a finite value");
    const double amp = ScalarPart(motor.amplitude_mG(i)), ph = ScalarPart(motor.phase_rad(i));
    if (!(amp >= 0.0 && std::isfinite(amp))) fail(axis + " motor amplitude [mG]", amp, "need a finite value >= 0");
    if (!std::isfinite(ph)) fail(axis + " motor phase [rad]", ph, "need a finite value");
  }
  if (!std::isfinite(bias.t_ref_s)) fail("bias t_ref [s]", bias.t_ref_s, "need a finite time");
  const double f0 = ScalarPart(motor.frequency_hz);
  if (!(f0 > 0.0 && std::isfinite(f0))) fail("motor frequency [Hz]", f0, "need a finite value > 0");
  const double rate = ScalarPart(motor.frequency_rate_hz_per_s);
  if (!std::isfinite(rate)) fail("motor frequency rate [Hz/s]", rate, "need a finite value");
  const double aw = ScalarPart(motor.wobble_amplitude_hz);
  if (!(aw >= 0.0 && aw < f0)) fail("motor wobble amplitude [Hz]", aw, "need 0 <= amplitude < motor frequency");
  if (!(motor.wobble_period_s > 0.0 && std::isfinite(motor.wobble_period_s))) {
    fail("motor wobble period [s]", motor.wobble_period_s, "need a finite value > 0");
  }
  const double wph = ScalarPart(motor.wobble_phase_rad);
  if (!std::isfinite(wph)) fail("motor wobble phase [rad]", wph, "need a finite value");
  if (!std::isfinite(motor.t_ref_s)) fail("motor t_ref [s]", motor.t_ref_s, "need a finite time");
}

template <typename T>
template <typename U>
MagnetometerParamsT<U> MagnetometerParamsT<T>::Cast() const {
  MagnetometerParamsT<U> out;
  for (std::size_t i = 0; i < 3; ++i) {
    out.lambda_rad[i] = U(lambda_rad[i]);
    out.mu_rad[i] = U(mu_rad[i]);
  }
  out.induced = induced.template cast<U>();
  out.permanent_mG = permanent_mG.template cast<U>();
  out.bias.c0_mG = bias.c0_mG.template cast<U>();
  out.bias.c1_mG_per_s = bias.c1_mG_per_s.template cast<U>();
  out.bias.c2_mG_per_s2 = bias.c2_mG_per_s2.template cast<U>();
  out.bias.t_ref_s = bias.t_ref_s;
  out.motor.amplitude_mG = motor.amplitude_mG.template cast<U>();
  out.motor.phase_rad = motor.phase_rad.template cast<U>();
  out.motor.frequency_hz = U(motor.frequency_hz);
  out.motor.frequency_rate_hz_per_s = U(motor.frequency_rate_hz_per_s);
  out.motor.wobble_amplitude_hz = U(motor.wobble_amplitude_hz);
  out.motor.wobble_period_s = motor.wobble_period_s;
  out.motor.wobble_phase_rad = U(motor.wobble_phase_rad);
  out.motor.t_ref_s = motor.t_ref_s;
  return out;
}

}  // namespace spinaxis
