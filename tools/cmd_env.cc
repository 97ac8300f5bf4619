// \brief `spinaxis env field|moon|report`: the geomagnetic field and the Moon at a place and time,
// or along a flight's trajectory.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "estimator/environment_report.h"
#include "estimator/json.h"
#include "models/frames.h"
#include "models/geomagnetic_field.h"
#include "models/moon.h"
#include "models/time.h"
#include "tools/commands.h"

namespace spinaxis::cli {
namespace {

struct PointOptions {
  double lat_deg = NAN;  // geodetic latitude [deg]
  double lon_deg = NAN;  // longitude [deg], + east
  double alt_m = 0.0;    // height above the WGS84 ellipsoid [m]
  std::string time;      // ISO 8601 UTC
  double dut1_s = 0.0;   // UT1 - UTC [s]
};

void AddPointOptions(CLI::App* cmd, PointOptions* o) {
  cmd->add_option("--lat", o->lat_deg, "geodetic latitude [deg], + north")
      ->required()
      ->check(CLI::Range(-90.0, 90.0));
  cmd->add_option("--lon", o->lon_deg, "longitude [deg], + east")
      ->required()
      ->check(CLI::Range(-360.0, 360.0));
  cmd->add_option("--alt-m", o->alt_m, "height above the WGS84 ellipsoid [m]")
      ->default_val(0.0)
      ->check(CLI::Range(-1.0e4, 1.0e7));
  cmd->add_option("--time", o->time, "epoch, ISO 8601 UTC, e.g. 1973-04-16T11:06:00Z")->required();
}

Geodetic ToGeodetic(const PointOptions& o) {
  return Geodetic{DegToRad(o.lat_deg), DegToRad(o.lon_deg), o.alt_m};
}

int RunField(const PointOptions& o) {
  const UtcEpoch utc = ParseIso8601Utc(o.time);
  const double year = DecimalYear(utc);
  const Eigen::Vector3d field_N_nT = GeomagneticModel::Igrf13().FieldN_nT(ToGeodetic(o), year);
  const FieldElements e = FieldElementsFromN(field_N_nT);
  JsonValue out = JsonValue::MakeObject();
  out.Set("model", "IGRF-13")
      .Set("time_utc", FormatIso8601Utc(utc))
      .Set("decimal_year", year)
      .Set("lat_deg", o.lat_deg)
      .Set("lon_deg", o.lon_deg)
      .Set("alt_m", o.alt_m)
      .Set("north_nT", e.north_nT)
      .Set("east_nT", e.east_nT)
      .Set("down_nT", e.down_nT)
      .Set("horizontal_nT", e.horizontal_nT)
      .Set("total_nT", e.total_nT)
      .Set("total_mG", e.total_nT / kNanoteslaPerMilligauss)
      .Set("inclination_deg", RadToDeg(e.inclination_rad))
      .Set("declination_deg", RadToDeg(e.declination_rad));
  std::cout << out.Dump(2) << "\n";
  return 0;
}

int RunMoon(const PointOptions& o) {
  const UtcEpoch utc = ParseIso8601Utc(o.time);
  const MoonObservation m = ObserveMoon(utc, o.dut1_s, ToGeodetic(o));
  JsonValue out = JsonValue::MakeObject();
  out.Set("time_utc", FormatIso8601Utc(utc))
      .Set("lat_deg", o.lat_deg)
      .Set("lon_deg", o.lon_deg)
      .Set("alt_m", o.alt_m)
      .Set("dut1_s", o.dut1_s)
      .Set("azimuth_deg", RadToDeg(m.az_rad))
      .Set("elevation_deg", RadToDeg(m.el_rad))
      .Set("distance_km", m.distance_km)
      .Set("geocentric_distance_km", m.geocentric_distance_km)
      .Set("illuminated_fraction", m.illuminated_fraction)
      .Set("phase_angle_deg", RadToDeg(m.phase_angle_rad))
      .Set("refraction", "none (airless)");
  std::cout << out.Dump(2) << "\n";
  return 0;
}

}  // namespace

void AddEnvCommands(CLI::App& app, Action* action) {
  CLI::App* env = app.add_subcommand("env", "environment: geomagnetic field and Moon");
  env->require_subcommand(1);

  auto field_opts = std::make_shared<PointOptions>();
  CLI::App* field = env->add_subcommand("field", "IGRF-13 field at a point (JSON: N/E/D nT, F, I, D)");
  AddPointOptions(field, field_opts.get());
  field->callback([action, field_opts] { *action = [field_opts] { return RunField(*field_opts); }; });

  auto moon_opts = std::make_shared<PointOptions>();
  CLI::App* moon = env->add_subcommand("moon", "topocentric Moon at a point (JSON: az, el, distance, phase)");
  AddPointOptions(moon, moon_opts.get());
  moon->add_option("--dut1-s", moon_opts->dut1_s, "UT1 - UTC [s]")->default_val(0.0)->check(CLI::Range(-1.0, 1.0));
  moon->callback([action, moon_opts] { *action = [moon_opts] { return RunMoon(*moon_opts); }; });

  struct ReportOptions {
    std::string flight;
    double step_s = 10.0;
    bool json = false;
  };
  auto report_opts = std::make_shared<ReportOptions>();
  CLI::App* report = env->add_subcommand("report", "field and Moon along a flight's trajectory");
  report->add_option("flight", report_opts->flight, "flight YAML (e.g. configs/a09_209_1.yaml)")
      ->required();
  report->add_option("--step-s", report_opts->step_s, "table step [s]")
      ->default_val(10.0)
      ->check(CLI::Range(0.01, 3600.0));
  report->add_flag("--json", report_opts->json, "print JSON instead of the table");
  report->callback([action, report_opts] {
    *action = [report_opts] {
      const EnvironmentReport r = MakeEnvironmentReport(report_opts->flight, report_opts->step_s);
      std::cout << (report_opts->json ? EnvironmentReportJson(r).Dump(2) + "\n"
                                      : EnvironmentReportText(r));
      return 0;
    };
  });
}

}  // namespace spinaxis::cli
