// \brief `spinaxis env report`: the field and the Moon along a flight's trajectory.
#pragma once

#include <string>
#include <vector>

#include "estimator/json.h"

namespace spinaxis {

/// One row of the environment report.
struct EnvironmentRow {
  double t_s = 0.0;          ///< [s] after launch
  std::string time_utc;      ///< ISO 8601
  double lat_deg = 0.0, lon_deg = 0.0, alt_km = 0.0;  ///< rocket position (geodetic)
  double speed_mps = 0.0;    ///< [m/s]
  double field_total_mG = 0.0;        ///< |H| [mG]
  double field_el_deg = 0.0, field_az_deg = 0.0;  ///< direction of H in launcher NEU [deg]
  double moon_el_deg = 0.0, moon_az_deg = 0.0;    ///< topocentric Moon from the rocket [deg]
  double moon_field_angle_deg = 0.0;  ///< angle between H and M [deg] (Eq. 3.1-6)
};

/// The report for a flight config.
struct EnvironmentReport {
  std::string flight_name;
  std::string config_path;
  std::string launch_epoch_utc;
  double decimal_year = 0.0;
  double site_lat_deg = 0.0, site_lon_deg = 0.0, site_alt_m = 0.0;
  double window_start_s = 0.0, window_end_s = 0.0;  ///< segments.window [s]
  double moon_illuminated_fraction = 0.0;           ///< at the window start
  std::vector<EnvironmentRow> rows;
};

/// Tabulate the environment every `step_s` [s] over the config's segment window (and its ends).
/// Throws InputError on a bad config.
EnvironmentReport MakeEnvironmentReport(const std::string& flight_yaml, double step_s);

/// Human-readable table.
std::string EnvironmentReportText(const EnvironmentReport& report);

/// The same as JSON.
JsonValue EnvironmentReportJson(const EnvironmentReport& report);

}  // namespace spinaxis
