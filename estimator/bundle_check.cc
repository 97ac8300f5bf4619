#include "estimator/bundle_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "estimator/bundle.h"
#include "estimator/flight_config.h"

namespace spinaxis {

namespace {

namespace fs = std::filesystem;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) {
    m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  return m;
}

bool Exists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

std::string Fmt(const char* format, double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, v);
  return buffer;
}

// Reads one CSV file into the report; returns the collected read.
CsvReadResult CheckCsv(BundleReport* /*report*/, const std::string& path, const CsvTableSpec& spec) {
  CsvReadResult r = ReadCsvCollect(path, spec, 50);
  return r;
}

void Merge(BundleReport* report, const CsvReadResult& r) {
  report->errors.insert(report->errors.end(), r.errors.begin(), r.errors.end());
  report->warnings.insert(report->warnings.end(), r.warnings.begin(), r.warnings.end());
  report->errors_not_listed += r.errors_not_listed;
}

void Warn(BundleReport* report, const std::string& file, const std::string& what) {
  report->warnings.push_back({file, 0, 0, "", what});
}

JsonValue IssueJson(const InputIssue& i) {
  JsonValue o = JsonValue::MakeObject();
  o.Set("file", i.file).Set("line", i.line).Set("column", i.column).Set("field", i.field);
  o.Set("message", i.message).Set("text", i.Format());
  return o;
}

JsonValue TimingJson(const SeriesTiming& t) {
  JsonValue o = JsonValue::MakeObject();
  o.Set("count", t.count)
      .Set("t_first_s", t.t_first_s)
      .Set("t_last_s", t.t_last_s)
      .Set("median_dt_s", t.median_dt_s)
      .Set("dt_robust_sigma_s", t.dt_robust_sigma_s)
      .Set("min_dt_s", t.min_dt_s)
      .Set("max_dt_s", t.max_dt_s)
      .Set("rate_hz", t.rate_hz)
      .Set("gap_count", t.gap_count)
      .Set("largest_gap_s", t.largest_gap_s)
      .Set("largest_gap_start_s", t.largest_gap_start_s);
  return o;
}

JsonValue NamedJson(const NamedSeriesSummary& s) {
  JsonValue o = JsonValue::MakeObject();
  o.Set("file", s.file).Set("channels", JsonValue::StringArray(s.channels)).Set("timing", TimingJson(s.timing));
  return o;
}

std::string TimingText(const SeriesTiming& t) {
  std::string s = std::to_string(t.count) + " samples, t = " + Fmt("%.6g", t.t_first_s) + " .. " +
                  Fmt("%.6g", t.t_last_s) + " s";
  if (t.count >= 2) {
    s += ", rate " + Fmt("%.6g", t.rate_hz) + " Hz (median dt " + Fmt("%.6g", t.median_dt_s * 1e3) +
         " ms, robust spread " + Fmt("%.3g", t.dt_robust_sigma_s * 1e3) + " ms, min " +
         Fmt("%.6g", t.min_dt_s * 1e3) + " ms, max " + Fmt("%.6g", t.max_dt_s * 1e3) + " ms)";
  }
  return s;
}

std::string GapText(const SeriesTiming& t) {
  if (t.gap_count == 0) return "no gaps (dt > 1.5 x median)";
  return std::to_string(t.gap_count) + " gaps (dt > 1.5 x median), largest " +
         Fmt("%.6g", t.largest_gap_s) + " s after t = " + Fmt("%.6g", t.largest_gap_start_s) + " s";
}

}  // namespace

SeriesTiming ComputeTiming(const std::vector<double>& t_s) {
  SeriesTiming out;
  out.count = t_s.size();
  if (t_s.empty()) return out;
  out.t_first_s = t_s.front();
  out.t_last_s = t_s.back();
  if (t_s.size() < 2) return out;
  std::vector<double> dt(t_s.size() - 1);
  for (size_t i = 0; i + 1 < t_s.size(); ++i) dt[i] = t_s[i + 1] - t_s[i];
  out.median_dt_s = Median(dt);
  std::vector<double> deviation(dt.size());
  for (size_t i = 0; i < dt.size(); ++i) deviation[i] = std::fabs(dt[i] - out.median_dt_s);
  out.dt_robust_sigma_s = 1.4826 * Median(deviation);
  out.min_dt_s = *std::min_element(dt.begin(), dt.end());
  out.max_dt_s = *std::max_element(dt.begin(), dt.end());
  out.rate_hz = out.median_dt_s > 0.0 ? 1.0 / out.median_dt_s : 0.0;
  for (size_t i = 0; i < dt.size(); ++i) {
    if (dt[i] > 1.5 * out.median_dt_s) {
      ++out.gap_count;
      if (dt[i] > out.largest_gap_s) {
        out.largest_gap_s = dt[i];
        out.largest_gap_start_s = t_s[i];
      }
    }
  }
  return out;
}

BundleReport CheckBundle(const std::string& dir) {
  BundleReport report;
  report.dir = dir;
  const std::string yaml_path = (fs::path(dir) / kFlightYamlName).string();

  // ---- flight.yaml (each section's first error); defaults where it could not be read. ----
  FlightConfig config;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    report.errors.push_back({dir, 0, 0, "", "not a folder; a flight bundle is a folder with flight.yaml"});
    return report;
  }
  if (!Exists(yaml_path)) {
    report.errors.push_back({yaml_path, 0, 0, "", "missing: a flight bundle needs flight.yaml"});
    config.base_dir = dir;
  } else {
    try {
      const std::string text = ReadTextFile(yaml_path);
      config = ParseFlightConfig(text, yaml_path, dir, &report.errors);
    } catch (const LocatedInputError& e) {
      report.errors.push_back(e.issue());
      config.base_dir = dir;
    }
  }
  if (!(config.magnetometer.telemetry_min_v < config.magnetometer.telemetry_max_v)) {
    config.magnetometer.telemetry_min_v = 0.0;
    config.magnetometer.telemetry_max_v = 5.0;
  }
  if (!(config.lunar_sensor.angle_min_rad < config.lunar_sensor.angle_max_rad)) {
    config.lunar_sensor.angle_min_rad = -kPi / 2;
    config.lunar_sensor.angle_max_rad = kPi / 2;
  }
  if (config.magnetometer.file.empty()) config.magnetometer.file = "magnetometer.csv";
  if (config.lunar_sensor.file.empty()) config.lunar_sensor.file = "lunar_sensor.csv";

  BundleSummary summary;
  summary.flight_name = config.name;
  summary.launch_epoch_utc = config.launch_epoch_text;

  // ---- Required files ----
  const std::string mag_path = config.ResolvePath(config.magnetometer.file);
  MagnetometerSamples mag;
  if (!Exists(mag_path)) {
    report.errors.push_back({mag_path, 0, 0, "", "missing required file (flight.yaml magnetometer.file)"});
  } else {
    CsvReadResult r = CheckCsv(&report, mag_path,
                               MagnetometerCsvSpec(config.magnetometer.telemetry_min_v,
                                                   config.magnetometer.telemetry_max_v));
    mag = MagnetometerFromTable(&r);
    Merge(&report, r);
  }
  const std::string lunar_path = config.ResolvePath(config.lunar_sensor.file);
  LunarReadouts lunar;
  if (!Exists(lunar_path)) {
    report.errors.push_back({lunar_path, 0, 0, "", "missing required file (flight.yaml lunar_sensor.file)"});
  } else {
    CsvReadResult r = CheckCsv(&report, lunar_path,
                               LunarSensorCsvSpec(config.lunar_sensor.angle_min_rad,
                                                  config.lunar_sensor.angle_max_rad));
    lunar = LunarReadoutsFromTable(&r);
    Merge(&report, r);
  }

  // ---- Optional files ----
  if (config.lunar_angles) {
    const std::string path = config.ResolvePath(config.lunar_angles->file);
    if (Exists(path)) {
      CsvReadResult r = CheckCsv(&report, path, LunarAnglesCsvSpec());
      summary.lunar_angles = LunarAnglesFromTable(&r).size();
      Merge(&report, r);
    } else {
      Warn(&report, path, "listed in flight.yaml (lunar_angles.file) but absent; no lunar angles will be used");
    }
  }
  const auto named = [&](const std::string& key, const std::string& file) -> std::optional<NamedSeriesSummary> {
    const std::string path = config.ResolvePath(file);
    if (!Exists(path)) {
      Warn(&report, path, "listed in flight.yaml (" + key + ".file) but absent");
      return std::nullopt;
    }
    CsvReadResult r = CheckCsv(&report, path, NamedSeriesCsvSpec());
    const NamedSeries s = NamedSeriesFromTable(&r);
    Merge(&report, r);
    return NamedSeriesSummary{file, s.names, ComputeTiming(s.t_s)};
  };
  if (config.photometers) {
    summary.photometer = named("photometers", config.photometers->file);
    if (summary.photometer) {
      for (const auto& name : summary.photometer->channels) {
        bool mounted = false;
        for (const auto& p : config.instruments.photometers) mounted = mounted || p.name == name;
        if (!mounted) {
          Warn(&report, config.ResolvePath(config.photometers->file),
               "channel '" + name + "' has no mounting under instruments.photometers");
        }
      }
    }
  }
  if (config.gyro) summary.gyro = named("gyro", config.gyro->file);
  if (config.trajectory.source == TrajectoryConfig::Source::kFile && !config.trajectory.file.empty()) {
    summary.trajectory_source = "file";
    const std::string path = config.ResolvePath(config.trajectory.file);
    if (!Exists(path)) {
      report.errors.push_back({path, 0, 0, "", "missing required file (flight.yaml trajectory.file)"});
    } else {
      CsvReadResult r = CheckCsv(&report, path, TrajectoryCsvSpec());
      std::vector<double> t;
      for (const auto& s : TrajectoryFromTable(&r)) t.push_back(s.t_s);
      summary.trajectory = ComputeTiming(t);
      Merge(&report, r);
    }
  } else {
    summary.trajectory_source = "ballistic";
    const std::string path = (fs::path(dir) / "trajectory.csv").string();
    if (Exists(path)) {
      Warn(&report, path, "ignored: flight.yaml says trajectory.source: ballistic");
    }
  }
  const std::string truth_path = (fs::path(dir) / kTruthCsvName).string();
  if (Exists(truth_path)) {
    CsvReadResult r = CheckCsv(&report, truth_path, TruthCsvSpec());
    summary.truth_samples = TruthFromTable(&r).size();
    Merge(&report, r);
  }

  if (!report.valid()) return report;

  // ---- Summary and cross-file warnings (valid bundles only) ----
  const MagnetometerConfig& mc = config.magnetometer;
  summary.magnetometer_file = mc.file;
  summary.configured_rate_hz = mc.sample_rate_hz;
  summary.telemetry_min_v = mc.telemetry_min_v;
  summary.telemetry_max_v = mc.telemetry_max_v;
  const auto& volts = mc.vendor_calibration.volts;
  summary.vendor_min_v = volts.empty() ? mc.telemetry_min_v : *std::min_element(volts.begin(), volts.end());
  summary.vendor_max_v = volts.empty() ? mc.telemetry_max_v : *std::max_element(volts.begin(), volts.end());
  summary.magnetometer = ComputeTiming(mag.t_s);
  const std::vector<std::pair<std::string, const std::vector<double>*>> channels = {
      {"x_v", &mag.x_v}, {"y_v", &mag.y_v}, {"z_v", &mag.z_v}};
  for (const auto& [name, values] : channels) {
    ChannelSummary c;
    c.name = name;
    c.min_v = values->empty() ? 0.0 : *std::min_element(values->begin(), values->end());
    c.max_v = values->empty() ? 0.0 : *std::max_element(values->begin(), values->end());
    for (double v : *values) {
      const bool edge = v <= mc.telemetry_min_v || v >= mc.telemetry_max_v;
      const bool outside = v < summary.vendor_min_v || v > summary.vendor_max_v;
      c.at_telemetry_edge += edge ? 1 : 0;
      c.outside_vendor_table += outside ? 1 : 0;
      c.flagged += (edge || outside) ? 1 : 0;
    }
    summary.channels.push_back(c);
  }
  if (summary.magnetometer.rate_hz > 0.0 &&
      std::fabs(summary.magnetometer.rate_hz / mc.sample_rate_hz - 1.0) > 0.01) {
    Warn(&report, mag_path,
         "measured rate " + Fmt("%.6g", summary.magnetometer.rate_hz) +
             " Hz differs by more than 1% from magnetometer.sample_rate_hz = " +
             Fmt("%.6g", mc.sample_rate_hz) + " Hz");
  }
  summary.lunar_sensor_file = config.lunar_sensor.file;
  summary.lunar_readouts = lunar.size();
  summary.lunar_readouts_with_angle = lunar.CountWithAngle();
  summary.lunar_timing = ComputeTiming(lunar.t_s);
  if (!mag.t_s.empty() && !lunar.t_s.empty() &&
      (lunar.t_s.front() < mag.t_s.front() || lunar.t_s.back() > mag.t_s.back())) {
    Warn(&report, lunar_path, "some readouts lie outside the magnetometer's time span");
  }
  if (!mag.t_s.empty() && (config.segments.window.start_s < mag.t_s.front() ||
                           config.segments.window.end_s > mag.t_s.back())) {
    Warn(&report, yaml_path,
         "segments.window_s [" + Fmt("%.6g", config.segments.window.start_s) + ", " +
             Fmt("%.6g", config.segments.window.end_s) + "] s extends beyond the magnetometer data [" +
             Fmt("%.6g", mag.t_s.front()) + ", " + Fmt("%.6g", mag.t_s.back()) + "] s");
  }
  report.summary = summary;
  return report;
}

std::string FormatBundleReportText(const BundleReport& r) {
  std::string out = "bundle: " + r.dir + "\n";
  if (r.summary && !r.summary->flight_name.empty()) out += "flight: " + r.summary->flight_name + "\n";
  const size_t n_errors = r.errors.size() + r.errors_not_listed;
  out += r.valid() ? std::string("status: valid\n")
                   : "status: INVALID (" + std::to_string(n_errors) + (n_errors == 1 ? " error" : " errors") + ")\n";
  if (!r.errors.empty()) {
    out += "errors:\n";
    for (const auto& e : r.errors) out += "  " + e.Format() + "\n";
    if (r.errors_not_listed > 0) {
      out += "  ... and " + std::to_string(r.errors_not_listed) + " more errors (at most 50 listed per file)\n";
    }
  }
  if (!r.warnings.empty()) {
    out += "warnings:\n";
    for (const auto& w : r.warnings) out += "  " + w.Format() + "\n";
  }
  if (!r.summary) return out;
  const BundleSummary& s = *r.summary;
  if (!s.launch_epoch_utc.empty()) out += "launch: " + s.launch_epoch_utc + "\n";
  out += "magnetometer (" + s.magnetometer_file + "): " + TimingText(s.magnetometer) + "; configured " +
         Fmt("%.6g", s.configured_rate_hz) + " Hz\n";
  out += "  " + GapText(s.magnetometer) + "\n";
  for (const auto& c : s.channels) {
    out += "  " + c.name + ": " + Fmt("%.6g", c.min_v) + " .. " + Fmt("%.6g", c.max_v) + " V; " +
           std::to_string(c.at_telemetry_edge) + " at the telemetry edges [" + Fmt("%.6g", s.telemetry_min_v) +
           ", " + Fmt("%.6g", s.telemetry_max_v) + "] V, " + std::to_string(c.outside_vendor_table) +
           " outside the vendor table [" + Fmt("%.6g", s.vendor_min_v) + ", " + Fmt("%.6g", s.vendor_max_v) +
           "] V, " + std::to_string(c.flagged) + " flagged\n";
  }
  out += "lunar sensor (" + s.lunar_sensor_file + "): " + std::to_string(s.lunar_readouts) + " readouts, " +
         std::to_string(s.lunar_readouts_with_angle) + " with angles";
  if (s.lunar_readouts > 0) {
    out += ", t = " + Fmt("%.6g", s.lunar_timing.t_first_s) + " .. " + Fmt("%.6g", s.lunar_timing.t_last_s) + " s";
  }
  if (s.lunar_timing.count >= 2) out += ", median interval " + Fmt("%.6g", s.lunar_timing.median_dt_s) + " s";
  out += "\n";
  out += "lunar angles: " + (s.lunar_angles ? std::to_string(*s.lunar_angles) : std::string("none")) + "\n";
  const auto named = [&](const char* label, const std::optional<NamedSeriesSummary>& n) {
    if (!n) {
      out += std::string(label) + ": none\n";
      return;
    }
    std::string names;
    for (const auto& c : n->channels) names += (names.empty() ? "" : ", ") + c;
    out += std::string(label) + " (" + n->file + "): " + std::to_string(n->channels.size()) + " channels (" +
           names + "), " + TimingText(n->timing) + "\n";
  };
  named("photometers", s.photometer);
  named("gyro", s.gyro);
  out += "trajectory: " + s.trajectory_source;
  if (s.trajectory) out += ", " + TimingText(*s.trajectory);
  out += "\n";
  out += "truth: " + (s.truth_samples ? std::to_string(*s.truth_samples) + " samples" : std::string("none")) + "\n";
  return out;
}

JsonValue BundleReportJson(const BundleReport& r) {
  JsonValue out = JsonValue::MakeObject();
  out.Set("bundle", r.dir).Set("valid", r.valid());
  JsonValue errors = JsonValue::MakeArray();
  for (const auto& e : r.errors) errors.Push(IssueJson(e));
  JsonValue warnings = JsonValue::MakeArray();
  for (const auto& w : r.warnings) warnings.Push(IssueJson(w));
  out.Set("errors", errors).Set("errors_not_listed", r.errors_not_listed).Set("warnings", warnings);
  if (!r.summary) {
    out.Set("summary", JsonValue());
    return out;
  }
  const BundleSummary& s = *r.summary;
  JsonValue summary = JsonValue::MakeObject();
  summary.Set("flight", s.flight_name).Set("launch_epoch_utc", s.launch_epoch_utc);
  JsonValue mag = JsonValue::MakeObject();
  mag.Set("file", s.magnetometer_file)
      .Set("configured_rate_hz", s.configured_rate_hz)
      .Set("telemetry_range_v", JsonValue::NumberArray({s.telemetry_min_v, s.telemetry_max_v}))
      .Set("vendor_table_range_v", JsonValue::NumberArray({s.vendor_min_v, s.vendor_max_v}))
      .Set("timing", TimingJson(s.magnetometer));
  JsonValue channels = JsonValue::MakeArray();
  for (const auto& c : s.channels) {
    JsonValue o = JsonValue::MakeObject();
    o.Set("name", c.name)
        .Set("min_v", c.min_v)
        .Set("max_v", c.max_v)
        .Set("at_telemetry_edge", c.at_telemetry_edge)
        .Set("outside_vendor_table", c.outside_vendor_table)
        .Set("flagged", c.flagged);
    channels.Push(o);
  }
  mag.Set("channels", channels);
  summary.Set("magnetometer", mag);
  JsonValue lunar = JsonValue::MakeObject();
  lunar.Set("file", s.lunar_sensor_file)
      .Set("readouts", s.lunar_readouts)
      .Set("with_angle", s.lunar_readouts_with_angle)
      .Set("timing", TimingJson(s.lunar_timing));
  summary.Set("lunar_sensor", lunar);
  summary.Set("lunar_angles", s.lunar_angles ? JsonValue(*s.lunar_angles) : JsonValue());
  summary.Set("photometers", s.photometer ? NamedJson(*s.photometer) : JsonValue());
  summary.Set("gyro", s.gyro ? NamedJson(*s.gyro) : JsonValue());
  JsonValue traj = JsonValue::MakeObject();
  traj.Set("source", s.trajectory_source).Set("timing", s.trajectory ? TimingJson(*s.trajectory) : JsonValue());
  summary.Set("trajectory", traj);
  summary.Set("truth_samples", s.truth_samples ? JsonValue(*s.truth_samples) : JsonValue());
  out.Set("summary", summary);
  return out;
}

}  // namespace spinaxis
