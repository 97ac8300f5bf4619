#include "estimator/flight_config.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <sstream>

#include "estimator/json.h"
#include "estimator/yaml_util.h"

namespace spinaxis {

namespace {

std::string Num(double v) {
  if (std::isfinite(v)) return FormatRoundTrip(v);
  return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
}

// Ranges shared by the loader (with lines) and FlightConfig::Check (without).
const NumberRule kLatitudeDeg = NumberRule::Closed(-90.0, 90.0);
const NumberRule kLongitudeDeg = NumberRule::Closed(-180.0, 360.0);
const NumberRule kSiteAltitudeM = NumberRule::Closed(-1000.0, 10000.0);
const NumberRule kLambdaDeg = NumberRule::Closed(0.0, 180.0);
const NumberRule kMuDeg = NumberRule::Closed(-360.0, 360.0);
const NumberRule kDut1S = NumberRule::Closed(-0.9, 0.9);
const NumberRule kLunarAngleDeg = NumberRule::Closed(-90.0, 90.0);
const NumberRule kTimeS = NumberRule::Any();

// A name usable as a CSV column: non-empty, no separators or quotes, not the time column.
void CheckChannelName(const YamlNode& where, const std::string& name) {
  if (name.empty() || name == "t" || name.find_first_of(",\"\r\n \t") != std::string::npos) {
    where.Fail("'" + name +
               "' cannot be a channel name (it must match a CSV column: no commas, quotes or "
               "spaces, and not 't')");
  }
}

Mounting ParseMounting(const YamlNode& n) {
  n.CheckKeys({"lambda_deg", "mu_deg"});
  Mounting m;
  m.lambda_rad = DegToRad(n.Number("lambda_deg", kLambdaDeg));
  m.mu_rad = DegToRad(n.Number("mu_deg", kMuDeg));
  return m;
}

std::vector<NamedMounting> ParseNamedMountings(const YamlNode& n) {
  std::vector<NamedMounting> out;
  if (n.IsNull()) return out;  // "probes:" with nothing
  const auto entries = n.Entries();
  std::vector<std::string> names;
  for (const auto& e : entries) names.push_back(e.first);
  n.CheckKeys(names);  // rejects duplicate names
  for (const auto& [name, child] : entries) {
    CheckChannelName(child, name);
    out.push_back({name, ParseMounting(child)});
  }
  return out;
}

TimeInterval ParseInterval(const YamlNode& n) {
  const auto [lo, hi] = n.AsInterval(kTimeS);
  return {lo, hi};
}

std::string ParseFileName(const YamlNode& n) {
  const std::string s = n.AsString();
  if (s.find('\n') != std::string::npos) n.Fail("a file name cannot contain a line break");
  return s;
}

void ParseSite(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"latitude_deg", "longitude_deg", "altitude_m"});
  c.site.lat_rad = DegToRad(n.Number("latitude_deg", kLatitudeDeg));
  c.site.lon_rad = DegToRad(n.Number("longitude_deg", kLongitudeDeg));
  c.site.alt_m = n.Number("altitude_m", kSiteAltitudeM);
}

void ParseTrajectory(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"source", "file", "launch_elevation_deg", "launch_azimuth_deg",
               "burnout_velocity_mps", "apogee_m", "end_time_s"});
  const YamlNode source = n.Get("source");
  const std::string s = source.AsString();
  if (s == "file") {
    n.CheckKeys({"source", "file"});
    c.trajectory.source = TrajectoryConfig::Source::kFile;
    c.trajectory.file = ParseFileName(n.Get("file"));
  } else if (s == "ballistic") {
    n.CheckKeys({"source", "launch_elevation_deg", "launch_azimuth_deg", "burnout_velocity_mps",
                 "apogee_m", "end_time_s"});
    c.trajectory.source = TrajectoryConfig::Source::kBallistic;
    BallisticParams& b = c.trajectory.ballistic;
    b.launch_elevation_rad = DegToRad(
        n.Number("launch_elevation_deg", {0.0, 90.0, true, false}));
    b.launch_azimuth_rad = DegToRad(n.Number("launch_azimuth_deg", kMuDeg));
    b.burnout_velocity_mps = n.Number("burnout_velocity_mps", NumberRule::Positive());
    b.apogee_m = n.Number("apogee_m", NumberRule::Positive());
    b.end_time_s = n.NumberOr("end_time_s", b.end_time_s, NumberRule::Positive());
    try {
      b.Check();
    } catch (const InputError& e) {
      n.Fail(e.what());
    }
  } else {
    source.Fail("expected 'ballistic' or 'file', got '" + s + "'");
  }
}

void ParseInstruments(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"magnetometer_x", "magnetometer_y", "magnetometer_z", "lunar_sensor",
               "photometers", "motor", "probes"});
  InstrumentsConfig& in = c.instruments;
  in.magnetometer_x = ParseMounting(n.Get("magnetometer_x"));
  in.magnetometer_y = ParseMounting(n.Get("magnetometer_y"));
  in.magnetometer_z = ParseMounting(n.Get("magnetometer_z"));
  in.lunar_sensor = ParseMounting(n.Get("lunar_sensor"));
  if (auto p = n.Find("photometers")) in.photometers = ParseNamedMountings(*p);
  if (auto m = n.Find("motor")) in.motor = ParseMounting(*m);
  if (auto p = n.Find("probes")) in.probes = ParseNamedMountings(*p);
}

void ParseMagnetometer(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"file", "sample_rate_hz", "telemetry_range_v", "vendor_calibration",
               "motor_interference"});
  MagnetometerConfig& m = c.magnetometer;
  if (auto f = n.Find("file")) m.file = ParseFileName(*f);
  m.sample_rate_hz = n.Number("sample_rate_hz", NumberRule::Positive());
  if (auto r = n.Find("telemetry_range_v")) {
    std::tie(m.telemetry_min_v, m.telemetry_max_v) = r->AsInterval();
  }
  const YamlNode cal = n.Get("vendor_calibration");
  cal.CheckKeys({"field_mG", "volts"});
  const YamlNode field = cal.Get("field_mG");
  const YamlNode volts = cal.Get("volts");
  m.vendor_calibration.field_mG = field.AsNumbers(NumberRule::Any(), 2);
  m.vendor_calibration.volts = volts.AsNumbers(NumberRule::Any(), 2);
  const auto& f = m.vendor_calibration.field_mG;
  const auto& v = m.vendor_calibration.volts;
  if (v.size() != f.size()) {
    volts.Fail("has " + std::to_string(v.size()) + " values but field_mG has " +
               std::to_string(f.size()) + "; the table needs one voltage per field value");
  }
  const auto field_items = field.Items();
  const auto volt_items = volts.Items();
  for (size_t i = 1; i < f.size(); ++i) {
    if (!(f[i] > f[i - 1])) {
      field_items[i].Fail("field values must be strictly increasing: " + Num(f[i]) + " mG after " +
                          Num(f[i - 1]) + " mG");
    }
    if (!(v[i] > v[i - 1])) {
      volt_items[i].Fail("voltages must increase with the field: " + Num(v[i]) + " V after " +
                         Num(v[i - 1]) + " V");
    }
  }
  if (auto mi = n.Find("motor_interference")) {
    mi->CheckKeys({"frequency_hz", "amplitude_mG"});
    MotorInterferenceConfig motor;
    motor.frequency_hz = mi->Number("frequency_hz", NumberRule::Positive());
    const auto a = mi->Get("amplitude_mG").AsNumbers(NumberRule::NonNegative(), 3, 3);
    motor.amplitude_mG = Eigen::Vector3d(a[0], a[1], a[2]);
    m.motor_interference = motor;
  }
}

// `launch` is null when the launch epoch could not be read (collecting mode).
void ParseLunarSensor(const YamlNode& n, FlightConfig& c, const UtcEpoch* launch) {
  n.CheckKeys({"file", "angle_range_deg", "resolution_deg", "accuracy_deg", "reference_readouts",
               "reference_accuracy_deg"});
  LunarSensorConfig& l = c.lunar_sensor;
  if (auto f = n.Find("file")) l.file = ParseFileName(*f);
  const auto [lo, hi] = n.Get("angle_range_deg").AsInterval(kLunarAngleDeg);
  l.angle_min_rad = DegToRad(lo);
  l.angle_max_rad = DegToRad(hi);
  l.resolution_rad = DegToRad(n.Number("resolution_deg", NumberRule::Positive()));
  l.accuracy_rad = DegToRad(n.Number("accuracy_deg", NumberRule::Positive()));
  l.reference_readouts.clear();
  if (auto refs = n.Find("reference_readouts")) {
    for (const YamlNode& item : refs->Items(1)) {
      item.CheckKeys({"gmt", "t_s", "angle_deg"});
      LunarReferenceReadout r;
      const bool has_gmt = item.Has("gmt"), has_t = item.Has("t_s");
      if (has_gmt == has_t) {
        item.Fail("give exactly one of 'gmt' (report notation, e.g. \"11 hrs. 10 min. 18.02 sec.\") "
                  "or 't_s' (seconds after launch)");
      }
      if (has_gmt) {
        const YamlNode g = item.Get("gmt");
        r.gmt = g.AsString();
        if (launch != nullptr) {
          try {
            r.t_s = SecondsAfterLaunchFromGmt(*launch, r.gmt);
          } catch (const InputError& e) {
            g.Fail(std::string("not a GMT time in the report's notation: ") + e.what());
          }
        }
      } else {
        r.t_s = item.Number("t_s", kTimeS);
      }
      r.angle_rad = DegToRad(item.Number("angle_deg", NumberRule::Closed(lo, hi)));
      if (!l.reference_readouts.empty() && (launch != nullptr || !has_gmt) &&
          !(r.t_s > l.reference_readouts.back().t_s)) {
        item.Fail("reference readouts must be in strictly increasing time: " + Num(r.t_s) +
                  " s after launch is not after " + Num(l.reference_readouts.back().t_s) + " s");
      }
      l.reference_readouts.push_back(r);
    }
    l.reference_accuracy_rad = DegToRad(n.Number("reference_accuracy_deg", NumberRule::Positive()));
  } else {
    l.reference_accuracy_rad =
        DegToRad(n.NumberOr("reference_accuracy_deg", RadToDeg(l.accuracy_rad), NumberRule::Positive()));
  }
}

void ParsePhotometers(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"file", "window_s"});
  PhotometersConfig p;
  if (auto f = n.Find("file")) p.file = ParseFileName(*f);
  if (auto w = n.Find("window_s")) p.window = ParseInterval(*w);
  c.photometers = p;
}

const NumberRule kGyroAngleDeg = NumberRule::Closed(-360.0, 360.0);
const NumberRule kInitialAngleDeg = NumberRule::Closed(-36000.0, 36000.0);

// Runs a model Check() and turns its InputError into a located error at `where`.
template <typename F>
void CheckAt(const YamlNode& where, F&& check) {
  try {
    check();
  } catch (const LocatedInputError&) {
    throw;
  } catch (const InputError& e) {
    where.Fail(e.what());
  }
}

int ParseSense(const YamlNode& channel) {
  const auto s = channel.Find("sense");
  if (!s) return +1;
  const std::int64_t v = s->AsInteger(NumberRule::Closed(-1, 1));
  if (v == 0) s->Fail("expected +1 (reading increases with the angle) or -1, got 0");
  return static_cast<int>(v);
}

void ParseMarsChannel(const YamlNode& n, MarsChannelParams* p) {
  n.CheckKeys({"degrees_per_span", "bias_v", "sense", "span_v", "initial_angle_deg"});
  p->rad_per_span = DegToRad(n.Number("degrees_per_span", NumberRule{0.0, 3600.0, true, false}));
  if (auto r = n.Find("span_v")) std::tie(p->min_V, p->max_V) = r->AsInterval();
  const YamlNode bias = n.Get("bias_v");
  p->bias_V = bias.AsNumber();
  if (!(p->bias_V >= p->min_V && p->bias_V < p->max_V)) {
    bias.Fail("the bias voltage " + Num(p->bias_V) + " V must lie in the span [" + Num(p->min_V) + ", " +
              Num(p->max_V) + ") V");
  }
  p->sense = ParseSense(n);
  p->initial_angle_rad = DegToRad(n.NumberOr("initial_angle_deg", 0.0, kInitialAngleDeg));
  CheckAt(n, [&] { p->Check(); });
}

void ParseMidasChannel(const YamlNode& n, MidasChannelParams* p) {
  n.CheckKeys({"sense", "initial_angle_deg"});
  p->sense = ParseSense(n);
  p->initial_angle_rad = DegToRad(n.NumberOr("initial_angle_deg", 0.0, kInitialAngleDeg));
  CheckAt(n, [&] { p->Check(); });
}

CalibrationTable ParseCalibrationTable(const YamlNode& n) {
  n.CheckKeys({"angle_deg", "volts"});
  CalibrationTable t;
  const YamlNode angles = n.Get("angle_deg");
  const YamlNode volts = n.Get("volts");
  for (double a : angles.AsNumbers(kGyroAngleDeg, 2)) t.angle_rad.push_back(DegToRad(a));
  t.volts_V = volts.AsNumbers(NumberRule::Any(), 2);
  if (t.volts_V.size() != t.angle_rad.size()) {
    volts.Fail("has " + std::to_string(t.volts_V.size()) + " values but angle_deg has " +
               std::to_string(t.angle_rad.size()) + "; the table needs one voltage per angle");
  }
  CheckAt(n, [&] { t.Check(n.key_path()); });
  return t;
}

// `trajectory_ok`: the trajectory section was read (its launch direction is the default).
void ParseGyro(const YamlNode& n, FlightConfig& c, bool trajectory_ok) {
  n.CheckKeys({"file", "platform", "sample_rate_hz", "reference", "channels", "acs_model", "tables",
               "coarse_accuracy_deg", "fine_edge_margin_v"});
  GyroConfig g;
  if (auto f = n.Find("file")) g.file = ParseFileName(*f);
  const YamlNode platform = n.Get("platform");
  const std::string name = platform.AsString();
  if (name == "mars") {
    g.platform = GyroPlatform::kMars;
    n.CheckKeys({"file", "platform", "sample_rate_hz", "reference", "channels"});
  } else if (name == "midas") {
    g.platform = GyroPlatform::kMidas;
    n.CheckKeys({"file", "platform", "sample_rate_hz", "reference", "channels"});
  } else if (name == "acs") {
    g.platform = GyroPlatform::kAcs;
    n.CheckKeys({"file", "platform", "sample_rate_hz", "reference", "acs_model", "tables",
                 "coarse_accuracy_deg", "fine_edge_margin_v"});
  } else {
    platform.Fail("expected 'mars', 'midas' or 'acs', got '" + name + "'");
  }
  g.sample_rate_hz = n.Number("sample_rate_hz", NumberRule::Positive());

  // References: launch direction from the ballistic trajectory unless given here.
  const std::optional<YamlNode> ref = n.Find("reference");
  const bool ballistic = c.trajectory.source == TrajectoryConfig::Source::kBallistic;
  const bool have_el = ref && ref->Has("launch_elevation_deg");
  const bool have_az = ref && ref->Has("launch_azimuth_deg");
  if (ref) {
    ref->CheckKeys({"launch_elevation_deg", "launch_azimuth_deg", "notch_angle_deg", "rail_angle_deg",
                    "tdc_from_rail_deg"});
  }
  if ((!have_el || !have_az) && trajectory_ok && !ballistic) {
    (ref ? *ref : n).Fail(std::string("missing ") + (have_el ? "launch_azimuth_deg" : "launch_elevation_deg") +
                          ": with trajectory.source: file the launch direction of the gyro platform must be "
                          "given under gyro.reference (launch_elevation_deg, launch_azimuth_deg)");
  }
  GyroReference& r = g.reference;
  r.launch_el_rad = have_el ? DegToRad(ref->Number("launch_elevation_deg", NumberRule::Closed(-90.0, 90.0)))
                            : c.trajectory.ballistic.launch_elevation_rad;
  r.launch_az_rad = have_az ? DegToRad(ref->Number("launch_azimuth_deg", kGyroAngleDeg))
                            : c.trajectory.ballistic.launch_azimuth_rad;
  if (ref) {
    r.notch_angle_rad = DegToRad(ref->NumberOr("notch_angle_deg", 180.0, kGyroAngleDeg));
    r.rail_angle_rad = DegToRad(ref->NumberOr("rail_angle_deg", 0.0, kGyroAngleDeg));
    r.tdc_from_rail_rad = DegToRad(ref->NumberOr("tdc_from_rail_deg", 0.0, kGyroAngleDeg));
  }

  if (g.platform == GyroPlatform::kMars) {
    const YamlNode ch = n.Get("channels");
    ch.CheckKeys({"roll", "pitch", "yaw"});
    ParseMarsChannel(ch.Get("roll"), &g.mars.roll);
    ParseMarsChannel(ch.Get("pitch"), &g.mars.pitch);
    ParseMarsChannel(ch.Get("yaw"), &g.mars.yaw);
  } else if (g.platform == GyroPlatform::kMidas) {
    if (auto ch = n.Find("channels")) {
      if (!ch->IsNull()) {
        ch->CheckKeys({"roll", "pitch", "yaw"});
        if (auto x = ch->Find("roll")) ParseMidasChannel(*x, &g.midas.roll);
        if (auto x = ch->Find("pitch")) ParseMidasChannel(*x, &g.midas.pitch);
        if (auto x = ch->Find("yaw")) ParseMidasChannel(*x, &g.midas.yaw);
      }
    }
  } else {
    const YamlNode model = n.Get("acs_model");
    AcsModel m = AcsModel::k10370;
    CheckAt(model, [&] {
      try {
        m = AcsModelFromString(model.AsString());
      } catch (const InputError&) {
        throw InputError("expected 10370, 10380 or 10390, got '" + model.AsString() + "'");
      }
    });
    g.acs = AcsParams::Default(m);
    if (auto t = n.Find("tables")) {
      const bool fine = m != AcsModel::k10390;
      if (fine) {
        t->CheckKeys({"roll", "pitch_coarse", "pitch_fine", "yaw_coarse", "yaw_fine"});
      } else {
        t->CheckKeys({"roll", "pitch_coarse", "yaw_coarse"});  // 10390: no fine channels
      }
      if (auto x = t->Find("roll")) g.acs.roll = ParseCalibrationTable(*x);
      if (auto x = t->Find("pitch_coarse")) g.acs.pitch_coarse = ParseCalibrationTable(*x);
      if (auto x = t->Find("yaw_coarse")) g.acs.yaw_coarse = ParseCalibrationTable(*x);
      if (fine) {
        if (auto x = t->Find("pitch_fine")) g.acs.pitch_fine = ParseCalibrationTable(*x);
        if (auto x = t->Find("yaw_fine")) g.acs.yaw_fine = ParseCalibrationTable(*x);
      }
      CheckAt(*t, [&] { g.acs.Check(); });  // slopes against Table 2
    }
    g.acs.coarse_accuracy_rad =
        DegToRad(n.NumberOr("coarse_accuracy_deg", RadToDeg(g.acs.coarse_accuracy_rad), NumberRule{0.0, 90.0, true, false}));
    g.acs.fine_edge_margin_V = n.NumberOr("fine_edge_margin_v", g.acs.fine_edge_margin_V, NumberRule::NonNegative());
  }
  CheckAt(n, [&] { g.Check(); });
  c.gyro = g;
}

void ParseSegments(const YamlNode& n, FlightConfig& c) {
  n.CheckKeys({"window_s", "boundaries_s", "bias_windows_s"});
  SegmentsConfig& s = c.segments;
  s.window = ParseInterval(n.Get("window_s"));
  s.boundaries_s.clear();
  s.bias_windows.clear();
  if (auto b = n.Find("boundaries_s")) {
    const auto items = b->Items();
    for (size_t i = 0; i < items.size(); ++i) {
      const double t = items[i].AsNumber(
          NumberRule{s.window.start_s, s.window.end_s, true, true});
      if (!s.boundaries_s.empty() && !(t > s.boundaries_s.back())) {
        items[i].Fail("boundaries must be strictly increasing: " + Num(t) + " s after " +
                      Num(s.boundaries_s.back()) + " s");
      }
      s.boundaries_s.push_back(t);
    }
  }
  if (auto b = n.Find("bias_windows_s")) {
    for (const YamlNode& item : b->Items()) s.bias_windows.push_back(ParseInterval(item));
  }
}

void ParseTopLevel(const YamlNode& root, FlightConfig& c, std::vector<InputIssue>* errors) {
  // Run one section; in collecting mode record its first error and carry on.
  const auto section = [&](const std::function<void()>& parse) {
    if (errors == nullptr) {
      parse();
      return;
    }
    try {
      parse();
    } catch (const LocatedInputError& e) {
      errors->push_back(e.issue());
    }
  };
  section([&] { root.CheckKeys(FlightConfigTopLevelKeys()); });
  section([&] { c.name = root.String("name"); });
  section([&] { c.description = root.StringOr("description", ""); });
  bool have_epoch = false;
  section([&] {
    const YamlNode e = root.Get("launch_epoch_utc");
    c.launch_epoch_text = e.AsString();
    try {
      c.launch_epoch = ParseIso8601Utc(c.launch_epoch_text);
    } catch (const InputError& error) {
      e.Fail(std::string("expected an ISO 8601 UTC time like \"1973-04-16T11:04:40Z\": ") +
             error.what());
    }
    have_epoch = true;
  });
  section([&] { c.dut1_s = root.NumberOr("dut1_s", 0.0, kDut1S); });
  section([&] { ParseSite(root.Get("site"), c); });
  bool have_trajectory = false;
  section([&] {
    ParseTrajectory(root.Get("trajectory"), c);
    have_trajectory = true;
  });
  section([&] { ParseInstruments(root.Get("instruments"), c); });
  section([&] { ParseMagnetometer(root.Get("magnetometer"), c); });
  section([&] { ParseLunarSensor(root.Get("lunar_sensor"), c, have_epoch ? &c.launch_epoch : nullptr); });
  section([&] {
    if (auto p = root.Find("photometers")) ParsePhotometers(*p, c);
  });
  section([&] {
    if (auto l = root.Find("lunar_angles")) {
      l->CheckKeys({"file"});
      LunarAnglesConfig la;
      if (auto f = l->Find("file")) la.file = ParseFileName(*f);
      c.lunar_angles = la;
    }
  });
  section([&] {
    if (auto g = root.Find("gyro")) ParseGyro(*g, c, have_trajectory);
  });
  section([&] { ParseSegments(root.Get("segments"), c); });
  // Cross-section rule: photometer names are CSV columns, so they must differ from each other
  // (Entries() already rejects duplicate keys via yaml-cpp's map semantics; CheckKeys is per map).
}

// ---- Check() helpers ----

void Require(bool ok, const std::string& path, const std::string& what) {
  if (!ok) throw InputError("flight config: " + path + ": " + what);
}

void RequireRule(double v, const NumberRule& rule, const std::string& path, double scale = 1.0) {
  Require(rule.Accepts(v * scale), path, "expected " + rule.Describe() + ", got " + Num(v * scale));
}

void CheckInterval(const TimeInterval& w, const std::string& path) {
  Require(std::isfinite(w.start_s) && std::isfinite(w.end_s) && w.start_s < w.end_s, path,
          "expected an interval [lo, hi] with lo < hi, got [" + Num(w.start_s) + ", " +
              Num(w.end_s) + "]");
}

void CheckMounting(const Mounting& m, const std::string& path) {
  RequireRule(m.lambda_rad, kLambdaDeg, path + ".lambda_deg", kRadToDeg);
  RequireRule(m.mu_rad, kMuDeg, path + ".mu_deg", kRadToDeg);
}

void CheckFile(const std::string& file, const std::string& path) {
  Require(!file.empty(), path, "expected a non-empty file name");
}

// ---- Writer helpers ----

// Degrees text of an angle [rad] that reads back to the same radians: the shortest text when
// that is exact (84 -> "84"), else the degree value among the neighbours of RadToDeg(rad) whose
// DegToRad is closest (exact when one exists; not every double is a product deg * pi/180).
std::string Deg(double rad) {
  const double deg = RadToDeg(rad);
  for (int precision = 12; precision <= 15; ++precision) {
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, deg);
    if (DegToRad(std::strtod(buffer, nullptr)) == rad) return buffer;
  }
  double best = deg;
  double best_error = std::fabs(DegToRad(deg) - rad);
  double up = deg, down = deg;
  for (int k = 0; k < 8 && best_error > 0.0; ++k) {
    up = std::nextafter(up, HUGE_VAL);
    down = std::nextafter(down, -HUGE_VAL);
    for (double candidate : {up, down}) {
      const double error = std::fabs(DegToRad(candidate) - rad);
      if (error < best_error) {
        best_error = error;
        best = candidate;
      }
    }
  }
  return FormatRoundTrip(best);
}

std::string N(double v) { return FormatRoundTrip(v); }

std::string Q(const std::string& s) { return JsonQuote(s); }  // JSON strings are valid YAML

std::string MountingYaml(const Mounting& m) {
  return "{lambda_deg: " + Deg(m.lambda_rad) + ", mu_deg: " + Deg(m.mu_rad) + "}";
}

std::string IntervalYaml(const TimeInterval& w) {
  std::string out(1, '[');
  out += N(w.start_s);
  out += ", ";
  out += N(w.end_s);
  out += ']';
  return out;
}

std::string ListYaml(const std::vector<double>& v) {
  std::string out(1, '[');
  for (size_t i = 0; i < v.size(); ++i) {
    if (i > 0) out += ", ";
    out += N(v[i]);
  }
  out += ']';
  return out;
}

std::string SignText(int sense) { return sense > 0 ? "+1" : "-1"; }

std::string TableYaml(const CalibrationTable& t) {
  std::string out = "{angle_deg: [";
  for (size_t i = 0; i < t.angle_rad.size(); ++i) {
    if (i > 0) out += ", ";
    out += Deg(t.angle_rad[i]);
  }
  out += "], volts: " + ListYaml(t.volts_V) + "}";
  return out;
}

bool SameTable(const CalibrationTable& a, const CalibrationTable& b) {
  return a.angle_rad == b.angle_rad && a.volts_V == b.volts_V;
}

std::string GyroYaml(const GyroConfig& g) {
  std::ostringstream y;
  y << "gyro:   # gyroscopic platform (report section 1)\n";
  y << "  file: " << Q(g.file) << "\n";
  y << "  platform: " << GyroPlatformName(g.platform) << "\n";
  y << "  sample_rate_hz: " << N(g.sample_rate_hz) << "   # per channel [Hz]\n";
  const GyroReference& r = g.reference;
  y << "  reference:   # angles about the launch axis from up, clockwise seen from behind [deg]\n";
  y << "    launch_elevation_deg: " << Deg(r.launch_el_rad) << "\n";
  y << "    launch_azimuth_deg: " << Deg(r.launch_az_rad) << "\n";
  y << "    notch_angle_deg: " << Deg(r.notch_angle_rad) << "   # gyro yaw axis +Z\n";
  y << "    rail_angle_deg: " << Deg(r.rail_angle_rad) << "   # roll origin\n";
  y << "    tdc_from_rail_deg: " << Deg(r.tdc_from_rail_rad) << "   # probe mu = 0 from the rail\n";
  const char* names[3] = {"roll", "pitch", "yaw"};
  if (g.platform == GyroPlatform::kMars) {
    const MarsChannelParams* ch[3] = {&g.mars.roll, &g.mars.pitch, &g.mars.yaw};
    y << "  channels:   # span [V], angle per span [deg], voltage at zero angle [V]\n";
    for (int i = 0; i < 3; ++i) {
      y << "    " << names[i] << ": {degrees_per_span: " << Deg(ch[i]->rad_per_span) << ", bias_v: " << N(ch[i]->bias_V)
        << ", sense: " << SignText(ch[i]->sense) << ", span_v: [" << N(ch[i]->min_V) << ", " << N(ch[i]->max_V)
        << "], initial_angle_deg: " << Deg(ch[i]->initial_angle_rad) << "}\n";
    }
  } else if (g.platform == GyroPlatform::kMidas) {
    const MidasChannelParams* ch[3] = {&g.midas.roll, &g.midas.pitch, &g.midas.yaw};
    y << "  channels:   # 1024 counts = 360 deg\n";
    for (int i = 0; i < 3; ++i) {
      y << "    " << names[i] << ": {sense: " << SignText(ch[i]->sense)
        << ", initial_angle_deg: " << Deg(ch[i]->initial_angle_rad) << "}\n";
    }
  } else {
    const AcsParams& a = g.acs;
    const AcsParams d = AcsParams::Default(a.model);
    y << "  acs_model: " << AcsModelName(a.model) << "\n";
    std::ostringstream t;
    if (!SameTable(a.roll, d.roll)) t << "    roll: " << TableYaml(a.roll) << "\n";
    if (!SameTable(a.pitch_coarse, d.pitch_coarse)) t << "    pitch_coarse: " << TableYaml(a.pitch_coarse) << "\n";
    if (a.pitch_fine && !SameTable(*a.pitch_fine, *d.pitch_fine)) t << "    pitch_fine: " << TableYaml(*a.pitch_fine) << "\n";
    if (!SameTable(a.yaw_coarse, d.yaw_coarse)) t << "    yaw_coarse: " << TableYaml(a.yaw_coarse) << "\n";
    if (a.yaw_fine && !SameTable(*a.yaw_fine, *d.yaw_fine)) t << "    yaw_fine: " << TableYaml(*a.yaw_fine) << "\n";
    if (!t.str().empty()) y << "  tables:   # calibration curves [deg] -> [V] (absent: Table 1 defaults)\n" << t.str();
    y << "  coarse_accuracy_deg: " << Deg(a.coarse_accuracy_rad) << "\n";
    y << "  fine_edge_margin_v: " << N(a.fine_edge_margin_V) << "   # [V]\n";
  }
  return y.str();
}

}  // namespace

std::string GyroPlatformName(GyroPlatform platform) {
  switch (platform) {
    case GyroPlatform::kMars: return "mars";
    case GyroPlatform::kMidas: return "midas";
    case GyroPlatform::kAcs: return "acs";
  }
  return "mars";
}

std::vector<std::string> GyroConfig::ChannelNames() const {
  switch (platform) {
    case GyroPlatform::kMars: return {"roll_v", "pitch_v", "yaw_v"};
    case GyroPlatform::kMidas: return {"roll_count", "pitch_count", "yaw_count"};
    case GyroPlatform::kAcs:
      if (acs.model == AcsModel::k10390) return {"roll_v", "pitch_coarse_v", "yaw_coarse_v"};
      return {"roll_v", "pitch_coarse_v", "pitch_fine_v", "yaw_coarse_v", "yaw_fine_v"};
  }
  return {};
}

void GyroConfig::Check() const {
  const auto wrap = [](const std::string& path, const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      throw InputError("flight config: " + path + ": " + e.what());
    }
  };
  if (file.empty()) throw InputError("flight config: gyro.file: expected a non-empty file name");
  if (!(std::isfinite(sample_rate_hz) && sample_rate_hz > 0.0)) {
    throw InputError("flight config: gyro.sample_rate_hz: expected a number > 0, got " + Num(sample_rate_hz));
  }
  wrap("gyro.reference", [&] { reference.Check(); });
  switch (platform) {
    case GyroPlatform::kMars: wrap("gyro.channels", [&] { mars.Check(); }); break;
    case GyroPlatform::kMidas: wrap("gyro.channels", [&] { midas.Check(); }); break;
    case GyroPlatform::kAcs: wrap("gyro", [&] { acs.Check(); }); break;
  }
}

const std::vector<std::string>& FlightConfigTopLevelKeys() {
  static const std::vector<std::string> keys = {
      "name",        "description",  "launch_epoch_utc", "dut1_s",      "site",
      "trajectory",  "instruments",  "magnetometer",     "lunar_sensor", "photometers",
      "lunar_angles", "gyro",        "segments"};
  return keys;
}

std::string FlightConfig::ResolvePath(const std::string& file) const {
  const std::filesystem::path p(file);
  if (p.is_absolute() || base_dir.empty()) return file;
  return (std::filesystem::path(base_dir) / p).string();
}

void FlightConfig::Check() const {
  Require(!name.empty(), "name", "expected a non-empty string");
  RequireRule(dut1_s, kDut1S, "dut1_s");
  RequireRule(site.lat_rad, kLatitudeDeg, "site.latitude_deg", kRadToDeg);
  RequireRule(site.lon_rad, kLongitudeDeg, "site.longitude_deg", kRadToDeg);
  RequireRule(site.alt_m, kSiteAltitudeM, "site.altitude_m");
  if (trajectory.source == TrajectoryConfig::Source::kFile) {
    CheckFile(trajectory.file, "trajectory.file");
  } else {
    trajectory.ballistic.Check();
  }
  CheckMounting(instruments.magnetometer_x, "instruments.magnetometer_x");
  CheckMounting(instruments.magnetometer_y, "instruments.magnetometer_y");
  CheckMounting(instruments.magnetometer_z, "instruments.magnetometer_z");
  CheckMounting(instruments.lunar_sensor, "instruments.lunar_sensor");
  if (instruments.motor) CheckMounting(*instruments.motor, "instruments.motor");
  for (const auto* list : {&instruments.photometers, &instruments.probes}) {
    const std::string base = list == &instruments.photometers ? "instruments.photometers" : "instruments.probes";
    for (size_t i = 0; i < list->size(); ++i) {
      const auto& nm = (*list)[i];
      Require(!nm.name.empty() && nm.name != "t" &&
                  nm.name.find_first_of(",\"\r\n \t") == std::string::npos,
              base, "'" + nm.name + "' cannot be a channel name");
      for (size_t k = 0; k < i; ++k) Require((*list)[k].name != nm.name, base, "duplicate name '" + nm.name + "'");
      CheckMounting(nm.mounting, base + "." + nm.name);
    }
  }
  const MagnetometerConfig& m = magnetometer;
  CheckFile(m.file, "magnetometer.file");
  RequireRule(m.sample_rate_hz, NumberRule::Positive(), "magnetometer.sample_rate_hz");
  Require(std::isfinite(m.telemetry_min_v) && std::isfinite(m.telemetry_max_v) &&
              m.telemetry_min_v < m.telemetry_max_v,
          "magnetometer.telemetry_range_v", "expected [lo, hi] with lo < hi");
  const auto& f = m.vendor_calibration.field_mG;
  const auto& v = m.vendor_calibration.volts;
  Require(f.size() >= 2 && f.size() == v.size(), "magnetometer.vendor_calibration",
          "expected field_mG and volts of the same length >= 2");
  for (size_t i = 0; i < f.size(); ++i) {
    Require(std::isfinite(f[i]) && std::isfinite(v[i]), "magnetometer.vendor_calibration",
            "non-finite entry " + std::to_string(i));
    if (i > 0) {
      Require(f[i] > f[i - 1], "magnetometer.vendor_calibration.field_mG", "must be strictly increasing");
      Require(v[i] > v[i - 1], "magnetometer.vendor_calibration.volts", "must be strictly increasing");
    }
  }
  if (m.motor_interference) {
    RequireRule(m.motor_interference->frequency_hz, NumberRule::Positive(),
                "magnetometer.motor_interference.frequency_hz");
    for (int k = 0; k < 3; ++k) {
      RequireRule(m.motor_interference->amplitude_mG(k), NumberRule::NonNegative(),
                  "magnetometer.motor_interference.amplitude_mG");
    }
  }
  const LunarSensorConfig& l = lunar_sensor;
  CheckFile(l.file, "lunar_sensor.file");
  RequireRule(l.angle_min_rad, kLunarAngleDeg, "lunar_sensor.angle_range_deg", kRadToDeg);
  RequireRule(l.angle_max_rad, kLunarAngleDeg, "lunar_sensor.angle_range_deg", kRadToDeg);
  Require(l.angle_min_rad < l.angle_max_rad, "lunar_sensor.angle_range_deg", "expected lo < hi");
  RequireRule(l.resolution_rad, NumberRule::Positive(), "lunar_sensor.resolution_deg", kRadToDeg);
  RequireRule(l.accuracy_rad, NumberRule::Positive(), "lunar_sensor.accuracy_deg", kRadToDeg);
  RequireRule(l.reference_accuracy_rad, NumberRule::Positive(), "lunar_sensor.reference_accuracy_deg",
              kRadToDeg);
  for (size_t i = 0; i < l.reference_readouts.size(); ++i) {
    const auto& r = l.reference_readouts[i];
    const std::string path = "lunar_sensor.reference_readouts[" + std::to_string(i) + "]";
    Require(std::isfinite(r.t_s), path + ".t_s", "expected a finite time");
    Require(r.angle_rad >= l.angle_min_rad && r.angle_rad <= l.angle_max_rad, path + ".angle_deg",
            Num(RadToDeg(r.angle_rad)) + " deg is outside angle_range_deg");
    if (i > 0) Require(r.t_s > l.reference_readouts[i - 1].t_s, path, "times must be strictly increasing");
  }
  if (photometers) {
    CheckFile(photometers->file, "photometers.file");
    if (photometers->window) CheckInterval(*photometers->window, "photometers.window_s");
  }
  if (lunar_angles) CheckFile(lunar_angles->file, "lunar_angles.file");
  if (gyro) gyro->Check();
  CheckInterval(segments.window, "segments.window_s");
  for (size_t i = 0; i < segments.boundaries_s.size(); ++i) {
    const double t = segments.boundaries_s[i];
    Require(t > segments.window.start_s && t < segments.window.end_s, "segments.boundaries_s",
            Num(t) + " s is not inside the window");
    if (i > 0) Require(t > segments.boundaries_s[i - 1], "segments.boundaries_s", "must be strictly increasing");
  }
  for (const auto& w : segments.bias_windows) CheckInterval(w, "segments.bias_windows_s");
}

FlightConfig ParseFlightConfig(const std::string& yaml_text, const std::string& source_name,
                               const std::string& base_dir, std::vector<InputIssue>* errors) {
  FlightConfig c;
  c.source_path = source_name;
  c.base_dir = base_dir;
  c.yaml_text = yaml_text;
  if (errors == nullptr) {
    const YamlNode root = YamlNode::Parse(yaml_text, source_name);
    ParseTopLevel(root, c, nullptr);
    try {
      c.Check();  // the loader has applied every rule already; this guards against drift
    } catch (const LocatedInputError&) {
      throw;
    } catch (const InputError& e) {
      throw LocatedInputError({source_name, 0, 0, "", e.what()});
    }
    return c;
  }
  try {
    const YamlNode root = YamlNode::Parse(yaml_text, source_name);
    ParseTopLevel(root, c, errors);
  } catch (const LocatedInputError& e) {
    errors->push_back(e.issue());
  }
  return c;
}

FlightConfig LoadFlightConfig(const std::string& path) {
  const std::string text = ReadTextFile(path);
  return ParseFlightConfig(text, path, std::filesystem::path(path).parent_path().string());
}

std::string FlightConfigToYaml(const FlightConfig& c) {
  c.Check();
  std::ostringstream y;
  y << "# Flight description (spinaxis flight.yaml; schema in docs/formats.md).\n";
  if (!c.source_path.empty()) y << "# Written from " << c.source_path << ".\n";
  y << "name: " << Q(c.name) << "\n";
  if (!c.description.empty()) y << "description: " << Q(c.description) << "\n";
  y << "launch_epoch_utc: " << Q(c.launch_epoch_text.empty() ? FormatIso8601Utc(c.launch_epoch, 9)
                                                                : c.launch_epoch_text)
    << "   # ISO 8601 UTC, t = 0\n";
  y << "dut1_s: " << N(c.dut1_s) << "   # UT1 - UTC [s]\n";
  y << "site:   # launcher, geodetic WGS84\n";
  y << "  latitude_deg: " << Deg(c.site.lat_rad) << "\n";
  y << "  longitude_deg: " << Deg(c.site.lon_rad) << "\n";
  y << "  altitude_m: " << N(c.site.alt_m) << "\n";
  y << "trajectory:\n";
  if (c.trajectory.source == TrajectoryConfig::Source::kFile) {
    y << "  source: file\n  file: " << Q(c.trajectory.file) << "\n";
  } else {
    const BallisticParams& b = c.trajectory.ballistic;
    y << "  source: ballistic\n";
    y << "  launch_elevation_deg: " << Deg(b.launch_elevation_rad) << "   # [deg]\n";
    y << "  launch_azimuth_deg: " << Deg(b.launch_azimuth_rad) << "   # [deg] from north, + east\n";
    y << "  burnout_velocity_mps: " << N(b.burnout_velocity_mps) << "   # [m/s]\n";
    y << "  apogee_m: " << N(b.apogee_m) << "   # above the launcher [m]\n";
    y << "  end_time_s: " << N(b.end_time_s) << "   # [s]\n";
  }
  const InstrumentsConfig& in = c.instruments;
  y << "instruments:   # lambda_deg from the rocket axis, mu_deg about it [deg]\n";
  y << "  magnetometer_x: " << MountingYaml(in.magnetometer_x) << "\n";
  y << "  magnetometer_y: " << MountingYaml(in.magnetometer_y) << "\n";
  y << "  magnetometer_z: " << MountingYaml(in.magnetometer_z) << "\n";
  y << "  lunar_sensor: " << MountingYaml(in.lunar_sensor) << "\n";
  if (!in.photometers.empty()) {
    y << "  photometers:\n";
    for (const auto& p : in.photometers) y << "    " << p.name << ": " << MountingYaml(p.mounting) << "\n";
  }
  if (in.motor) y << "  motor: " << MountingYaml(*in.motor) << "\n";
  if (!in.probes.empty()) {
    y << "  probes:\n";
    for (const auto& p : in.probes) y << "    " << p.name << ": " << MountingYaml(p.mounting) << "\n";
  }
  const MagnetometerConfig& m = c.magnetometer;
  y << "magnetometer:\n";
  y << "  file: " << Q(m.file) << "\n";
  y << "  sample_rate_hz: " << N(m.sample_rate_hz) << "   # per channel [Hz]\n";
  y << "  telemetry_range_v: [" << N(m.telemetry_min_v) << ", " << N(m.telemetry_max_v) << "]   # [V]\n";
  y << "  vendor_calibration:\n";
  y << "    field_mG: " << ListYaml(m.vendor_calibration.field_mG) << "\n";
  y << "    volts: " << ListYaml(m.vendor_calibration.volts) << "\n";
  if (m.motor_interference) {
    const auto& a = m.motor_interference->amplitude_mG;
    y << "  motor_interference:\n";
    y << "    frequency_hz: " << N(m.motor_interference->frequency_hz) << "   # [Hz]\n";
    y << "    amplitude_mG: [" << N(a(0)) << ", " << N(a(1)) << ", " << N(a(2)) << "]   # peak x, y, z [mG]\n";
  }
  const LunarSensorConfig& l = c.lunar_sensor;
  y << "lunar_sensor:\n";
  y << "  file: " << Q(l.file) << "\n";
  y << "  angle_range_deg: [" << Deg(l.angle_min_rad) << ", " << Deg(l.angle_max_rad) << "]\n";
  y << "  resolution_deg: " << Deg(l.resolution_rad) << "\n";
  y << "  accuracy_deg: " << Deg(l.accuracy_rad) << "\n";
  if (!l.reference_readouts.empty()) {
    y << "  reference_readouts:\n";
    for (const auto& r : l.reference_readouts) {
      if (!r.gmt.empty()) {
        y << "    - {gmt: " << Q(r.gmt) << ", angle_deg: " << Deg(r.angle_rad) << "}\n";
      } else {
        y << "    - {t_s: " << N(r.t_s) << ", angle_deg: " << Deg(r.angle_rad) << "}\n";
      }
    }
  }
  y << "  reference_accuracy_deg: " << Deg(l.reference_accuracy_rad) << "\n";
  if (c.photometers) {
    y << "photometers:\n  file: " << Q(c.photometers->file) << "\n";
    if (c.photometers->window) y << "  window_s: " << IntervalYaml(*c.photometers->window) << "\n";
  }
  if (c.lunar_angles) y << "lunar_angles:\n  file: " << Q(c.lunar_angles->file) << "\n";
  if (c.gyro) y << GyroYaml(*c.gyro);
  y << "segments:\n";
  y << "  window_s: " << IntervalYaml(c.segments.window) << "   # [s] after launch\n";
  y << "  boundaries_s: " << ListYaml(c.segments.boundaries_s) << "\n";
  y << "  bias_windows_s: [";
  for (size_t i = 0; i < c.segments.bias_windows.size(); ++i) {
    y << (i ? ", " : "") << IntervalYaml(c.segments.bias_windows[i]);
  }
  y << "]\n";
  return y.str();
}

}  // namespace spinaxis
