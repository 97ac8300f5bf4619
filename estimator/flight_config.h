// \brief FlightConfig: the description of one flight (flight.yaml / configs/*.yaml) and its
//        strict loader and writer. The schema, key by key with units, is in docs/formats.md.
//
// Degrees in the file, radians in the struct (converted in the loader and the writer). File
// names are kept as written and resolved against the YAML file's folder (ResolvePath). A missing
// data file is NOT an error here: configs/ files describe flights whose data may be absent (the
// bundle loader, LoadBundle, requires the required files).
//
// Extending the schema (later sections, e.g. simulation parameters): add the top-level key to
// kFlightConfigTopLevelKeys in flight_config.cc, a member here, its parse in ParseFlightConfig,
// its output in FlightConfigToYaml and its rows in docs/formats.md. Unknown keys are errors.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "estimator/csv.h"  // InputIssue
#include "models/frames.h"
#include "models/gyro_platform.h"
#include "models/time.h"
#include "models/trajectory.h"

namespace spinaxis {

/// A closed time interval [start_s, end_s] after launch [s].
struct TimeInterval {
  double start_s = 0.0;  ///< [s] after launch
  double end_s = 0.0;    ///< [s] after launch, > start_s
};

/// Mounting of one instrument axis (section 1.3.1, Figure 1).
struct Mounting {
  double lambda_rad = 0.0;  ///< angle from the rocket axis (body +x) [rad], [0, pi]
  double mu_rad = 0.0;      ///< azimuth about the axis from body +y toward +z [rad]
  /// Unit axis in body components: (cos l, sin l cos mu, sin l sin mu)_B.
  Eigen::Vector3d AxisB() const { return InstrumentAxisB(lambda_rad, mu_rad); }
};

/// A named mounting (photometers, probes), in file order.
struct NamedMounting {
  std::string name;
  Mounting mounting;
};

/// Instrument mountings (key `instruments`).
struct InstrumentsConfig {
  Mounting magnetometer_x;               ///< axial magnetometer
  Mounting magnetometer_y;
  Mounting magnetometer_z;
  Mounting lunar_sensor;                 ///< lunar sensor centre line
  std::vector<NamedMounting> photometers;  ///< names = photometer.csv columns
  std::optional<Mounting> motor;         ///< spinning motor axis (magnetic interference source)
  std::vector<NamedMounting> probes;     ///< angle-of-attack outputs
};

/// Vendor calibration table of the magnetometers (Figure 19): field -> volts.
struct VendorCalibration {
  std::vector<double> field_mG;  ///< strictly increasing [mG]
  std::vector<double> volts;     ///< same length, strictly increasing [V]
};

/// Interference of a spinning motor on the three magnetometers (section 2.4).
struct MotorInterferenceConfig {
  double frequency_hz = 0.0;                 ///< motor spin frequency [Hz]
  Eigen::Vector3d amplitude_mG = Eigen::Vector3d::Zero();  ///< peak on x, y, z [mG]
};

/// Key `magnetometer`.
struct MagnetometerConfig {
  std::string file = "magnetometer.csv";  ///< relative to the config's folder
  double sample_rate_hz = 0.0;            ///< nominal per channel [Hz]
  double telemetry_min_v = 0.0;           ///< telemetry range lower edge [V]
  double telemetry_max_v = 5.0;           ///< telemetry range upper edge [V]
  VendorCalibration vendor_calibration;
  std::optional<MotorInterferenceConfig> motor_interference;
};

/// A reference lunar readout (Figure 29): time and angle known to reference_accuracy_rad.
struct LunarReferenceReadout {
  std::string gmt;         ///< the report's notation as written, "" when given as t_s
  double t_s = 0.0;        ///< [s] after launch
  double angle_rad = 0.0;  ///< lunar sensor angle [rad], + toward the nose
};

/// Key `lunar_sensor`.
struct LunarSensorConfig {
  std::string file = "lunar_sensor.csv";
  double angle_min_rad = 0.0;   ///< lowest readable angle [rad] (-26 deg)
  double angle_max_rad = 0.0;   ///< highest readable angle [rad] (+70 deg)
  double resolution_rad = 0.0;  ///< quantisation step [rad]
  double accuracy_rad = 0.0;    ///< +- accuracy of an unsaturated readout [rad]
  std::vector<LunarReferenceReadout> reference_readouts;  ///< strictly increasing t_s
  double reference_accuracy_rad = 0.0;  ///< +- bound of the reference angles [rad]
};

/// Key `photometers` (optional).
struct PhotometersConfig {
  std::string file = "photometer.csv";
  std::optional<TimeInterval> window;  ///< where the photometers are usable [s]
};

/// Key `lunar_angles` (optional).
struct LunarAnglesConfig {
  std::string file = "lunar_angles.csv";
};

/// Gyroscopic attitude platforms of report section 1 (models/gyro_platform.h).
enum class GyroPlatform { kMars, kMidas, kAcs };

/// "mars", "midas" or "acs".
std::string GyroPlatformName(GyroPlatform platform);

/// Key `gyro` (optional): the platform, its references and its per-channel conversion parameters.
/// Only the member of the selected platform (mars, midas or acs) is used, checked and written.
/// The noise members of the model structs (MarsChannelParams::noise_sigma_V,
/// AcsParams::noise_sigma_V) are simulation settings: the loader leaves them 0 and the writer
/// ignores them.
struct GyroConfig {
  std::string file = "gyro.csv";            ///< relative to the config's folder
  GyroPlatform platform = GyroPlatform::kMars;
  double sample_rate_hz = 100.0;            ///< nominal samples per second per channel [Hz]
  /// Launch axis (el/az: from the ballistic trajectory unless given under gyro.reference) and the
  /// notch, rail and TDC angles about it [rad].
  GyroReference reference;
  MarsParams mars;                          ///< kMars: potentiometer spans, biases, senses
  MidasParams midas;                        ///< kMidas: encoder senses, initial angles
  AcsParams acs = AcsParams::Default(AcsModel::k10370);  ///< kAcs: model, tables, combination
  /// gyro.csv channel columns (after `t`) of the platform:
  ///   mars:  roll_v, pitch_v, yaw_v                                         [V]
  ///   midas: roll_count, pitch_count, yaw_count                             [counts, 0..1023]
  ///   acs 10370/10380: roll_v, pitch_coarse_v, pitch_fine_v, yaw_coarse_v, yaw_fine_v   [V]
  ///   acs 10390: roll_v, pitch_coarse_v, yaw_coarse_v                       [V]
  std::vector<std::string> ChannelNames() const;
  /// Throws InputError ("gyro...: ...") unless file is non-empty, sample_rate_hz > 0 and finite,
  /// reference.Check() and the selected platform's Check() pass.
  void Check() const;
};

/// Key `trajectory`: ballistic from parameters, or tabulated in a file.
struct TrajectoryConfig {
  enum class Source { kBallistic, kFile };
  Source source = Source::kBallistic;
  std::string file;          ///< when kFile (usually "trajectory.csv")
  BallisticParams ballistic; ///< when kBallistic
};

/// Key `segments`.
struct SegmentsConfig {
  TimeInterval window;               ///< the time the attitude is wanted [s]
  std::vector<double> boundaries_s;  ///< strictly increasing, inside the window [s]
  std::vector<TimeInterval> bias_windows;  ///< magnetometer bias intervals (section 2.5.1) [s]
};

/// The whole flight description.
struct FlightConfig {
  std::string name;                 ///< flight name, e.g. "A09.209-1"
  std::string description;          ///< free text, optional
  std::string launch_epoch_text;    ///< as written, ISO 8601 UTC
  UtcEpoch launch_epoch;            ///< launch (t = 0) in UTC
  double dut1_s = 0.0;              ///< UT1 - UTC [s], |dut1| <= 0.9
  Geodetic site;                    ///< launcher, geodetic WGS84
  TrajectoryConfig trajectory;
  InstrumentsConfig instruments;
  MagnetometerConfig magnetometer;
  LunarSensorConfig lunar_sensor;
  std::optional<PhotometersConfig> photometers;
  std::optional<LunarAnglesConfig> lunar_angles;
  std::optional<GyroConfig> gyro;
  SegmentsConfig segments;

  // Provenance (so that a solution can record the config it ran with).
  std::string source_path;  ///< path of the YAML file as given ("" when built in code)
  std::string base_dir;     ///< folder the file names are relative to
  std::string yaml_text;    ///< the YAML text as read, verbatim

  /// `file` resolved against base_dir (absolute names are kept).
  std::string ResolvePath(const std::string& file) const;

  /// Validates every range and consistency rule of the schema (the loader applies the same
  /// rules with line numbers). Throws InputError naming the key path and the bad value.
  void Check() const;
};

/// Top-level keys accepted in a flight config.
const std::vector<std::string>& FlightConfigTopLevelKeys();

/// Load and validate a flight config. Throws InputError (a LocatedInputError) naming the file,
/// the line and the key path, e.g. "configs/a09_209_1.yaml:23: magnetometer.sample_rate_hz:
/// expected a number > 0, got 'fast'". Data files are not opened.
FlightConfig LoadFlightConfig(const std::string& path);

/// Parse YAML text. `source_name` names it in messages and becomes source_path; file names are
/// relative to `base_dir`. With `errors` == nullptr the first error is thrown; otherwise each
/// top-level section is parsed independently, every section's first error is appended to
/// *errors and a partial config is returned (what `spinaxis check` uses).
FlightConfig ParseFlightConfig(const std::string& yaml_text, const std::string& source_name,
                               const std::string& base_dir,
                               std::vector<InputIssue>* errors = nullptr);

/// The config as flight.yaml text (units in comments), such that ParseFlightConfig of it gives
/// back the same values: exactly for everything not converted, and for angles the degree text
/// whose radians are closest (exact for angles read from degrees; otherwise within 1 ulp, as not
/// every double is deg * pi/180). Throws InputError when config.Check() fails.
std::string FlightConfigToYaml(const FlightConfig& config);

}  // namespace spinaxis
