#include "estimator/simulation_config.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "estimator/json.h"
#include "estimator/yaml_util.h"

namespace spinaxis {

namespace {

const NumberRule kAngleDeg = NumberRule::Closed(-3600.0, 3600.0);

Eigen::Vector3d Vec3(const YamlNode& n, const NumberRule& rule = NumberRule::Any()) {
  const std::vector<double> v = n.AsNumbers(rule, 3, 3);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}
Eigen::Vector3d Vec3Or(const YamlNode& parent, const std::string& key, const Eigen::Vector3d& fb,
                       const NumberRule& rule = NumberRule::Any()) {
  const auto n = parent.Find(key);
  return n ? Vec3(*n, rule) : fb;
}
double DegOr(const YamlNode& n, const std::string& key, double fallback_rad,
             const NumberRule& rule = kAngleDeg) {
  return DegToRad(n.NumberOr(key, RadToDeg(fallback_rad), rule));
}

void ParseAttitude(const YamlNode& n, SimAttitudeConfig* a) {
  n.CheckKeys({"model", "inertia", "initial", "aero_torque", "events", "integrator"});
  const std::string model = n.StringOr("model", "rigid_body");
  if (model == "rigid_body") {
    a->model = SimAttitudeConfig::Model::kRigidBody;
  } else if (model == "coning") {
    a->model = SimAttitudeConfig::Model::kConing;
  } else {
    n.Get("model").Fail("expected 'rigid_body' or 'coning', got '" + model + "'");
  }
  const YamlNode in = n.Get("inertia");
  in.CheckKeys({"axial_kgm2", "transverse_kgm2", "transverse_asymmetry", "products_kgm2"});
  a->axial_kgm2 = in.Number("axial_kgm2", NumberRule::Positive());
  if (const auto t = in.Find("transverse_kgm2")) a->transverse_kgm2 = t->AsNumber(NumberRule::Positive());
  a->transverse_asymmetry = in.NumberOr("transverse_asymmetry", 0.0, NumberRule::Closed(-0.5, 0.5));
  a->products_kgm2 = Vec3Or(in, "products_kgm2", Eigen::Vector3d::Zero());

  const YamlNode ini = n.Get("initial");
  ini.CheckKeys({"reference_time_s", "momentum_el_deg", "momentum_az_deg", "half_cone_deg",
                 "spin_period_s", "precession_period_s", "precession_phase_deg", "spin_phase_deg"});
  a->reference_time_s = ini.Number("reference_time_s");
  a->momentum_el_rad = DegToRad(ini.Number("momentum_el_deg", NumberRule::Closed(-90.0, 90.0)));
  a->momentum_az_rad = DegToRad(ini.Number("momentum_az_deg", NumberRule::Closed(-360.0, 360.0)));
  a->half_cone_rad = DegToRad(ini.Number("half_cone_deg", NumberRule::HalfOpen(0.0, 90.0)));
  a->spin_period_s = ini.Number("spin_period_s", NumberRule::Positive());
  if (const auto p = ini.Find("precession_period_s")) a->precession_period_s = p->AsNumber(NumberRule::Positive());
  if (a->precession_period_s.has_value() == a->transverse_kgm2.has_value()) {
    ini.Fail("give exactly one of initial.precession_period_s and inertia.transverse_kgm2 "
             "(the other follows from I_t / I_a = omega_x / (w_p cos(alpha)))");
  }
  a->precession_phase_rad = DegOr(ini, "precession_phase_deg", 0.0);
  a->spin_phase_rad = DegOr(ini, "spin_phase_deg", 0.0);

  const bool rigid = a->model == SimAttitudeConfig::Model::kRigidBody;
  if (const auto aero = n.Find("aero_torque")) {
    if (!rigid) aero->Fail("aero_torque needs attitude.model: rigid_body");
    aero->CheckKeys({"restoring_Nm_per_Pa_per_rad", "transverse_damping_Nm_s_per_Pa_rad",
                     "roll_damping_Nm_s_per_Pa_rad", "atmosphere"});
    AeroTorqueParams p;
    p.restoring_Nm_per_Pa_per_rad = aero->NumberOr("restoring_Nm_per_Pa_per_rad", 0.0, NumberRule::NonNegative());
    p.transverse_damping_Nm_s_per_Pa_rad =
        aero->NumberOr("transverse_damping_Nm_s_per_Pa_rad", 0.0, NumberRule::NonNegative());
    p.roll_damping_Nm_s_per_Pa_rad = aero->NumberOr("roll_damping_Nm_s_per_Pa_rad", 0.0, NumberRule::NonNegative());
    const std::string atm = aero->StringOr("atmosphere", "exponential");
    if (atm == "exponential") {
      p.atmosphere = AtmosphereModel::kExponential7200;
    } else if (atm == "piecewise") {
      p.atmosphere = AtmosphereModel::kPiecewiseExponential;
    } else {
      aero->Get("atmosphere").Fail("expected 'exponential' or 'piecewise', got '" + atm + "'");
    }
    a->aero = p;
  }
  if (const auto ev = n.Find("events")) {
    if (!rigid) ev->Fail("events need attitude.model: rigid_body");
    ev->CheckKeys({"despin", "nutation_kick"});
    if (const auto d = ev->Find("despin")) {
      for (const YamlNode& item : d->Items()) {
        item.CheckKeys({"t_s", "spin_period_after_s"});
        DespinEvent e;
        e.t_s = item.Number("t_s", NumberRule::Closed(a->reference_time_s, 1e7));
        e.axial_rate_after_rad_s = 2.0 * kPi / item.Number("spin_period_after_s", NumberRule::Positive());
        a->despins.push_back(e);
      }
    }
    if (const auto k = ev->Find("nutation_kick")) {
      for (const YamlNode& item : k->Items()) {
        item.CheckKeys({"t_s", "delta_rate_deg_s"});
        NutationKick e;
        e.t_s = item.Number("t_s", NumberRule::Closed(a->reference_time_s, 1e7));
        const std::vector<double> d = item.Get("delta_rate_deg_s").AsNumbers(NumberRule::Any(), 2, 2);
        e.delta_transverse_rate_B_rad_s = Eigen::Vector2d(DegToRad(d[0]), DegToRad(d[1]));
        a->nutation_kicks.push_back(e);
      }
    }
  }
  if (const auto ig = n.Find("integrator")) {
    ig->CheckKeys({"method", "step_s", "tolerance", "grid_step_s"});
    const std::string m = ig->StringOr("method", "dp45");
    if (m == "rk4") {
      a->use_rk4 = true;
    } else if (m != "dp45") {
      ig->Get("method").Fail("expected 'dp45' or 'rk4', got '" + m + "'");
    }
    a->rk4_step_s = ig->NumberOr("step_s", a->rk4_step_s, NumberRule::Closed(1e-7, 0.01));
    a->dp45_tol = ig->NumberOr("tolerance", a->dp45_tol, NumberRule::Closed(1e-15, 1e-6));
    a->grid_step_s = ig->NumberOr("grid_step_s", a->grid_step_s, NumberRule::Closed(1e-4, 0.01));
  }
}

void ParseMagnetometer(const YamlNode& n, SimMagnetometerConfig* m) {
  n.CheckKeys({"induced", "permanent_mG", "bias_drift", "motor", "noise_sigma_v", "telemetry_bits",
               "jitter_sigma_s", "vendor_curve"});
  if (const auto b = n.Find("induced")) {
    const std::vector<double> v = b->AsNumbers(NumberRule::Closed(-1.0, 1.0), 9, 9);
    for (int i = 0; i < 9; ++i) m->induced(i / 3, i % 3) = v[static_cast<size_t>(i)];
  }
  m->permanent_mG = Vec3Or(n, "permanent_mG", m->permanent_mG, NumberRule::Closed(-1e4, 1e4));
  if (const auto d = n.Find("bias_drift")) {
    d->CheckKeys({"c0_mG", "c1_mG_per_s", "c2_mG_per_s2", "t_ref_s"});
    m->bias_c0_mG = Vec3Or(*d, "c0_mG", m->bias_c0_mG);
    m->bias_c1_mG_per_s = Vec3Or(*d, "c1_mG_per_s", m->bias_c1_mG_per_s);
    m->bias_c2_mG_per_s2 = Vec3Or(*d, "c2_mG_per_s2", m->bias_c2_mG_per_s2);
    m->bias_t_ref_s = d->NumberOr("t_ref_s", 0.0);
  }
  if (const auto mo = n.Find("motor")) {
    mo->CheckKeys({"enabled", "frequency_hz", "amplitude_mG", "phase_deg", "frequency_rate_hz_per_s",
                   "wobble_amplitude_hz", "wobble_period_s", "wobble_phase_deg", "t_ref_s"});
    m->motor_enabled = mo->BoolOr("enabled", true);
    if (const auto f = mo->Find("frequency_hz")) m->motor_frequency_hz = f->AsNumber(NumberRule::Positive());
    if (const auto a = mo->Find("amplitude_mG")) m->motor_amplitude_mG = Vec3(*a, NumberRule::NonNegative());
    if (const auto p = mo->Find("phase_deg")) m->motor_phase_rad = Vec3(*p, kAngleDeg) * kDegToRad;
    m->motor_frequency_rate_hz_per_s = mo->NumberOr("frequency_rate_hz_per_s", 0.0);
    m->motor_wobble_amplitude_hz = mo->NumberOr("wobble_amplitude_hz", 0.0, NumberRule::NonNegative());
    m->motor_wobble_period_s = mo->NumberOr("wobble_period_s", 60.0, NumberRule::Positive());
    m->motor_wobble_phase_rad = DegOr(*mo, "wobble_phase_deg", 0.0);
    m->motor_t_ref_s = mo->NumberOr("t_ref_s", 0.0);
  }
  m->noise_sigma_V = n.NumberOr("noise_sigma_v", m->noise_sigma_V, NumberRule::NonNegative());
  m->telemetry_bits = static_cast<int>(
      n.Find("telemetry_bits") ? n.Get("telemetry_bits").AsInteger(NumberRule::Closed(0, 24)) : 10);
  m->jitter_sigma_s = n.NumberOr("jitter_sigma_s", 0.0, NumberRule::Closed(0.0, 1e-3));
  const std::string curve = n.StringOr("vendor_curve", "flight");
  if (curve == "linear") {
    m->linear_vendor_curve = true;
  } else if (curve != "flight") {
    n.Get("vendor_curve").Fail("expected 'flight' or 'linear', got '" + curve + "'");
  }
}

void ParseLunar(const YamlNode& n, SimLunarSensorConfig* l) {
  n.CheckKeys({"timing_sigma_s", "saturation", "schedule_s", "angle_noise_sigma_deg",
               "mu_error_sigma_deg", "clock_offset_sigma_s"});
  l->timing_sigma_s = n.NumberOr("timing_sigma_s", 0.0, NumberRule::Closed(0.0, 0.05));
  l->mu_error_sigma_rad = DegOr(n, "mu_error_sigma_deg", 0.0, NumberRule::Closed(0.0, 30.0));
  l->clock_offset_sigma_s = n.NumberOr("clock_offset_sigma_s", 0.0, NumberRule::Closed(0.0, 0.1));
  const std::string s = n.StringOr("saturation", "never");
  if (s == "always") {
    l->saturation = SimLunarSensorConfig::Saturation::kAlways;
  } else if (s == "never") {
    l->saturation = SimLunarSensorConfig::Saturation::kNever;
  } else if (s == "schedule") {
    l->saturation = SimLunarSensorConfig::Saturation::kSchedule;
  } else {
    n.Get("saturation").Fail("expected 'always', 'never' or 'schedule', got '" + s + "'");
  }
  if (const auto sch = n.Find("schedule_s")) {
    if (l->saturation != SimLunarSensorConfig::Saturation::kSchedule) {
      sch->Fail("schedule_s is only used with saturation: schedule");
    }
    for (const YamlNode& item : sch->Items(1)) {
      const auto [a, b] = item.AsInterval();
      l->schedule.push_back({a, b});
    }
  } else if (l->saturation == SimLunarSensorConfig::Saturation::kSchedule) {
    n.Get("schedule_s");  // fails: missing required key
  }
  l->angle_noise_sigma_rad = DegToRad(n.NumberOr("angle_noise_sigma_deg", 0.0, NumberRule::Closed(0.0, 30.0)));
}

SimPhotometerResponse ParseResponse(const YamlNode& n, SimPhotometerResponse r) {
  r.fwhm_rad = DegOr(n, "fwhm_deg", r.fwhm_rad, NumberRule::Closed(0.01, 90.0));
  r.cutoff_rad = DegOr(n, "cutoff_deg", r.cutoff_rad, NumberRule::Closed(0.01, 180.0));
  r.brightness = n.NumberOr("brightness", r.brightness, NumberRule::NonNegative());
  r.background = n.NumberOr("background", r.background);
  r.noise_sigma = n.NumberOr("noise_sigma", r.noise_sigma, NumberRule::NonNegative());
  return r;
}

void ParsePhotometers(const YamlNode& n, SimPhotometersConfig* p) {
  n.CheckKeys({"enabled", "rate_hz", "window_s", "fwhm_deg", "cutoff_deg", "brightness", "background",
               "noise_sigma", "per_photometer", "peak_threshold", "peak_min_separation_s",
               "angle_sigma_deg", "time_sigma_s", "angle_error_sigma_deg"});
  p->enabled = n.BoolOr("enabled", true);
  p->rate_hz = n.NumberOr("rate_hz", p->rate_hz, NumberRule::Closed(1.0, 20000.0));
  if (const auto w = n.Find("window_s")) {
    const auto [a, b] = w->AsInterval();
    p->window = TimeInterval{a, b};
  }
  p->default_response = ParseResponse(n, p->default_response);
  if (const auto per = n.Find("per_photometer")) {
    for (const auto& [name, child] : per->Entries()) {
      child.CheckKeys({"fwhm_deg", "cutoff_deg", "brightness", "background", "noise_sigma"});
      p->per_photometer.emplace_back(name, ParseResponse(child, p->default_response));
    }
  }
  p->peak_threshold = n.NumberOr("peak_threshold", p->peak_threshold);
  p->peak_min_separation_s = n.NumberOr("peak_min_separation_s", p->peak_min_separation_s, NumberRule::NonNegative());
  p->angle_sigma_rad = DegOr(n, "angle_sigma_deg", p->angle_sigma_rad, NumberRule::Positive());
  p->time_sigma_s = n.NumberOr("time_sigma_s", p->time_sigma_s, NumberRule::NonNegative());
  p->angle_error_sigma_rad =
      DegOr(n, "angle_error_sigma_deg", p->angle_error_sigma_rad, NumberRule::NonNegative());
}

void ParseFaults(const YamlNode& n, SimFaultsConfig* f) {
  n.CheckKeys({"dropouts", "spikes", "stuck", "lunar_clock_offset_s"});
  if (const auto d = n.Find("dropouts")) {
    d->CheckKeys({"fraction", "mean_length_samples"});
    f->dropout_fraction = d->NumberOr("fraction", 0.0, NumberRule::HalfOpen(0.0, 0.5));
    f->dropout_mean_length = d->NumberOr("mean_length_samples", f->dropout_mean_length, NumberRule::Closed(1.0, 1e6));
  }
  if (const auto s = n.Find("spikes")) {
    s->CheckKeys({"fraction", "amplitude_v"});
    f->spike_fraction = s->NumberOr("fraction", 0.0, NumberRule::Closed(0.0, 0.5));
    f->spike_amplitude_V = s->NumberOr("amplitude_v", f->spike_amplitude_V, NumberRule::NonNegative());
  }
  if (const auto st = n.Find("stuck")) {
    for (const YamlNode& item : st->Items()) {
      item.CheckKeys({"channel", "interval_s"});
      StuckFault sf;
      const std::string c = item.String("channel");
      if (c == "x") {
        sf.channel = 0;
      } else if (c == "y") {
        sf.channel = 1;
      } else if (c == "z") {
        sf.channel = 2;
      } else {
        item.Get("channel").Fail("expected x, y or z, got '" + c + "'");
      }
      const auto [a, b] = item.Get("interval_s").AsInterval();
      sf.interval = {a, b};
      f->stuck.push_back(sf);
    }
  }
  f->lunar_clock_offset_s = n.NumberOr("lunar_clock_offset_s", 0.0, NumberRule::Closed(-1.0, 1.0));
}

void ParseGyro(const YamlNode& n, SimGyroConfig* g) {
  n.CheckKeys({"enabled", "angle_noise_sigma_deg", "noise_sigma_v", "drift_deg_s", "drift_t_ref_s", "faults"});
  g->enabled = n.BoolOr("enabled", true);
  g->angle_noise_sigma_rad = DegOr(n, "angle_noise_sigma_deg", 0.0, NumberRule::Closed(0.0, 30.0));
  g->noise_sigma_V = n.NumberOr("noise_sigma_v", 0.0, NumberRule::Closed(0.0, 1.0));
  if (const auto d = n.Find("drift_deg_s")) g->drift_rad_s = Vec3(*d, NumberRule::Closed(-10.0, 10.0)) * kDegToRad;
  g->drift_t_ref_s = n.NumberOr("drift_t_ref_s", 0.0);
  if (const auto f = n.Find("faults")) {
    f->CheckKeys({"dropouts", "spikes", "stuck"});
    if (const auto d = f->Find("dropouts")) {
      d->CheckKeys({"fraction", "mean_length_samples"});
      g->dropout_fraction = d->NumberOr("fraction", 0.0, NumberRule::HalfOpen(0.0, 0.5));
      g->dropout_mean_length = d->NumberOr("mean_length_samples", g->dropout_mean_length, NumberRule::Closed(1.0, 1e6));
    }
    if (const auto s = f->Find("spikes")) {
      s->CheckKeys({"fraction", "amplitude_v", "amplitude_counts"});
      g->spike_fraction = s->NumberOr("fraction", 0.0, NumberRule::Closed(0.0, 0.5));
      if (const auto a = s->Find("amplitude_v")) g->spike_amplitude_V = a->AsNumber(NumberRule::NonNegative());
      if (const auto a = s->Find("amplitude_counts")) {
        g->spike_amplitude_counts = static_cast<double>(a->AsInteger(NumberRule::Closed(0, 1023)));
      }
    }
    if (const auto st = f->Find("stuck")) {
      for (const YamlNode& item : st->Items()) {
        item.CheckKeys({"channel", "interval_s"});
        GyroStuckFault sf;
        sf.channel = item.String("channel");
        const auto [a, b] = item.Get("interval_s").AsInterval();
        sf.interval = {a, b};
        g->stuck.push_back(sf);
      }
    }
  }
}

// Degrees text that reads back to the same radians (as flight_config.cc's writer).
std::string Deg(double rad) {
  const double deg = RadToDeg(rad);
  for (int precision = 12; precision <= 17; ++precision) {
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, deg);
    if (DegToRad(std::strtod(buffer, nullptr)) == rad) return buffer;
  }
  return FormatRoundTrip(deg);
}
std::string N(double v) { return FormatRoundTrip(v); }
std::string V3(const Eigen::Vector3d& v) { return "[" + N(v(0)) + ", " + N(v(1)) + ", " + N(v(2)) + "]"; }
std::string V3Deg(const Eigen::Vector3d& v) {
  return "[" + Deg(v(0)) + ", " + Deg(v(1)) + ", " + Deg(v(2)) + "]";
}

}  // namespace

std::string SimulationConfig::FlightPath() const {
  const std::filesystem::path p(flight_file);
  if (p.is_absolute() || base_dir.empty()) return flight_file;
  return (std::filesystem::path(base_dir) / p).string();
}

SimulationConfig ParseSimulationConfig(const std::string& text, const std::string& source_name,
                                       const std::string& base_dir) {
  const YamlNode root = YamlNode::Parse(text, source_name);
  root.CheckKeys({"flight", "seed", "span_s", "trajectory_step_s", "attitude", "magnetometer",
                  "lunar_sensor", "photometers", "faults", "gyro", "truth"});
  SimulationConfig c;
  c.source_path = source_name;
  c.base_dir = base_dir;
  c.flight_file = root.String("flight");
  if (root.Has("seed")) {
    c.seed = static_cast<std::uint64_t>(root.Get("seed").AsInteger(NumberRule::Closed(0, 9.0e15)));
  }
  const auto [t0, t1] = root.Get("span_s").AsInterval();
  c.span = {t0, t1};
  c.trajectory_step_s = root.NumberOr("trajectory_step_s", 0.5, NumberRule::Closed(0.01, 10.0));
  ParseAttitude(root.Get("attitude"), &c.attitude);
  if (const auto m = root.Find("magnetometer")) ParseMagnetometer(*m, &c.magnetometer);
  if (const auto l = root.Find("lunar_sensor")) ParseLunar(*l, &c.lunar_sensor);
  if (const auto p = root.Find("photometers")) ParsePhotometers(*p, &c.photometers);
  if (const auto f = root.Find("faults")) ParseFaults(*f, &c.faults);
  if (const auto g = root.Find("gyro")) {
    c.gyro = SimGyroConfig{};
    ParseGyro(*g, &*c.gyro);
  }
  if (const auto t = root.Find("truth")) {
    t->CheckKeys({"rate_hz", "include_readout_times"});
    c.truth.rate_hz = t->NumberOr("rate_hz", 100.0, NumberRule::Closed(0.01, 10000.0));
    c.truth.include_readout_times = t->BoolOr("include_readout_times", true);
  }
  return c;
}

SimulationConfig LoadSimulationConfig(const std::string& path) {
  const std::string text = ReadTextFile(path);
  return ParseSimulationConfig(text, path, std::filesystem::path(path).parent_path().string());
}

std::string SimulationConfigToYaml(const SimulationConfig& c) {
  std::ostringstream y;
  y << "# Effective experiment of spinaxis simulate (schema: docs/simulation.md).\n";
  if (!c.source_path.empty()) y << "# Written from " << c.source_path << ".\n";
  y << "flight: " << JsonQuote(c.flight_file) << "\n";
  y << "seed: " << c.seed << "\n";
  y << "span_s: [" << N(c.span.start_s) << ", " << N(c.span.end_s) << "]   # [s]\n";
  y << "trajectory_step_s: " << N(c.trajectory_step_s) << "   # [s]\n";
  const SimAttitudeConfig& a = c.attitude;
  y << "attitude:\n";
  y << "  model: " << (a.model == SimAttitudeConfig::Model::kConing ? "coning" : "rigid_body") << "\n";
  y << "  inertia:\n    axial_kgm2: " << N(a.axial_kgm2) << "\n";
  if (a.transverse_kgm2) y << "    transverse_kgm2: " << N(*a.transverse_kgm2) << "\n";
  y << "    transverse_asymmetry: " << N(a.transverse_asymmetry) << "\n";
  y << "    products_kgm2: " << V3(a.products_kgm2) << "\n";
  y << "  initial:\n";
  y << "    reference_time_s: " << N(a.reference_time_s) << "\n";
  y << "    momentum_el_deg: " << Deg(a.momentum_el_rad) << "\n";
  y << "    momentum_az_deg: " << Deg(a.momentum_az_rad) << "\n";
  y << "    half_cone_deg: " << Deg(a.half_cone_rad) << "\n";
  y << "    spin_period_s: " << N(a.spin_period_s) << "\n";
  if (a.precession_period_s) y << "    precession_period_s: " << N(*a.precession_period_s) << "\n";
  y << "    precession_phase_deg: " << Deg(a.precession_phase_rad) << "\n";
  y << "    spin_phase_deg: " << Deg(a.spin_phase_rad) << "\n";
  if (a.aero) {
    y << "  aero_torque:\n";
    y << "    restoring_Nm_per_Pa_per_rad: " << N(a.aero->restoring_Nm_per_Pa_per_rad) << "\n";
    y << "    transverse_damping_Nm_s_per_Pa_rad: " << N(a.aero->transverse_damping_Nm_s_per_Pa_rad) << "\n";
    y << "    roll_damping_Nm_s_per_Pa_rad: " << N(a.aero->roll_damping_Nm_s_per_Pa_rad) << "\n";
    y << "    atmosphere: "
      << (a.aero->atmosphere == AtmosphereModel::kPiecewiseExponential ? "piecewise" : "exponential") << "\n";
  }
  if (!a.despins.empty() || !a.nutation_kicks.empty()) {
    y << "  events:\n";
    if (!a.despins.empty()) {
      y << "    despin:\n";
      for (const DespinEvent& e : a.despins)
        y << "      - {t_s: " << N(e.t_s) << ", spin_period_after_s: " << N(2.0 * kPi / e.axial_rate_after_rad_s)
          << "}\n";
    }
    if (!a.nutation_kicks.empty()) {
      y << "    nutation_kick:\n";
      for (const NutationKick& e : a.nutation_kicks)
        y << "      - {t_s: " << N(e.t_s) << ", delta_rate_deg_s: [" << Deg(e.delta_transverse_rate_B_rad_s(0))
          << ", " << Deg(e.delta_transverse_rate_B_rad_s(1)) << "]}\n";
    }
  }
  if (a.model == SimAttitudeConfig::Model::kRigidBody) {
    y << "  integrator: {method: " << (a.use_rk4 ? "rk4" : "dp45") << ", step_s: " << N(a.rk4_step_s)
      << ", tolerance: " << N(a.dp45_tol) << ", grid_step_s: " << N(a.grid_step_s) << "}\n";
  }
  const SimMagnetometerConfig& m = c.magnetometer;
  y << "magnetometer:\n  induced: [";
  for (int i = 0; i < 9; ++i) y << (i ? ", " : "") << N(m.induced(i / 3, i % 3));
  y << "]\n";
  y << "  permanent_mG: " << V3(m.permanent_mG) << "\n";
  y << "  bias_drift: {c0_mG: " << V3(m.bias_c0_mG) << ", c1_mG_per_s: " << V3(m.bias_c1_mG_per_s)
    << ", c2_mG_per_s2: " << V3(m.bias_c2_mG_per_s2) << ", t_ref_s: " << N(m.bias_t_ref_s) << "}\n";
  y << "  motor:\n    enabled: " << (m.motor_enabled ? "true" : "false") << "\n";
  if (m.motor_frequency_hz) y << "    frequency_hz: " << N(*m.motor_frequency_hz) << "\n";
  if (m.motor_amplitude_mG) y << "    amplitude_mG: " << V3(*m.motor_amplitude_mG) << "\n";
  y << "    phase_deg: " << V3Deg(m.motor_phase_rad) << "\n";
  y << "    frequency_rate_hz_per_s: " << N(m.motor_frequency_rate_hz_per_s) << "\n";
  y << "    wobble_amplitude_hz: " << N(m.motor_wobble_amplitude_hz) << "\n";
  y << "    wobble_period_s: " << N(m.motor_wobble_period_s) << "\n";
  y << "    wobble_phase_deg: " << Deg(m.motor_wobble_phase_rad) << "\n";
  y << "    t_ref_s: " << N(m.motor_t_ref_s) << "\n";
  y << "  noise_sigma_v: " << N(m.noise_sigma_V) << "\n";
  y << "  telemetry_bits: " << m.telemetry_bits << "\n";
  y << "  jitter_sigma_s: " << N(m.jitter_sigma_s) << "\n";
  y << "  vendor_curve: " << (m.linear_vendor_curve ? "linear" : "flight") << "\n";
  const SimLunarSensorConfig& l = c.lunar_sensor;
  y << "lunar_sensor:\n  timing_sigma_s: " << N(l.timing_sigma_s)
    << "\n  mu_error_sigma_deg: " << Deg(l.mu_error_sigma_rad)
    << "\n  clock_offset_sigma_s: " << N(l.clock_offset_sigma_s) << "\n  saturation: "
    << (l.saturation == SimLunarSensorConfig::Saturation::kAlways
            ? "always"
            : l.saturation == SimLunarSensorConfig::Saturation::kNever ? "never" : "schedule")
    << "\n";
  if (l.saturation == SimLunarSensorConfig::Saturation::kSchedule) {
    y << "  schedule_s: [";
    for (size_t i = 0; i < l.schedule.size(); ++i)
      y << (i ? ", " : "") << "[" << N(l.schedule[i].start_s) << ", " << N(l.schedule[i].end_s) << "]";
    y << "]\n";
  }
  y << "  angle_noise_sigma_deg: " << Deg(l.angle_noise_sigma_rad) << "\n";
  const SimPhotometersConfig& p = c.photometers;
  auto response = [&](const SimPhotometerResponse& r, const std::string& indent) {
    y << indent << "fwhm_deg: " << Deg(r.fwhm_rad) << "\n" << indent << "cutoff_deg: " << Deg(r.cutoff_rad)
      << "\n" << indent << "brightness: " << N(r.brightness) << "\n" << indent << "background: "
      << N(r.background) << "\n" << indent << "noise_sigma: " << N(r.noise_sigma) << "\n";
  };
  y << "photometers:\n  enabled: " << (p.enabled ? "true" : "false") << "\n  rate_hz: " << N(p.rate_hz) << "\n";
  if (p.window) y << "  window_s: [" << N(p.window->start_s) << ", " << N(p.window->end_s) << "]\n";
  response(p.default_response, "  ");
  if (!p.per_photometer.empty()) {
    y << "  per_photometer:\n";
    for (const auto& [name, r] : p.per_photometer) {
      y << "    " << name << ":\n";
      response(r, "      ");
    }
  }
  y << "  peak_threshold: " << N(p.peak_threshold) << "\n  peak_min_separation_s: " << N(p.peak_min_separation_s)
    << "\n  angle_sigma_deg: " << Deg(p.angle_sigma_rad) << "\n  time_sigma_s: " << N(p.time_sigma_s)
    << "\n  angle_error_sigma_deg: " << Deg(p.angle_error_sigma_rad) << "\n";
  const SimFaultsConfig& f = c.faults;
  y << "faults:\n  dropouts: {fraction: " << N(f.dropout_fraction) << ", mean_length_samples: "
    << N(f.dropout_mean_length) << "}\n  spikes: {fraction: " << N(f.spike_fraction)
    << ", amplitude_v: " << N(f.spike_amplitude_V) << "}\n";
  if (!f.stuck.empty()) {
    y << "  stuck:\n";
    for (const StuckFault& s : f.stuck)
      y << "    - {channel: " << "xyz"[s.channel] << ", interval_s: [" << N(s.interval.start_s) << ", "
        << N(s.interval.end_s) << "]}\n";
  }
  y << "  lunar_clock_offset_s: " << N(f.lunar_clock_offset_s) << "\n";
  if (c.gyro) {
    const SimGyroConfig& g = *c.gyro;
    y << "gyro:   # used when the flight config has gyro:\n  enabled: " << (g.enabled ? "true" : "false")
      << "\n  angle_noise_sigma_deg: " << Deg(g.angle_noise_sigma_rad) << "\n  noise_sigma_v: " << N(g.noise_sigma_V)
      << "\n  drift_deg_s: " << V3Deg(g.drift_rad_s) << "   # roll, pitch, yaw [deg/s]\n  drift_t_ref_s: "
      << N(g.drift_t_ref_s) << "\n";
    y << "  faults:\n    dropouts: {fraction: " << N(g.dropout_fraction) << ", mean_length_samples: "
      << N(g.dropout_mean_length) << "}\n    spikes: {fraction: " << N(g.spike_fraction);
    if (g.spike_amplitude_V) y << ", amplitude_v: " << N(*g.spike_amplitude_V);
    if (g.spike_amplitude_counts) y << ", amplitude_counts: " << N(*g.spike_amplitude_counts);
    y << "}\n";
    if (!g.stuck.empty()) {
      y << "    stuck:\n";
      for (const GyroStuckFault& s : g.stuck)
        y << "      - {channel: " << JsonQuote(s.channel) << ", interval_s: [" << N(s.interval.start_s) << ", "
          << N(s.interval.end_s) << "]}\n";
    }
  }
  y << "truth: {rate_hz: " << N(c.truth.rate_hz)
    << ", include_readout_times: " << (c.truth.include_readout_times ? "true" : "false") << "}\n";
  return y.str();
}

}  // namespace spinaxis
