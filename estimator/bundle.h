// \brief Flight bundles (flight.yaml + telemetry CSVs) and solution files: readers, atomic writers.
//
// File formats, column by column with units: docs/formats.md. Angles are degrees in the files and
// radians in these structs. Every reader validates strictly (csv.h) and throws InputError
// (LocatedInputError) naming file, line and column; the Table/Spec pairs below let
// `spinaxis check` (bundle_check.h) collect all errors instead of the first.
//
// Quaternions: q_NED_B rotates body components into north-east-DOWN components (NEU is a
// left-handed triad, so no rotation maps body axes to it; see models/frames.h). In files it is
// written scalar first: qw,qx,qy,qz. Eigen::Quaterniond(w, x, y, z) takes the same order.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "estimator/csv.h"
#include "estimator/flight_config.h"
#include "estimator/json.h"
#include "models/trajectory.h"

namespace spinaxis {

/// magnetometer.csv: t,x_v,y_v,z_v.
struct MagnetometerSamples {
  std::vector<double> t_s;  ///< [s] after launch, strictly increasing
  std::vector<double> x_v;  ///< axial channel [V] as telemetered
  std::vector<double> y_v;  ///< [V]
  std::vector<double> z_v;  ///< [V]
  size_t size() const { return t_s.size(); }
};

/// lunar_sensor.csv: t,angle_deg (angle empty when saturated).
struct LunarReadouts {
  std::vector<double> t_s;        ///< readout times [s] after launch, strictly increasing
  std::vector<double> angle_rad;  ///< sensor angle [rad], + toward the nose; NaN when saturated
  size_t size() const { return t_s.size(); }
  size_t CountWithAngle() const;  ///< readouts that carry an angle
};

/// lunar_angles.csv: t,angle_deg,sigma_deg,sigma_t (angles from photometers or other sources).
struct LunarAngles {
  std::vector<double> t_s;        ///< [s] after launch
  std::vector<double> angle_rad;  ///< lunar sensor angle [rad]
  std::vector<double> sigma_rad;  ///< 1-sigma of the angle [rad], > 0
  std::vector<double> sigma_t_s;  ///< 1-sigma of the time [s], >= 0
  size_t size() const { return t_s.size(); }
};

/// A time series of named channels (photometer.csv, gyro.csv): t,<name>...
struct NamedSeries {
  std::vector<double> t_s;                  ///< [s] after launch
  std::vector<std::string> names;           ///< channel names in file order
  std::vector<std::vector<double>> values;  ///< values[k][i]: channel k at t_s[i] (raw units)
  size_t size() const { return t_s.size(); }
  /// Channel by name; nullptr when absent.
  const std::vector<double>* Find(const std::string& name) const;
};

/// One attitude: truth.csv rows, and the first columns of a solution's attitude.csv.
struct AttitudeSample {
  double t_s = 0.0;          ///< [s] after launch
  double axis_el_rad = 0.0;  ///< rocket axis elevation [rad] (NEU)
  double axis_az_rad = 0.0;  ///< rocket axis azimuth [rad] from north, + east (NEU)
  double roll_rad = 0.0;     ///< roll [rad] (models/frames.h)
  Eigen::Quaterniond q_NED_B = Eigen::Quaterniond::Identity();  ///< body -> NED
};

/// Build a sample from a rotation: el/az/roll computed with AxisRollFromRotation (frames.h).
AttitudeSample AttitudeSampleFromRotation(double t_s, const Eigen::Matrix3d& R_NED_B);

/// One row of a solution's attitude.csv. The axis error is e = (d_el, cos(el) d_az); cov_* is its
/// 2x2 covariance and sigma_axis = sqrt(cov_ee + cov_aa). NaN in the sigma/cov fields: not
/// available (written as empty fields).
struct SolutionAttitudeRow {
  AttitudeSample attitude;
  double sigma_axis_rad = 0.0;  ///< predicted RMS pointing error of the axis [rad]
  double cov_ee_rad2 = 0.0;     ///< [rad^2]
  double cov_ea_rad2 = 0.0;     ///< [rad^2]
  double cov_aa_rad2 = 0.0;     ///< [rad^2]
};

/// attitude.csv of a solution: the required columns plus any extra columns (raw values).
struct AttitudeSolution {
  std::vector<SolutionAttitudeRow> rows;
  std::vector<std::string> extra_names;           ///< extra column names, file order
  std::vector<std::vector<double>> extra_values;  ///< extra_values[k][i]; NaN written empty
};

/// A flight bundle in memory.
struct FlightBundle {
  std::string dir;                     ///< folder it was read from ("" when built in code)
  FlightConfig config;                 ///< flight.yaml
  MagnetometerSamples magnetometer;    ///< required
  LunarReadouts lunar_sensor;          ///< required
  std::optional<LunarAngles> lunar_angles;               ///< when configured and present
  std::optional<NamedSeries> photometer;                 ///< when configured and present
  std::optional<std::vector<TrajectorySample>> trajectory;  ///< when trajectory.source: file
  std::optional<NamedSeries> gyro;                       ///< when configured and present
  std::optional<std::vector<AttitudeSample>> truth;      ///< truth.csv, when present (simulated)
};

/// Fixed file names in a bundle.
inline constexpr const char* kFlightYamlName = "flight.yaml";
inline constexpr const char* kTruthCsvName = "truth.csv";
/// File name of a solution's attitude table inside a solution folder.
inline constexpr const char* kAttitudeCsvName = "attitude.csv";

/// The optional parts of a bundle to read (LoadBundle): a command that does not use one leaves
/// it out (spinaxis reprocess reads neither the raw photometer series nor truth.csv: 21 of a
/// simulated bundle's 28 MB, 60% of its load time).
struct BundleParts {
  bool photometer = true;  ///< the photometer series (photometers.file)
  bool truth = true;       ///< truth.csv
};

/// Read a bundle: flight.yaml, then the required magnetometer and lunar sensor files, the optional
/// files that the config names and that exist (those `parts` asks for), the trajectory file when
/// trajectory.source is file (then required) and truth.csv when present (and asked for). Throws
/// InputError with the first error.
FlightBundle LoadBundle(const std::string& dir, const BundleParts& parts = {});

/// Write a bundle into `dir` (created if needed): every data file atomically, flight.yaml last
/// (FlightConfigToYaml). File names come from bundle.config and must be relative. Optional series
/// are written when present; present data without its config key (e.g. photometer data without
/// `photometers:`) or a trajectory with trajectory.source: ballistic throws InputError.
void WriteBundle(const FlightBundle& bundle, const std::string& dir);

// ---- Per-file specs (what the strict readers and `spinaxis check` validate). ----

CsvTableSpec MagnetometerCsvSpec(double telemetry_min_v, double telemetry_max_v);
CsvTableSpec LunarSensorCsvSpec(double angle_min_rad, double angle_max_rad);
CsvTableSpec LunarAnglesCsvSpec();
CsvTableSpec NamedSeriesCsvSpec();  ///< photometer.csv, gyro.csv: t + at least one channel
CsvTableSpec TrajectoryCsvSpec();
CsvTableSpec TruthCsvSpec();
CsvTableSpec AttitudeCsvSpec();

// ---- Conversions from a collected read: append semantic errors (e.g. a quaternion that is not
// unit, or that disagrees with the el/az/roll columns, a channel-less photometer.csv) to
// result->errors and return what was readable. ----

MagnetometerSamples MagnetometerFromTable(CsvReadResult* result);
LunarReadouts LunarReadoutsFromTable(CsvReadResult* result);
LunarAngles LunarAnglesFromTable(CsvReadResult* result);
NamedSeries NamedSeriesFromTable(CsvReadResult* result);
std::vector<TrajectorySample> TrajectoryFromTable(CsvReadResult* result);
std::vector<AttitudeSample> TruthFromTable(CsvReadResult* result);
AttitudeSolution AttitudeSolutionFromTable(CsvReadResult* result);

// ---- Strict readers (throw InputError with the first error) and atomic writers. ----

MagnetometerSamples ReadMagnetometerCsv(const std::string& path, double telemetry_min_v = 0.0,
                                        double telemetry_max_v = 5.0);
void WriteMagnetometerCsv(const std::string& path, const MagnetometerSamples& samples);

LunarReadouts ReadLunarSensorCsv(const std::string& path, double angle_min_rad = -kPi / 2,
                                 double angle_max_rad = kPi / 2);
void WriteLunarSensorCsv(const std::string& path, const LunarReadouts& readouts);

LunarAngles ReadLunarAnglesCsv(const std::string& path);
void WriteLunarAnglesCsv(const std::string& path, const LunarAngles& angles);

NamedSeries ReadNamedSeriesCsv(const std::string& path);
void WriteNamedSeriesCsv(const std::string& path, const NamedSeries& series);

std::vector<TrajectorySample> ReadTrajectoryCsv(const std::string& path);
void WriteTrajectoryCsv(const std::string& path, const std::vector<TrajectorySample>& samples);

std::vector<AttitudeSample> ReadTruthCsv(const std::string& path);
/// Writes t,axis_el_deg,axis_az_deg,roll_deg,qw,qx,qy,qz (quaternion normalised, qw >= 0).
void WriteTruthCsv(const std::string& path, const std::vector<AttitudeSample>& samples);

AttitudeSolution ReadAttitudeCsv(const std::string& path);
/// Writes the required columns, then the extra columns.
void WriteAttitudeCsv(const std::string& path, const AttitudeSolution& solution);

// ---- summary.json ----

/// The provenance block every summary.json starts with: {"spinaxis_version", "flight",
/// "config_path", "config_yaml" (verbatim text), "seed"}.
JsonValue SummaryProvenance(const FlightConfig& config, std::uint64_t seed);

/// Write `summary` (pretty, 2-space indent) to `path` atomically. Throws InputError.
void WriteSummaryJson(const std::string& path, const JsonValue& summary);

}  // namespace spinaxis
