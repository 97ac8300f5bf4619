// \brief The environment report (see environment_report.h).
#include "estimator/environment_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimator/environment.h"
#include "estimator/flight_config.h"
#include "models/errors.h"
#include "models/time.h"

namespace spinaxis {

EnvironmentReport MakeEnvironmentReport(const std::string& flight_yaml, double step_s) {
  if (!(step_s > 0.0) || !std::isfinite(step_s)) {
    throw InputError("env report: --step-s must be a positive number of seconds");
  }
  const FlightConfig config = LoadFlightConfig(flight_yaml);
  const Environment env(config);
  EnvironmentReport r;
  r.flight_name = config.name;
  r.config_path = flight_yaml;
  r.launch_epoch_utc = FormatIso8601Utc(config.launch_epoch);
  r.decimal_year = env.decimal_year();
  r.site_lat_deg = RadToDeg(config.site.lat_rad);
  r.site_lon_deg = RadToDeg(config.site.lon_rad);
  r.site_alt_m = config.site.alt_m;
  r.window_start_s = std::max(config.segments.window.start_s, env.trajectory().StartTime());
  r.window_end_s = std::min(config.segments.window.end_s, env.trajectory().EndTime());
  const int n = static_cast<int>(std::floor((r.window_end_s - r.window_start_s) / step_s + 1e-9));
  for (int i = 0; i <= n + 1; ++i) {
    double t = r.window_start_s + i * step_s;
    if (i == n + 1) {
      if (r.window_end_s - (r.window_start_s + n * step_s) < 1e-9) break;
      t = r.window_end_s;
    }
    const EnvironmentSample s = env.At(t);
    EnvironmentRow row;
    row.t_s = t;
    row.time_utc = FormatIso8601Utc(AddSeconds(config.launch_epoch, t), 2);
    row.lat_deg = RadToDeg(s.state.position.lat_rad);
    row.lon_deg = RadToDeg(s.state.position.lon_rad);
    row.alt_km = s.state.position.alt_m / 1000.0;
    row.speed_mps = s.state.velocity_N_mps.norm();
    row.field_total_mG = s.field_N_mG.norm();
    const ElAz field_dir = ElAzFromN(s.field_N_mG);
    row.field_el_deg = RadToDeg(field_dir.el_rad);
    row.field_az_deg = RadToDeg(field_dir.az_rad);
    const ElAz moon_dir = ElAzFromN(s.moon_N);
    row.moon_el_deg = RadToDeg(moon_dir.el_rad);
    row.moon_az_deg = RadToDeg(moon_dir.az_rad);
    const double c = std::clamp(s.field_N_mG.normalized().dot(s.moon_N), -1.0, 1.0);
    row.moon_field_angle_deg = RadToDeg(std::acos(c));
    if (i == 0) r.moon_illuminated_fraction = s.moon_illuminated_fraction;
    r.rows.push_back(row);
  }
  return r;
}

std::string EnvironmentReportText(const EnvironmentReport& r) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line,
                "Environment of %s (%s)\n  launch %s (decimal year %.4f), site %.4f N %.4f E "
                "%.0f m\n  window %.1f-%.1f s, Moon %.1f%% illuminated; IGRF-13, airless Moon "
                "seen from the rocket; directions in the launcher's NEU frame\n\n",
                r.flight_name.c_str(), r.config_path.c_str(), r.launch_epoch_utc.c_str(),
                r.decimal_year, r.site_lat_deg, r.site_lon_deg, r.site_alt_m, r.window_start_s,
                r.window_end_s, 100.0 * r.moon_illuminated_fraction);
  out += line;
  out +=
      "     t_s  time_utc                  alt_km  speed_mps  |H|_mG  H_el_deg  H_az_deg  "
      "M_el_deg  M_az_deg  H-M_deg\n";
  for (const EnvironmentRow& row : r.rows) {
    std::snprintf(line, sizeof line,
                  "%8.2f  %-24s %7.2f  %9.1f  %6.1f  %8.2f  %8.2f  %8.3f  %8.3f  %7.2f\n",
                  row.t_s, row.time_utc.c_str(), row.alt_km, row.speed_mps, row.field_total_mG,
                  row.field_el_deg, row.field_az_deg, row.moon_el_deg, row.moon_az_deg,
                  row.moon_field_angle_deg);
    out += line;
  }
  return out;
}

JsonValue EnvironmentReportJson(const EnvironmentReport& r) {
  JsonValue out = JsonValue::MakeObject();
  out.Set("flight", r.flight_name)
      .Set("config", r.config_path)
      .Set("launch_epoch_utc", r.launch_epoch_utc)
      .Set("decimal_year", r.decimal_year)
      .Set("site", JsonValue::MakeObject()
                       .Set("lat_deg", r.site_lat_deg)
                       .Set("lon_deg", r.site_lon_deg)
                       .Set("alt_m", r.site_alt_m))
      .Set("window_s", JsonValue::NumberArray({r.window_start_s, r.window_end_s}))
      .Set("moon_illuminated_fraction", r.moon_illuminated_fraction)
      .Set("frame", "launcher NEU (north, east, up); field IGRF-13; Moon topocentric, airless");
  JsonValue rows = JsonValue::MakeArray();
  for (const EnvironmentRow& row : r.rows) {
    rows.Push(JsonValue::MakeObject()
                  .Set("t_s", row.t_s)
                  .Set("time_utc", row.time_utc)
                  .Set("lat_deg", row.lat_deg)
                  .Set("lon_deg", row.lon_deg)
                  .Set("alt_km", row.alt_km)
                  .Set("speed_mps", row.speed_mps)
                  .Set("field_total_mG", row.field_total_mG)
                  .Set("field_el_deg", row.field_el_deg)
                  .Set("field_az_deg", row.field_az_deg)
                  .Set("moon_el_deg", row.moon_el_deg)
                  .Set("moon_az_deg", row.moon_az_deg)
                  .Set("moon_field_angle_deg", row.moon_field_angle_deg));
  }
  out.Set("rows", std::move(rows));
  return out;
}

}  // namespace spinaxis
