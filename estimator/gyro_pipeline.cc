// \brief The gyro-platform pipeline of report section 1 (see gyro_pipeline.h).
#include "estimator/gyro_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "estimator/solution_output.h"
#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

using Clock = std::chrono::steady_clock;

const std::vector<double>& Channel(const NamedSeries& s, const std::string& name, const std::string& platform) {
  const std::vector<double>* v = s.Find(name);
  if (!v) {
    throw InputError("gyro.csv: no column '" + name + "' (the " + platform + " platform needs columns t," +
                     [&] {
                       std::string list;
                       for (const std::string& n : s.names) list += (list.empty() ? "" : ",") + n;
                       return std::string("...; found t,") + list + ")";
                     }());
  }
  return *v;
}

GyroChannelReport ReportOf(const std::string& name, const GyroChannelSeries& c, size_t a, size_t b) {
  GyroChannelReport r;
  r.name = name;
  for (const GyroSwap& s : c.swaps) {
    if (s.index < a || s.index > b) continue;
    ++r.swaps;
    if (s.direction > 0) ++r.swaps_up;
  }
  bool first = true;
  double fmc2 = 0.0;
  size_t nf = 0;
  for (size_t k = a; k <= b; ++k) {
    if (!c.span_count.empty()) {
      r.span_min = first ? c.span_count[k] : std::min(r.span_min, c.span_count[k]);
      r.span_max = first ? c.span_count[k] : std::max(r.span_max, c.span_count[k]);
      first = false;
    }
    switch (c.status[k]) {
      case GyroSampleStatus::kSpike: ++r.spikes; break;
      case GyroSampleStatus::kOutOfRange: ++r.out_of_range; break;
      case GyroSampleStatus::kDiscontinuity: ++r.discontinuities; break;
      default: break;
    }
    if (!c.fine_used.empty() && c.fine_used[k]) ++r.fine_used;
    if (!c.fine_minus_coarse_rad.empty() && std::isfinite(c.fine_minus_coarse_rad[k])) {
      fmc2 += c.fine_minus_coarse_rad[k] * c.fine_minus_coarse_rad[k];
      ++nf;
    }
  }
  if (nf > 0) r.fine_minus_coarse_rms_deg = RadToDeg(std::sqrt(fmc2 / static_cast<double>(nf)));
  return r;
}

Eigen::Vector2d AxisTangent(const Eigen::Vector3d& axis_N, const ElAz& ref) {
  const ElAz a = ElAzFromN(axis_N);
  return {a.el_rad - ref.el_rad, std::cos(ref.el_rad) * WrapPi(a.az_rad - ref.az_rad)};
}

JsonValue FourierJson(const FourierFit& f) {
  return JsonValue::MakeObject()
      .Set("A", f.A)
      .Set("B", f.B)
      .Set("C", f.C)
      .Set("D", f.D)
      .Set("omega", f.omega_rad_s)
      .Set("period_s", 2.0 * kPi / f.omega_rad_s)
      .Set("omega_start", f.omega_start_rad_s)
      .Set("omega_from_spectrum", f.omega_from_spectrum)
      .Set("omega_refined", f.omega_refined)
      .Set("rms", f.rms)
      .Set("stderr", JsonValue::MakeObject()
                         .Set("A", f.se_A)
                         .Set("B", f.se_B)
                         .Set("C", f.se_C)
                         .Set("D", f.se_D)
                         .Set("omega", f.se_omega_rad_s));
}

}  // namespace

void GyroPipelineOptions::Check() const {
  auto fail = [](const std::string& w) { throw InputError("gyro pipeline options: " + w); };
  if (!(output_rate_hz > 0.0 && output_rate_hz <= 10000.0)) fail("output_rate_hz must be in (0, 10000]");
  if (!(std::isnan(angle_noise_sigma_deg) || (angle_noise_sigma_deg > 0.0 && std::isfinite(angle_noise_sigma_deg))))
    fail("angle_noise_sigma_deg must be > 0 (or unset)");
  if (!(refine_rate_hz > 0.0)) fail("refine_rate_hz must be > 0");
  if (max_poly_degree < 0 || max_poly_degree > 20) fail("max_poly_degree must be in 0..20");
  if (t_begin_s >= 0.0 && t_end_s >= 0.0 && !(t_end_s > t_begin_s)) fail("t_end_s must be > t_begin_s");
}

GyroSeries ConvertGyroTelemetry(const GyroConfig& gyro, const NamedSeries& tm) {
  gyro.Check();
  const std::string platform = GyroPlatformName(gyro.platform);
  switch (gyro.platform) {
    case GyroPlatform::kMars:
      return ConvertMars(gyro.mars, tm.t_s, Channel(tm, "roll_v", platform), Channel(tm, "pitch_v", platform),
                         Channel(tm, "yaw_v", platform));
    case GyroPlatform::kMidas:
      return ConvertMidas(gyro.midas, tm.t_s, Channel(tm, "roll_count", platform),
                          Channel(tm, "pitch_count", platform), Channel(tm, "yaw_count", platform));
    case GyroPlatform::kAcs: {
      AcsTelemetry a;
      a.roll_V = Channel(tm, "roll_v", platform);
      a.pitch_coarse_V = Channel(tm, "pitch_coarse_v", platform);
      a.yaw_coarse_V = Channel(tm, "yaw_coarse_v", platform);
      if (gyro.acs.model != AcsModel::k10390) {
        a.pitch_fine_V = Channel(tm, "pitch_fine_v", platform);
        a.yaw_fine_V = Channel(tm, "yaw_fine_v", platform);
      }
      return ConvertAcs(gyro.acs, tm.t_s, a);
    }
  }
  throw InputError("gyro: unknown platform");
}

Eigen::Matrix2d GyroAxisCovariance(const GyroReference& ref, const GyroAngles& g, double sigma) {
  const Eigen::Vector3d axis = AxisN(AttitudeNedFromGyro(ref, g));
  const ElAz e0 = ElAzFromN(axis);
  Eigen::Matrix2d J;
  const double h = 1e-6;
  for (int j = 0; j < 2; ++j) {
    GyroAngles p = g, m = g;
    (j == 0 ? p.pitch_rad : p.yaw_rad) += h;
    (j == 0 ? m.pitch_rad : m.yaw_rad) -= h;
    J.col(j) = (AxisTangent(AxisN(AttitudeNedFromGyro(ref, p)), e0) -
                AxisTangent(AxisN(AttitudeNedFromGyro(ref, m)), e0)) /
               (2.0 * h);
  }
  return sigma * sigma * J * J.transpose();
}

Eigen::Matrix3d InterpolateAttitude(const std::vector<AttitudeSample>& s, double t) {
  if (s.empty()) throw InputError("attitude interpolation: empty series");
  if (t <= s.front().t_s) return s.front().q_NED_B.toRotationMatrix();
  if (t >= s.back().t_s) return s.back().q_NED_B.toRotationMatrix();
  const auto it = std::upper_bound(s.begin(), s.end(), t, [](double v, const AttitudeSample& a) { return v < a.t_s; });
  const AttitudeSample& b = *it;
  const AttitudeSample& a = *(it - 1);
  const double f = (t - a.t_s) / (b.t_s - a.t_s);
  return a.q_NED_B.slerp(f, b.q_NED_B).normalized().toRotationMatrix();
}

GyroPipelineResult RunGyroPipeline(const FlightBundle& bundle, const GyroPipelineOptions& o) {
  const auto start = Clock::now();
  o.Check();
  const FlightConfig& config = bundle.config;
  if (!config.gyro) {
    throw InputError((config.source_path.empty() ? std::string("flight") : config.source_path) +
                     ": no `gyro:` section: this flight has no gyro platform");
  }
  if (!bundle.gyro || bundle.gyro->size() == 0) {
    throw InputError((bundle.dir.empty() ? std::string("bundle") : bundle.dir) + ": no " + config.gyro->file +
                     " (the gyro telemetry named by gyro.file)");
  }
  const GyroConfig& gc = *config.gyro;
  GyroPipelineResult r;
  r.platform = gc.platform;
  r.reference = gc.reference;
  r.series = ConvertGyroTelemetry(gc, *bundle.gyro);
  const std::vector<double>& t = r.series.t_s;

  const double t0 = o.t_begin_s >= 0.0 ? o.t_begin_s : config.segments.window.start_s;
  const double t1 = o.t_end_s >= 0.0 ? o.t_end_s : config.segments.window.end_s;
  const size_t a = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), t0 - 1e-9) - t.begin());
  size_t b = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), t1 + 1e-9) - t.begin());
  if (a >= b || b - a < 2) {
    throw InputError("gyro: fewer than 2 gyro samples in the window [" + std::to_string(t0) + ", " +
                     std::to_string(t1) + "] s (gyro.csv spans " + std::to_string(t.front()) + " to " +
                     std::to_string(t.back()) + " s)");
  }
  --b;  // inclusive
  r.first_index = a;
  r.last_index = b;
  r.t_begin_s = t[a];
  r.t_end_s = t[b];
  r.channels = {ReportOf("roll", r.series.roll, a, b), ReportOf("pitch", r.series.pitch, a, b),
                ReportOf("yaw", r.series.yaw, a, b)};

  // Attitude, probes.
  const double sigma = DegToRad(o.angle_noise_sigma_deg);
  const int step = std::max(1, static_cast<int>(std::lround(gc.sample_rate_hz / o.output_rate_hz)));
  const std::vector<NamedMounting>& probes = config.instruments.probes;
  AttitudeSolution& sol = r.attitude;
  sol.extra_names = {"gyro_roll_deg", "gyro_pitch_deg", "gyro_yaw_deg", "gyro_status"};
  for (const NamedMounting& p : probes) {
    sol.extra_names.push_back(p.name + "_el_deg");
    sol.extra_names.push_back(p.name + "_az_deg");
  }
  sol.extra_values.assign(sol.extra_names.size(), {});
  for (size_t k = a; k <= b; ++k) {
    const GyroAngles g = r.series.At(k);
    const Eigen::Matrix3d R = AttitudeNedFromGyro(r.reference, g);
    r.attitude_full.push_back(AttitudeSampleFromRotation(t[k], R));
    if ((k - a) % static_cast<size_t>(step) != 0) continue;
    SolutionAttitudeRow row;
    row.attitude = r.attitude_full.back();
    if (std::isfinite(sigma)) {
      const Eigen::Matrix2d P = GyroAxisCovariance(r.reference, g, sigma);
      row.cov_ee_rad2 = P(0, 0);
      row.cov_ea_rad2 = P(0, 1);
      row.cov_aa_rad2 = P(1, 1);
      row.sigma_axis_rad = std::sqrt(P(0, 0) + P(1, 1));
    } else {
      row.cov_ee_rad2 = row.cov_ea_rad2 = row.cov_aa_rad2 = row.sigma_axis_rad = NAN;
    }
    sol.rows.push_back(row);
    const int status = std::max({static_cast<int>(r.series.roll.status[k]), static_cast<int>(r.series.pitch.status[k]),
                                 static_cast<int>(r.series.yaw.status[k])});
    sol.extra_values[0].push_back(RadToDeg(g.roll_rad));
    sol.extra_values[1].push_back(RadToDeg(g.pitch_rad));
    sol.extra_values[2].push_back(RadToDeg(g.yaw_rad));
    sol.extra_values[3].push_back(status);
    const ProbeFrameN frame = ProbeFrameFromGyro(r.reference, g);
    for (size_t p = 0; p < probes.size(); ++p) {
      const ElAz e = ElAzFromN(ProbeDirectionN(frame, probes[p].mounting.lambda_rad, probes[p].mounting.mu_rad));
      sol.extra_values[4 + 2 * p].push_back(RadToDeg(e.el_rad));
      sol.extra_values[5 + 2 * p].push_back(RadToDeg(e.az_rad));
    }
  }

  // Refinement fits of pitch and yaw [deg].
  if (o.refine) {
    const int fstep = std::max(1, static_cast<int>(std::lround(gc.sample_rate_hz / o.refine_rate_hz)));
    std::vector<double> tf, pitch, yaw;
    for (size_t k = a; k <= b; k += static_cast<size_t>(fstep)) {
      tf.push_back(t[k]);
      pitch.push_back(RadToDeg(r.series.pitch.angle_rad[k]));
      yaw.push_back(RadToDeg(r.series.yaw.angle_rad[k]));
    }
    std::vector<TimeInterval> intervals;
    double s0 = r.t_begin_s;
    for (double cut : config.segments.boundaries_s) {
      if (cut > s0 && cut < r.t_end_s) {
        intervals.push_back({s0, cut});
        s0 = cut;
      }
    }
    intervals.push_back({s0, r.t_end_s});
    const std::pair<const char*, const std::vector<double>*> chans[2] = {{"pitch", &pitch}, {"yaw", &yaw}};
    for (const auto& [name, y] : chans) {
      GyroChannelFits f;
      f.name = name;
      f.points = tf.size();
      f.fourier = FitFourier(tf, *y, 0.0, true);
      f.fourier.fitted.clear();
      f.fourier_fixed = FitFourier(tf, *y, f.fourier.omega_rad_s, false);
      f.fourier_fixed.fitted.clear();
      f.linear = FitLinear(tf, *y);
      f.linear.fitted.clear();
      f.decision = DecideLinear(f.linear, f.fourier_fixed, tf.size());
      for (const TimeInterval& iv : intervals) {
        std::vector<double> ti, yi;
        for (size_t k = 0; k < tf.size(); ++k) {
          if (tf[k] >= iv.start_s && tf[k] <= iv.end_s) {
            ti.push_back(tf[k]);
            yi.push_back((*y)[k]);
          }
        }
        const int deg = std::min<int>(o.max_poly_degree, static_cast<int>(ti.size()) - 2);
        if (deg < 0) continue;
        f.intervals.push_back(iv);
        f.polynomials.push_back(FitPolynomial(ti, yi, deg));
      }
      r.fits.push_back(std::move(f));
    }
  }

  // Section 1.4.
  if (o.vehicle_study) {
    if (bundle.magnetometer.size() < 100) {
      r.vehicle_study_note = "no magnetometer samples";
    } else {
      try {
        r.vehicle_study = RunVehicleStudy(bundle, r.attitude_full, r.t_begin_s, r.t_end_s, VehicleStudyOptions{});
      } catch (const InputError& e) {
        r.vehicle_study_note = e.what();
      }
    }
  } else {
    r.vehicle_study_note = "not requested";
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

JsonValue GyroChannelsJson(const std::vector<GyroChannelReport>& channels) {
  JsonValue out = JsonValue::MakeArray();
  for (const GyroChannelReport& c : channels) {
    out.Push(JsonValue::MakeObject()
                 .Set("channel", c.name)
                 .Set("swaps", c.swaps)
                 .Set("swaps_top_to_bottom", c.swaps_up)
                 .Set("span_count_min", c.span_min)
                 .Set("span_count_max", c.span_max)
                 .Set("spikes", c.spikes)
                 .Set("out_of_range", c.out_of_range)
                 .Set("discontinuities", c.discontinuities)
                 .Set("fine_used", c.fine_used)
                 .Set("fine_minus_coarse_rms_deg", JsonValue::NumberOrNull(c.fine_minus_coarse_rms_deg)));
  }
  return out;
}

JsonValue GyroFitsJson(const std::vector<GyroChannelFits>& fits) {
  JsonValue out = JsonValue::MakeArray();
  for (const GyroChannelFits& f : fits) {
    JsonValue polys = JsonValue::MakeArray();
    for (size_t i = 0; i < f.polynomials.size(); ++i) {
      const PolynomialFit& p = f.polynomials[i];
      const PolynomialDegreeFit& m = p.degrees[static_cast<size_t>(p.min_rms_degree)];
      const PolynomialDegreeFit& bic = p.degrees[static_cast<size_t>(p.bic_degree)];
      polys.Push(JsonValue::MakeObject()
                     .Set("interval_s", JsonValue::NumberArray({f.intervals[i].start_s, f.intervals[i].end_s}))
                     .Set("max_degree", static_cast<int>(p.degrees.size()) - 1)
                     .Set("min_rms_degree", p.min_rms_degree)
                     .Set("min_rms", m.rms)
                     .Set("min_rms_coefficients_legendre", JsonValue::NumberArray(m.coefficients))
                     .Set("bic_degree", p.bic_degree)
                     .Set("bic_rms", bic.rms)
                     .Set("bic_coefficients_legendre", JsonValue::NumberArray(bic.coefficients)));
    }
    out.Push(JsonValue::MakeObject()
                 .Set("channel", f.name)
                 .Set("unit", "deg")
                 .Set("points", f.points)
                 .Set("fourier", FourierJson(f.fourier))
                 .Set("fourier_omega_fixed", FourierJson(f.fourier_fixed))
                 .Set("linear", JsonValue::MakeObject()
                                    .Set("A", f.linear.A)
                                    .Set("B", f.linear.B)
                                    .Set("rms", f.linear.rms)
                                    .Set("rho", f.linear.rho)
                                    .Set("stderr", JsonValue::MakeObject().Set("A", f.linear.se_A).Set("B", f.linear.se_B)))
                 .Set("prefer_linear", f.decision.prefer_linear)
                 .Set("decision", f.decision.reason)
                 .Set("polynomials", std::move(polys)));
  }
  return out;
}

void WriteGyroSolution(const FlightBundle& bundle, const GyroPipelineResult& r, const GyroPipelineOptions& o,
                       std::uint64_t seed, const std::string& out_dir, const AttitudeSolution* attitude,
                       const std::vector<std::pair<std::string, JsonValue>>& extra) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir + ": cannot create the solution folder: " + ec.message());
  const AttitudeSolution& att = attitude ? *attitude : r.attitude;
  WriteAttitudeCsv((fs::path(out_dir) / kAttitudeCsvName).string(), att);
  WriteSolutionAngles(bundle, att, (fs::path(out_dir) / kAnglesCsvName).string());
  if (r.vehicle_study) WriteVehicleStudyCsv((fs::path(out_dir) / kVehicleStudyCsvName).string(), *r.vehicle_study);

  JsonValue summary = SummaryProvenance(bundle.config, seed);
  summary.Set("method", attitude ? "gyro+magnetometer fusion" : "gyro")
      .Set("platform", GyroPlatformName(r.platform))
      .Set("window_s", JsonValue::NumberArray({r.t_begin_s, r.t_end_s}))
      .Set("gyro_samples", static_cast<unsigned long>(r.last_index - r.first_index + 1))
      .Set("reference", JsonValue::MakeObject()
                            .Set("launch_elevation_deg", RadToDeg(r.reference.launch_el_rad))
                            .Set("launch_azimuth_deg", RadToDeg(r.reference.launch_az_rad))
                            .Set("notch_angle_deg", RadToDeg(r.reference.notch_angle_rad))
                            .Set("rail_angle_deg", RadToDeg(r.reference.rail_angle_rad))
                            .Set("tdc_from_rail_deg", RadToDeg(r.reference.tdc_from_rail_rad)))
      .Set("conversion", GyroChannelsJson(r.channels))
      .Set("sigma", std::isfinite(o.angle_noise_sigma_deg)
                        ? JsonValue("axis covariance from the gimbal angle noise " +
                                    FormatRoundTrip(o.angle_noise_sigma_deg) + " deg (pitch, yaw independent)")
                        : JsonValue("no gimbal angle noise given: sigma columns empty"))
      .Set("fits", GyroFitsJson(r.fits));
  if (r.vehicle_study) summary.Set("vehicle_study", VehicleStudyJson(*r.vehicle_study));
  else summary.Set("vehicle_study", JsonValue::MakeObject().Set("not_run", r.vehicle_study_note));
  for (const auto& [k, v] : extra) summary.Set(k, v);
  summary.Set("timing_s", JsonValue::MakeObject().Set("pipeline", r.seconds));
  WriteSummaryJson((fs::path(out_dir) / "summary.json").string(), summary);
}

std::string GyroPipelineText(const GyroPipelineResult& r) {
  std::ostringstream out;
  char buf[320];
  std::snprintf(buf, sizeof buf, "gyro platform %s: %zu samples over %.2f-%.2f s\n",
                GyroPlatformName(r.platform).c_str(), r.last_index - r.first_index + 1, r.t_begin_s, r.t_end_s);
  out << buf;
  for (const GyroChannelReport& c : r.channels) {
    std::snprintf(buf, sizeof buf, "  %-5s swaps/wraps %zu (span count %d..%d), spikes %zu, out of range %zu%s\n",
                  c.name.c_str(), c.swaps, c.span_min, c.span_max, c.spikes, c.out_of_range,
                  c.fine_used ? (", fine used " + std::to_string(c.fine_used)).c_str() : "");
    out << buf;
  }
  for (const GyroChannelFits& f : r.fits) {
    std::snprintf(buf, sizeof buf,
                  "  %-5s Fourier A %.4f B %.6f C %.4f D %.4f w %.5f rad/s (period %.3f s), RMS %.3f deg; "
                  "linear rho %.3f RMS %.3f deg: %s\n",
                  f.name.c_str(), f.fourier.A, f.fourier.B, f.fourier.C, f.fourier.D, f.fourier.omega_rad_s,
                  2 * kPi / f.fourier.omega_rad_s, f.fourier.rms, f.linear.rho, f.linear.rms,
                  f.decision.prefer_linear ? "prefer linear" : "prefer Fourier");
    out << buf;
    for (size_t i = 0; i < f.polynomials.size(); ++i) {
      const PolynomialFit& p = f.polynomials[i];
      std::snprintf(buf, sizeof buf, "        poly [%.1f, %.1f] s: min-RMS degree %d (%.3f deg), BIC degree %d (%.3f deg)\n",
                    f.intervals[i].start_s, f.intervals[i].end_s, p.min_rms_degree,
                    p.degrees[static_cast<size_t>(p.min_rms_degree)].rms, p.bic_degree,
                    p.degrees[static_cast<size_t>(p.bic_degree)].rms);
      out << buf;
    }
  }
  if (r.vehicle_study) {
    out << "  vehicle study (section 1.4), T_gen - T_meas:\n";
    for (const VehicleStudyChannel& c : r.vehicle_study->channels) {
      std::snprintf(buf, sizeof buf, "    %s %-7s %3zu pairs, mean %+.4f s, RMS %.4f s, phase %+.2f deg\n",
                    c.channel.c_str(), c.kind == ExtremumKind::kMaximum ? "maxima" : "minima", c.rows.size(),
                    c.mean_offset_s, c.rms_offset_s, c.mean_phase_deg);
      out << buf;
    }
  } else {
    out << "  vehicle study not run: " << r.vehicle_study_note << "\n";
  }
  return out.str();
}

}  // namespace spinaxis
