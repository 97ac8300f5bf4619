// \brief The gyro-platform pipeline of report section 1 (`spinaxis gyro`): a flight bundle with
// gyro.csv -> platform conversion (MARS spans and swaps, MIDAS wraps, ACS coarse/fine) -> rocket
// axis, roll, probe directions (section 1.3.1) -> attitude series with sigmas -> the refinement
// fits of section 1.3.2-1.3.3 on pitch and yaw -> a solution folder (attitude.csv, angles.csv,
// summary.json, and vehicle_study.csv of section 1.4 when the flight has a magnetometer).
//
// Conversions and geometry are those of models/gyro_platform.h (not repeated here). The attitude
// at a gyro sample is AttitudeNedFromGyro(reference, angles): body x = e_r, y = e_1 (probe mu = 0,
// the TDC), z = e_2.
//
// Sigma columns of attitude.csv: with a gimbal angle noise sigma_g [rad] (options; the flight
// config has none, a simulation's truth_parameters.json or a platform specification gives it), the
// axis covariance is sigma_g^2 J J^T with J = d(d_el, cos(el) d_az)/d(pitch, yaw) by central
// differences (independent pitch and yaw noise). Without it they are NaN (written empty): the
// pipeline has no redundancy to estimate the noise from, and a drift is not in it either.
//
// Refinement fits (estimator/series_fit.h) of pitch and yaw [deg] over the window, on the series
// decimated to refine_rate_hz (the report used 20 points/s): the Fourier form (1.3-2) with w refined
// from a periodogram start, the same with w fixed (for honest se_C, se_D), the straight line with
// rho and the report's linear-or-Fourier decision, and polynomials by interval (the config's
// segment boundaries split the window) up to max_poly_degree, with the minimum-RMS (report) and
// BIC choices. All go to summary.json.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "estimator/bundle.h"
#include "estimator/json.h"
#include "estimator/series_fit.h"
#include "estimator/vehicle_study.h"
#include "models/gyro_platform.h"

namespace spinaxis {

/// Options of the gyro pipeline.
struct GyroPipelineOptions {
  double t_begin_s = -1.0;  ///< window start [s]; < 0: the config's segments.window
  double t_end_s = -1.0;    ///< window end [s]; < 0: the config's segments.window
  double output_rate_hz = 50.0;  ///< attitude.csv rate [Hz]: every n-th gyro sample, n = round(rate / this)
  /// Gimbal angle noise for the sigma columns [deg]; NaN: unknown (sigma columns empty).
  double angle_noise_sigma_deg = std::numeric_limits<double>::quiet_NaN();
  bool refine = true;           ///< run the refinement fits
  double refine_rate_hz = 20.0;  ///< samples per second fed to the fits [Hz] (report: 20)
  int max_poly_degree = 20;      ///< polynomial fits up to this degree, 0..20
  bool vehicle_study = true;     ///< section 1.4 when the flight has magnetometer samples
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// Per-channel conversion statistics (the span counts / wraps found).
struct GyroChannelReport {
  std::string name;            ///< "roll", "pitch", "yaw"
  size_t swaps = 0;            ///< MARS swaps / MIDAS wraps
  size_t swaps_up = 0;         ///< of which top -> bottom (+1)
  int span_min = 0, span_max = 0;  ///< range of the span / turn count (0, 0 for ACS)
  size_t spikes = 0, out_of_range = 0, discontinuities = 0;
  size_t fine_used = 0;        ///< ACS pitch/yaw samples converted with the fine channel
  double fine_minus_coarse_rms_deg = std::numeric_limits<double>::quiet_NaN();  ///< ACS [deg]
};

/// Refinement fits of one channel (pitch or yaw) [deg].
struct GyroChannelFits {
  std::string name;          ///< "pitch" or "yaw"
  size_t points = 0;         ///< samples fitted
  FourierFit fourier;        ///< w refined (fitted series dropped)
  FourierFit fourier_fixed;  ///< w fixed at the refined value (honest se_C, se_D)
  LinearFit linear;          ///< with rho (fitted series dropped)
  LinearDecision decision;   ///< the report's linear-or-Fourier choice
  std::vector<TimeInterval> intervals;     ///< polynomial intervals [s]
  std::vector<PolynomialFit> polynomials;  ///< one per interval
};

/// Everything the pipeline produced.
struct GyroPipelineResult {
  GyroPlatform platform = GyroPlatform::kMars;
  GyroReference reference;
  GyroSeries series;                          ///< the whole converted gyro.csv
  std::vector<GyroChannelReport> channels;    ///< roll, pitch, yaw
  size_t first_index = 0, last_index = 0;     ///< window samples [first, last] of series
  AttitudeSolution attitude;                  ///< at output_rate_hz in the window
  std::vector<AttitudeSample> attitude_full;  ///< every gyro sample in the window
  std::vector<GyroChannelFits> fits;          ///< pitch, yaw (empty when not refined)
  std::optional<VehicleStudy> vehicle_study;  ///< section 1.4, when run
  std::string vehicle_study_note;             ///< why it was not run ("" when it was)
  double t_begin_s = 0.0, t_end_s = 0.0;      ///< [s]
  double seconds = 0.0;                       ///< wall time [s]
};

/// Convert gyro.csv (channel names of GyroConfig::ChannelNames) with the platform's conversion.
/// Throws InputError when a channel is missing, ComputationError from the unwrapping.
GyroSeries ConvertGyroTelemetry(const GyroConfig& gyro, const NamedSeries& telemetry);

/// Axis tangent covariance [rad^2] (ee, ea, aa) of AttitudeNedFromGyro for independent pitch and
/// yaw noise sigma_rad [rad] at `angles` (file comment).
Eigen::Matrix2d GyroAxisCovariance(const GyroReference& ref, const GyroAngles& angles, double sigma_rad);

/// Gyro attitude at t [s] by slerp between the bracketing samples of `samples` (time order);
/// clamped to the ends. Throws InputError for an empty series.
Eigen::Matrix3d InterpolateAttitude(const std::vector<AttitudeSample>& samples, double t_s);

/// Run the pipeline. Throws InputError (no `gyro:` section or no gyro.csv, bad options, a window
/// without gyro samples) or ComputationError (unwrapping, a fit).
GyroPipelineResult RunGyroPipeline(const FlightBundle& bundle, const GyroPipelineOptions& options);

/// summary.json fragments of the conversion and of the fits.
JsonValue GyroChannelsJson(const std::vector<GyroChannelReport>& channels);
JsonValue GyroFitsJson(const std::vector<GyroChannelFits>& fits);

/// Write attitude.csv, angles.csv and summary.json (method "gyro") into out_dir (created), plus
/// vehicle_study.csv when result.vehicle_study is set. `attitude` replaces result.attitude when
/// given (the fused attitude); `extra` members are appended to summary.json (e.g. "fusion").
/// Throws InputError when a file cannot be written.
void WriteGyroSolution(const FlightBundle& bundle, const GyroPipelineResult& result,
                       const GyroPipelineOptions& options, std::uint64_t seed, const std::string& out_dir,
                       const AttitudeSolution* attitude = nullptr,
                       const std::vector<std::pair<std::string, JsonValue>>& extra = {});

/// The text a user reads after a run.
std::string GyroPipelineText(const GyroPipelineResult& result);

}  // namespace spinaxis
