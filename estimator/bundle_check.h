// \brief The analysis behind `spinaxis check`: every error of a flight bundle (not just the
//        first) and, when it is valid, the summary a user wants before a long run.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "estimator/csv.h"
#include "estimator/json.h"

namespace spinaxis {

/// Sampling of one time series.
struct SeriesTiming {
  size_t count = 0;               ///< samples
  double t_first_s = 0.0;         ///< [s] after launch
  double t_last_s = 0.0;          ///< [s]
  double median_dt_s = 0.0;       ///< median sample interval [s] (0 with < 2 samples)
  double dt_robust_sigma_s = 0.0; ///< 1.4826 x median absolute deviation of dt [s]
  double min_dt_s = 0.0;          ///< [s]
  double max_dt_s = 0.0;          ///< [s]
  double rate_hz = 0.0;           ///< 1 / median_dt [Hz] (0 with < 2 samples)
  size_t gap_count = 0;           ///< intervals with dt > 1.5 x median_dt
  double largest_gap_s = 0.0;     ///< largest such dt [s] (0 when no gap)
  double largest_gap_start_s = 0.0;  ///< time of the sample before it [s]
};

/// Timing statistics of strictly increasing times [s].
SeriesTiming ComputeTiming(const std::vector<double>& t_s);

/// One magnetometer channel.
struct ChannelSummary {
  std::string name;              ///< "x_v", "y_v", "z_v"
  double min_v = 0.0;            ///< [V]
  double max_v = 0.0;            ///< [V]
  size_t at_telemetry_edge = 0;  ///< samples at (or beyond) an edge of telemetry_range_v
  size_t outside_vendor_table = 0;  ///< samples beyond the vendor table's voltage range
  size_t flagged = 0;            ///< samples in either class (saturated or out of range)
};

/// A named-channel file (photometer.csv, gyro.csv).
struct NamedSeriesSummary {
  std::string file;
  std::vector<std::string> channels;
  SeriesTiming timing;
};

/// Summary of a valid bundle.
struct BundleSummary {
  std::string flight_name;
  std::string launch_epoch_utc;
  // Magnetometer.
  std::string magnetometer_file;
  double configured_rate_hz = 0.0;
  double telemetry_min_v = 0.0, telemetry_max_v = 0.0;      ///< [V]
  double vendor_min_v = 0.0, vendor_max_v = 0.0;            ///< [V]
  SeriesTiming magnetometer;
  std::vector<ChannelSummary> channels;
  // Lunar sensor.
  std::string lunar_sensor_file;
  size_t lunar_readouts = 0;
  size_t lunar_readouts_with_angle = 0;
  SeriesTiming lunar_timing;
  // Optional files.
  std::optional<size_t> lunar_angles;         ///< lunar_angles.csv rows, when present
  std::optional<NamedSeriesSummary> photometer;
  std::optional<NamedSeriesSummary> gyro;
  std::string trajectory_source;              ///< "ballistic" or "file"
  std::optional<SeriesTiming> trajectory;     ///< when from a file
  std::optional<size_t> truth_samples;        ///< truth.csv rows, when present
};

/// Result of checking a bundle.
struct BundleReport {
  std::string dir;
  std::vector<InputIssue> errors;    ///< every error found (up to 50 per file)
  size_t errors_not_listed = 0;      ///< beyond the per-file caps
  std::vector<InputIssue> warnings;  ///< unknown columns, absent optional files, odd timing
  std::optional<BundleSummary> summary;  ///< only when there is no error
  bool valid() const { return errors.empty() && errors_not_listed == 0; }
};

/// Check a bundle folder: flight.yaml (each top-level section's first error), every data file
/// (all errors, up to 50 per file) and cross-file consistency (warnings). Never throws for bad
/// content: every problem is in the report.
BundleReport CheckBundle(const std::string& dir);

/// Human-readable report (what `spinaxis check` prints).
std::string FormatBundleReportText(const BundleReport& report);

/// The report as JSON: {"bundle", "valid", "errors": [{file, line, column, field, message,
/// text}], "errors_not_listed", "warnings": [...], "summary": {...} or null}.
JsonValue BundleReportJson(const BundleReport& report);

}  // namespace spinaxis
