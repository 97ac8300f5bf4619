// \brief Gyroscopic attitude platforms (report section 1): MARS potentiometers, MIDAS encoders,
// ACS 10370/10380/10390 calibration curves, both directions (angle -> telemetry for the
// simulator, telemetry -> angle for the gyro pipeline), and the geometry of section 1.3.1
// (gyro axes a_ij, rocket axis, probe frame, probe direction, angle of attack).
//
// ---- Gimbal angles and their positive senses -------------------------------------------------
// Every platform reports three angles of the rocket relative to the inertially fixed platform:
// roll r, pitch p, yaw y [rad]. Their positive senses are the column headings of Table 2:
//   +roll  = ROLL CW   (clockwise seen from behind: right-handed about the nose direction),
//   +pitch = PITCH DOWN, +yaw = YAW RIGHT,
// which holds when the gyro yaw axis Z points "down" (the nominal notch orientation below).
//
// ---- References (section 1.1, 1.2.1, Figure 4): GyroReference --------------------------------
// All references are angles ABOUT THE LAUNCH AXIS (the rocket axis on the rail, = gyro roll axis
// X), right-handed about it (clockwise seen from behind), measured from the same origin: the
// component of "up" perpendicular to the launch axis (frames.h's roll reference; "north" if the
// launch is vertical). The direction at angle a is  d(a) = u cos a + (X x u) sin a  (physical
// cross product, CrossN in NEU components), u = up-perpendicular. So a = 0 is "up", a = pi/2 is
// "right" (seen from behind), a = pi is "down".
//   notch_angle_rad   direction of the gyro YAW axis +Z (fixed by the reference notch, any
//                     orientation perpendicular to the axis; section 1.1). Nominal: in the vertical
//                     plane, pointing down (pi). For the ACS (no notch) it is the yaw axis
//                     orientation, nominally the same.
//   rail_angle_rad    direction of the launch rail: the origin of roll ("launch rail = 0 degrees
//                     roll", Figure 4).
//   tdc_from_rail_rad the ACS Top Dead Centre measured from the rail. The TDC is the body mark of
//                     probe azimuth mu = 0 (section 1.2: all side probe measurements are based on
//                     the TDC), i.e. e_1 at zero gimbal angles points at d(rail + tdc_from_rail).
//                     For MARS/MIDAS use it for whatever body mark the probe azimuths refer to.
// The gyro axes (section 1.1): X = launch axis, Z = d(notch), Y = Z x X (the pitch axis is the
// cross product of the yaw axis with the roll axis), a right-handed physical triad. In NEU
// components the rows of a_ij (GyroAxesN) are orthonormal with det = -1 (NEU is left-handed).
//
// ---- Rocket axis and probe frame (section 1.3.1) ------------------------------------------------
//   e_r = X cos y cos p + Y sin y + Z cos y sin p                         (the report's e''_r)
// is the rotation of X first by p about Y (sense X -> Z), then by y about the pitched yaw axis
// Z' = Z cos p - X sin p (sense X' -> Y). The report's Eq. (5) of its reference [1] is not given, so
// the perpendicular pair follows that same gimbal order, then the roll r about e_r:
//   Y'' = Y cos y - X' sin y,  X' = X cos p + Z sin p,  Z'' = Z' = Z cos p - X sin p,
//   q   = r + (tdc angle) - (notch - pi/2)       (so that e_1 = TDC at zero angles)
//   e_1 = Y'' cos q + Z'' sin q,   e_2 = Z'' cos q - Y'' sin q.
// (e_r, e_1, e_2) is a right-handed orthonormal triad: it is the body frame of frames.h (x = e_r,
// y = e_1 = probe azimuth 0, z = e_2), so AttitudeNedFromGyro gives R_NED_B. Singular (gimbal
// lock) at |y| = 90 deg, where pitch and roll cannot be separated (GyroAnglesFromAttitude).
//   P   = e_r cos lambda + e_1 cos mu sin lambda + e_2 sin mu sin lambda      (probe direction)
//   psi = acos(P . V/|V|)  evaluated as atan2(|P x V|, P . V) (accurate near 0 and pi).
//
// ---- MARS (section 1.1) ---------------------------------------------------------------------------
// Forward: v = min_V + mod(bias_V - min_V + sense * angle / rad_per_span * S, S),  S = max_V - min_V,
// plus white noise (added after the wrap, so noisy readings near the edges can leave [0, 5] V).
// Conversion: UnwrapPeriodic (below) with period S, then angle = sense * (u - bias_V) * rad_per_span
// / S, with the integer span offset chosen so that the first accepted sample is within half a span
// of initial_angle_rad. span_count[k] is the number of spans added to the raw voltage.
//
// ---- MIDAS (section 1.1) --------------------------------------------------------------------------
// phi = n / 1024 * 360 deg. Forward: n = round(sense * angle / (2 pi) * 1024) mod 1024 (nearest
// count, so that the report's conversion is unbiased: quantisation error within +-0.176 deg).
// Conversion: UnwrapPeriodic with period 1024 counts (1023 -> 0 is a wrap), angle = sense * u / 1024
// * 2 pi, the cycle offset chosen as for MARS. Non-integer or out-of-[0, 1023] counts are rejected.
//
// ---- Robust unwrapping (MARS swaps, MIDAS wraps): UnwrapPeriodic -----------------------------------
// A swap is a jump of nearly a full period between consecutive samples with the unwrapped angle
// continuing smoothly (same rate) on both sides. A spike is a sample off the smooth curve. Steps:
//  0. Samples that are not finite or outside [min_valid, max_valid] (the span widened by
//     range_margin) are rejected as kOutOfRange; the rest are processed in order.
//  1. Start: the first sample s whose window of confirm_samples + 1 in-range samples, unwrapped by
//     nearest consecutive differences, is straight: each sample within residual_tolerance of the
//     least-squares line (in t) through the OTHER samples of the window (leave-one-out, so that an
//     outlier at the window's end cannot hide in the slope). Samples before s are processed by
//     steps 2-4 run backward in time from the first accepted samples.
//  2. Each next sample k: predict u_hat(t_k) by a least-squares line through the last fit_window
//     accepted samples (a constant with only one). Take the cycle count n_k = round((u_hat - v_k)/P)
//     and u_k = v_k + n_k P (the unwrapping nearest the prediction), residual r = u_k - u_hat.
//  3. |r| <= residual_tolerance (continuity on the near side):
//       - same cycle count as the previous accepted sample: accepted;
//       - different count (a swap candidate): accepted if at least half of the next confirm_samples
//         in-range samples also lie within residual_tolerance of the line continued through u_k
//         (continuity on the far side; at the last sample there is nothing beyond and the
//         near-side test decides). Otherwise a spike.
//  4. |r| > residual_tolerance:
//       - if more than half of the next confirm_samples samples fit the old prediction: a spike;
//       - else if k and its next confirm_samples samples are straight (as in step 1): a
//         genuine discontinuity (e.g. an in-flight calibration step): accepted as kDiscontinuity
//         with the cycle count nearest the prediction; the predictor restarts from k;
//       - else a spike. An off-prediction last sample (no look-ahead) is always a spike, and
//         a step closer than confirm_samples to the end is rejected as spikes.
//  5. Small spikes (below residual_tolerance; they cannot change the span count): each accepted
//     sample's residual e_k against the line through up to 2 accepted neighbours on each side in
//     the same continuous piece; sigma = 1.4826 * median |e|; a sample with |e_k| > max(
//     despike_sigmas * sigma, despike_floor) that is a local maximum of |e| is a spike; repeated
//     (at most 5 passes). Swaps are the cycle-count changes between consecutive accepted samples
//     (not across a discontinuity).
//  6. Rejected samples get the value of a straight line between the nearest accepted neighbours
//     (at the ends: the least-squares line through the nearest fit_window accepted samples).
// Thresholds and limits: residual_tolerance must exceed about 6 residual sigmas (the residual of
// a one-step line prediction is ~1.3 noise sigmas) plus the prediction error of a line over
// fit_window samples (rate changes); with the default 0.3 V that is noise up to ~0.04 V rms (at
// 0.05 V about 1 good sample in 2000 is rejected, and interpolated). Step 5 then catches spikes
// down to ~6 noise sigmas (a local line over 5 samples must follow the signal: at most about
// despike_floor of curvature error). The unwrapped value may change by less than P/2 from its
// linear prediction between consecutive samples (the sampling limit of any swap detector; the
// RATE itself may be large: MIDAS at 205 counts per sample unwraps exactly). Defaults for MARS
// (5 V spans): tolerance 0.3 V, margin 0.25 V, fit window 8, confirm 4, despike 6 sigmas with a
// 0.05 V floor: a single 2 V spike is rejected, a swap at 4.95 -> 0.05 V is accepted. MIDAS:
// tolerance 40 counts, margin 0, floor 2 counts. Measured (90 deg spans, 0.02 V noise, 200 runs of
// 2000 samples with 1% spikes uniform in +-5 V, wrapped into the span): no span error, 1 of 3985
// spikes above 0.15 V (7.5 sigma) accepted, no good sample rejected.
//
// ---- ACS (section 1.2.2, Tables 1 and 2) -----------------------------------------------------------
// Each channel has a calibration table (angle [rad] strictly increasing -> volts strictly monotone),
// linear between its rows. Defaults are Table 1's ranges read as 0 +- range (the OCR'd "0 + 80" is
// taken as +-80 deg) with Table 2's slopes: model 10370/10380 pitch coarse decreasing and pitch fine
// increasing for pitch down, yaw coarse increasing and yaw fine decreasing for yaw right, roll
// increasing for roll CW; model 10390 (coarse only) pitch decreasing, yaw increasing, roll
// decreasing. Check() rejects a table whose slope contradicts Table 2.
// Forward: volts = table(angle) + noise; beyond the table the channel clips at its end volts.
// Conversion: angle = inverse table; a voltage outside the table gives the end angle, kOutOfRange.
// Coarse/fine (10370/10380): the fine channel is modelled as measuring the SAME angle over a smaller
// range (+-7..8 deg) with higher resolution, clipping beyond it (the report gives only ranges; a
// fine channel repeating every 8 deg would need a table of its own and is not modelled). Per sample
//   angle = fine     if the fine voltage is inside its table by at least fine_edge_margin_V (not
//                    clipped) and |fine - coarse| <= coarse_accuracy_rad,
//           coarse   otherwise (also when the coarse reading itself is out of its range),
// and fine_minus_coarse_rad records the difference (NaN when the fine reading is clipped) as a
// consistency diagnostic. ACS samples are not despiked (section 1.3.2 smooths them later).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "models/frames.h"

namespace spinaxis {

// ======================================== Geometry ===============================================

/// Launch direction and the references about the launch axis (see the file comment).
struct GyroReference {
  double launch_el_rad = 80.0 * kDegToRad;  ///< elevation of the launch axis (gyro X) [rad]
  double launch_az_rad = 0.0;               ///< azimuth of the launch axis from north, + east [rad]
  double notch_angle_rad = kPi;             ///< gyro yaw axis +Z about the launch axis from up [rad]
  double rail_angle_rad = 0.0;              ///< launch rail (roll origin) about the axis from up [rad]
  double tdc_from_rail_rad = 0.0;           ///< TDC (probe mu = 0) about the axis from the rail [rad]
  /// Throws InputError unless all are finite and |launch_el_rad| <= pi/2.
  void Check() const;
  /// TDC angle about the launch axis from up [rad]: rail_angle_rad + tdc_from_rail_rad.
  double TdcAngleRad() const { return rail_angle_rad + tdc_from_rail_rad; }
};

/// Gimbal angles of one sample (positive senses: roll CW, pitch down, yaw right).
struct GyroAngles {
  double roll_rad = 0.0;   ///< roll about the rocket axis [rad]
  double pitch_rad = 0.0;  ///< pitch [rad]
  double yaw_rad = 0.0;    ///< yaw [rad]
};

/// Unit vector in NEU components perpendicular to the launch axis at angle_rad [rad] about it from
/// "up" (d(a) of the file comment). Throws InputError from ref.Check().
Eigen::Vector3d LaunchPerpendicularN(const GyroReference& ref, double angle_rad);

/// The report's a_ij: rows X, Y, Z (gyro roll, pitch, yaw axes) in NEU components (north, east,
/// up). Throws InputError from ref.Check().
Eigen::Matrix3d GyroAxesN(const GyroReference& ref);

/// Rocket axis e_r in NEU components for yaw and pitch [rad], from a_ij (rows X, Y, Z in NEU).
Eigen::Vector3d RocketAxisN(const Eigen::Matrix3d& a_N, double yaw_rad, double pitch_rad);

/// The orthonormal probe frame of section 1.3.1 in NEU components.
struct ProbeFrameN {
  Eigen::Vector3d e_r_N;  ///< rocket axis (body x)
  Eigen::Vector3d e_1_N;  ///< probe azimuth mu = 0 (body y; the TDC at zero angles)
  Eigen::Vector3d e_2_N;  ///< mu = 90 deg (body z = e_r x e_1)
};

/// e_r, e_1, e_2 for the gimbal angles (they follow the roll). Throws InputError from ref.Check().
ProbeFrameN ProbeFrameFromGyro(const GyroReference& ref, const GyroAngles& angles);

/// Attitude R_NED_B (body components -> NED) with body x = e_r, y = e_1, z = e_2.
/// Throws InputError from ref.Check().
Eigen::Matrix3d AttitudeNedFromGyro(const GyroReference& ref, const GyroAngles& angles);

/// Inverse of AttitudeNedFromGyro: gimbal angles [rad] of an attitude R_NED_B, yaw in
/// [-pi/2, pi/2], pitch and roll in [-pi, pi) (unwrap a series yourself). At |yaw| = 90 deg (gimbal
/// lock) pitch and roll are not separable: the result is one valid decomposition.
/// Throws InputError from ref.Check().
GyroAngles GyroAnglesFromAttitude(const GyroReference& ref, const Eigen::Matrix3d& R_NED_B);

/// Probe direction P in NEU components for a probe at lambda_rad from the rocket axis and azimuth
/// mu_rad from e_1 toward e_2 [rad]. Its elevation/azimuth are ElAzFromN(P) (frames.h).
Eigen::Vector3d ProbeDirectionN(const ProbeFrameN& frame, double lambda_rad, double mu_rad);

/// Angle of attack psi [rad] in [0, pi] between a probe direction and the velocity, both in NEU
/// components (any nonzero lengths). Throws InputError for a zero or non-finite vector.
double AngleOfAttackRad(const Eigen::Vector3d& probe_N, const Eigen::Vector3d& velocity_N);

// =============================== Series and robust unwrapping ====================================

/// What happened to one telemetry sample in a conversion.
enum class GyroSampleStatus : std::uint8_t {
  kGood = 0,           ///< converted normally
  kSpike = 1,          ///< rejected as off the smooth curve; the angle is interpolated
  kOutOfRange = 2,     ///< non-finite or outside the channel's range; interpolated (MARS/MIDAS)
                       ///< or the table's end angle (ACS)
  kDiscontinuity = 3,  ///< accepted, but starts a new continuous piece (a step in the data)
};

/// A swap (MARS) or encoder wrap (MIDAS) between two accepted samples.
struct GyroSwap {
  std::size_t index = 0;  ///< the first sample after the jump
  double t_s = 0.0;       ///< its time [s]
  int direction = 0;      ///< +1: the reading jumped from the top of the range to the bottom
                          ///< (5 -> 0 V, 1023 -> 0), -1: bottom to top
};

/// Options of UnwrapPeriodic (units: those of the channel, V for MARS, counts for MIDAS).
struct UnwrapOptions {
  double residual_tolerance = 0.3;  ///< largest accepted distance from the prediction [units]
  double range_margin = 0.25;       ///< readings this far outside [min, max] are still in range [units]
  int fit_window = 8;               ///< accepted samples in the linear predictor, >= 2
  int confirm_samples = 4;          ///< look-ahead samples that confirm a swap or a step, >= 1
  double despike_sigmas = 6.0;      ///< step 5 threshold in robust sigmas of the local residual; 0: off
  double despike_floor = 0.05;      ///< step 5 never rejects residuals below this [units]
  /// Throws InputError unless residual_tolerance > 0, range_margin >= 0, despike_sigmas >= 0,
  /// despike_floor >= 0 (all finite), fit_window >= 2, confirm_samples >= 1.
  void Check() const;
};

/// Result of UnwrapPeriodic.
struct UnwrapResult {
  std::vector<double> unwrapped;          ///< v_k + period * cycles_k; rejected samples filled [units]
  std::vector<int> cycles;                ///< periods added to sample k (first accepted: 0)
  std::vector<GyroSampleStatus> status;   ///< per sample
  std::vector<GyroSwap> swaps;            ///< every swap, in time order
  std::size_t first_accepted = 0;         ///< index of the first accepted sample
};

/// Robust unwrapping of a periodic channel (algorithm in the file comment). t_s strictly
/// increasing [s], values in the channel's units, readings nominally in [min_value, min_value +
/// period). Throws InputError for sizes that differ, no samples, non-finite or non-increasing
/// times, period <= 0, bad options; ComputationError when no run of confirm_samples + 1 consistent
/// in-range samples exists.
UnwrapResult UnwrapPeriodic(const std::vector<double>& t_s, const std::vector<double>& values,
                            double min_value, double period, const UnwrapOptions& options);

/// One converted angle channel.
struct GyroChannelSeries {
  std::vector<double> angle_rad;               ///< continuous angle per sample [rad]
  std::vector<GyroSampleStatus> status;        ///< per sample
  std::vector<int> span_count;                 ///< MARS spans / MIDAS turns added (empty for ACS)
  std::vector<GyroSwap> swaps;                 ///< MARS swaps / MIDAS wraps (empty for ACS)
  std::vector<std::uint8_t> fine_used;         ///< ACS pitch/yaw: 1 when the fine channel was used
  std::vector<double> fine_minus_coarse_rad;   ///< ACS pitch/yaw: fine - coarse [rad], NaN if clipped
};

/// Converted roll, pitch and yaw series of a platform.
struct GyroSeries {
  std::vector<double> t_s;  ///< sample times [s]
  GyroChannelSeries roll, pitch, yaw;
  /// Angles of sample k. Throws InputError when k is out of range.
  GyroAngles At(std::size_t k) const;
};

// ============================================ MARS ===============================================

/// One MARS potentiometer channel.
struct MarsChannelParams {
  double min_V = 0.0;                        ///< bottom of the span [V]
  double max_V = 5.0;                        ///< top of the span [V]
  double rad_per_span = 360.0 * kDegToRad;   ///< angle covered by one span (config) [rad]
  double bias_V = 2.5;                       ///< voltage at zero angle (config) [V], in [min, max)
  int sense = +1;                            ///< +1: volts increase with the angle, -1: decrease
  double initial_angle_rad = 0.0;            ///< angle at the first sample, within half a span [rad]
  double noise_sigma_V = 0.0;                ///< white telemetry noise of the forward model [V]
  UnwrapOptions unwrap;                      ///< swap detector (units V; defaults for 5 V spans)
  /// Throws InputError unless min_V < max_V, rad_per_span > 0, bias_V in [min_V, max_V),
  /// sense = +-1, noise >= 0, all finite, unwrap.Check().
  void Check() const;
};

/// MARS roll, pitch and yaw channels.
struct MarsParams {
  MarsChannelParams roll, pitch, yaw;
  void Check() const;  ///< each channel's Check(), the message naming it
};

/// Noise-free MARS reading [V] in [min_V, max_V) of an angle [rad]. Throws InputError from Check().
double MarsVoltsFromAngle(const MarsChannelParams& params, double angle_rad);

/// MARS readings [V] of an angle series [rad] with the channel's noise drawn from rng.
std::vector<double> SimulateMarsVolts(const MarsChannelParams& params,
                                      const std::vector<double>& angle_rad, std::mt19937_64& rng);

/// Conversion of one MARS channel (voltages [V] at t_s [s]) to a continuous angle. Throws
/// InputError (bad params or series) and ComputationError as UnwrapPeriodic.
GyroChannelSeries ConvertMarsChannel(const MarsChannelParams& params, const std::vector<double>& t_s,
                                     const std::vector<double>& volts_V);

/// Conversion of the three MARS channels (equal lengths) to roll, pitch and yaw.
GyroSeries ConvertMars(const MarsParams& params, const std::vector<double>& t_s,
                       const std::vector<double>& roll_V, const std::vector<double>& pitch_V,
                       const std::vector<double>& yaw_V);

// ============================================ MIDAS ==============================================

/// One MIDAS optical encoder channel (1024 counts = 360 deg, 0 at the uncaged position).
struct MidasChannelParams {
  int sense = +1;                  ///< +1: counts increase with the angle, -1: decrease
  double initial_angle_rad = 0.0;  ///< angle at the first sample, within half a turn [rad]
  UnwrapOptions unwrap{/*residual_tolerance=*/40.0, /*range_margin=*/0.0, /*fit_window=*/8,
                       /*confirm_samples=*/4, /*despike_sigmas=*/6.0,
                       /*despike_floor=*/2.0};  ///< wrap detector (units: counts)
  /// Throws InputError unless sense = +-1, initial angle finite, unwrap.Check().
  void Check() const;
};

/// MIDAS roll, pitch and yaw channels.
struct MidasParams {
  MidasChannelParams roll, pitch, yaw;
  void Check() const;  ///< each channel's Check(), the message naming it
};

inline constexpr int kMidasCountsPerTurn = 1024;

/// Encoder count (0..1023, nearest) of an angle [rad]. Throws InputError from Check() or for a
/// non-finite angle.
int MidasCountFromAngle(const MidasChannelParams& params, double angle_rad);

/// The report's conversion phi = n / 1024 * 360 deg, in [rad] (no unwrapping, sense ignored).
inline double MidasAngleFromCount(double count) { return count / kMidasCountsPerTurn * 2.0 * kPi; }

/// Conversion of one MIDAS channel (counts at t_s [s]) to a continuous angle [rad].
GyroChannelSeries ConvertMidasChannel(const MidasChannelParams& params, const std::vector<double>& t_s,
                                      const std::vector<double>& counts);

/// Conversion of the three MIDAS channels (equal lengths).
GyroSeries ConvertMidas(const MidasParams& params, const std::vector<double>& t_s,
                        const std::vector<double>& roll_counts, const std::vector<double>& pitch_counts,
                        const std::vector<double>& yaw_counts);

// ============================================= ACS ===============================================

/// ACS models of section 1.2.2 (10370 and 10380 have fine pitch/yaw channels, 10390 does not).
enum class AcsModel { k10370, k10380, k10390 };

/// "10370", "10380" or "10390" (surrounding spaces ignored). Throws InputError for anything else.
AcsModel AcsModelFromString(const std::string& name);
/// "10370", "10380" or "10390".
std::string AcsModelName(AcsModel model);

/// A calibration curve: angle [rad] strictly increasing -> volts [V] strictly monotone, linear
/// between rows.
struct CalibrationTable {
  std::vector<double> angle_rad;  ///< rows' angles [rad], strictly increasing
  std::vector<double> volts_V;    ///< rows' voltages [V], strictly increasing or decreasing
  /// Throws InputError (naming `name`) unless >= 2 rows of equal length, finite, angles strictly
  /// increasing, volts strictly monotone.
  void Check(const std::string& name) const;
  /// Two rows: the linear curve from (angle0, volts0) to (angle1, volts1).
  static CalibrationTable Linear(double angle0_rad, double volts0_V, double angle1_rad,
                                 double volts1_V);
  /// True when volts increase with the angle (rows must be valid).
  bool Increasing() const { return volts_V.back() > volts_V.front(); }
  /// Volts [V] of an angle [rad]; beyond the table the end voltage (clipped), *clipped = true.
  double VoltsFromAngle(double angle_rad, bool* clipped = nullptr) const;
  /// Angle [rad] of a voltage [V]; outside the table the end angle, *out_of_range = true
  /// (NaN in: NaN out, flagged).
  double AngleFromVolts(double volts_V, bool* out_of_range = nullptr) const;
};

/// ACS calibration and combination settings.
struct AcsParams {
  AcsModel model = AcsModel::k10370;
  CalibrationTable roll;                        ///< roll voltage [V] vs roll [rad]
  CalibrationTable pitch_coarse;                ///< pitch coarse voltage vs pitch
  CalibrationTable yaw_coarse;                  ///< yaw coarse voltage vs yaw
  std::optional<CalibrationTable> pitch_fine;   ///< 10370/10380 only
  std::optional<CalibrationTable> yaw_fine;     ///< 10370/10380 only
  double coarse_accuracy_rad = 3.0 * kDegToRad; ///< largest |fine - coarse| for using the fine [rad]
  double fine_edge_margin_V = 0.05;             ///< fine readings this close to a table end are clipped [V]
  double noise_sigma_V = 0.0;                   ///< white noise of the forward model, all channels [V]
  /// Throws InputError for a bad table (CalibrationTable::Check), fine tables missing (10370/10380)
  /// or present (10390), a slope contrary to Table 2, coarse_accuracy_rad <= 0, a negative margin or
  /// noise, non-finite values.
  void Check() const;
  /// Table 1's ranges with Table 2's slopes for a model (file comment).
  static AcsParams Default(AcsModel model);
};

/// ACS telemetry series (fine vectors empty for 10390).
struct AcsTelemetry {
  std::vector<double> roll_V, pitch_coarse_V, yaw_coarse_V, pitch_fine_V, yaw_fine_V;
};

/// ACS telemetry of an angle series with noise from rng (noise-free when noise_sigma_V = 0).
/// Throws InputError from params.Check().
AcsTelemetry SimulateAcs(const AcsParams& params, const std::vector<GyroAngles>& angles,
                         std::mt19937_64& rng);

/// Conversion of ACS telemetry (all present vectors as long as t_s; fine vectors required for
/// 10370/10380, ignored for 10390) to roll, pitch, yaw. Throws InputError for bad params or sizes.
GyroSeries ConvertAcs(const AcsParams& params, const std::vector<double>& t_s,
                      const AcsTelemetry& telemetry);

}  // namespace spinaxis
