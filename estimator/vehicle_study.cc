// \brief Section 1.4 vehicle study (see vehicle_study.h).
#include "estimator/vehicle_study.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "estimator/csv.h"
#include "estimator/environment.h"
#include "estimator/gyro_pipeline.h"
#include "estimator/preprocess.h"
#include "estimator/signal.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/magnetometer_model.h"

namespace spinaxis {
namespace {

double MedianOf(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(m), v.end());
  return v[m];
}

// Proper extrema as records with Delta T to the next one (the last repeats the previous).
std::vector<legacy::ExtremumRecord> Records(const ExtremaResult& r) {
  std::vector<legacy::ExtremumRecord> out;
  for (const Extremum& e : r.extrema) {
    if (!e.proper) continue;
    legacy::ExtremumRecord rec;
    rec.t_s = e.t_s;
    rec.value_deg = e.value;
    out.push_back(rec);
  }
  for (size_t i = 0; i < out.size(); ++i) {
    if (i + 1 < out.size()) out[i].delta_t_s = out[i + 1].t_s - out[i].t_s;
    else if (i > 0) out[i].delta_t_s = out[i - 1].delta_t_s;
  }
  // A single record has no period: drop it (PhaseShiftTable needs Delta T > 0).
  out.erase(std::remove_if(out.begin(), out.end(), [](const legacy::ExtremumRecord& r) { return !(r.delta_t_s > 0.0); }),
            out.end());
  return out;
}

}  // namespace

void VehicleStudyOptions::Check() const {
  auto fail = [](const std::string& w) { throw InputError("vehicle study options: " + w); };
  if (!(lowpass_cutoff_hz > 0.0 && std::isfinite(lowpass_cutoff_hz))) fail("lowpass_cutoff_hz must be > 0");
  if (lowpass_half_taps < 1 || lowpass_half_taps > 1000) fail("lowpass_half_taps must be in [1, 1000]");
  if (decimation < 1 || decimation > 1000) fail("decimation must be in [1, 1000]");
  if (!(tolerance > 0.0 && tolerance < 1.0)) fail("tolerance must be in (0, 1)");
}

VehicleStudy RunVehicleStudy(const FlightBundle& bundle, const std::vector<AttitudeSample>& attitude,
                             double t0, double t1, const VehicleStudyOptions& o) {
  o.Check();
  if (attitude.empty()) throw InputError("vehicle study: the attitude history is empty");
  if (!(t1 > t0)) throw InputError("vehicle study: the window must have t_end > t_begin");
  const FlightConfig& config = bundle.config;
  const MagnetometerSamples& mag = bundle.magnetometer;
  if (mag.size() < 100) throw InputError("vehicle study: fewer than 100 magnetometer samples");
  t0 = std::max(t0, attitude.front().t_s);
  t1 = std::min(t1, attitude.back().t_s);

  std::shared_ptr<const Trajectory> trajectory = BundleTrajectory(bundle);
  const Environment env(config, trajectory);
  const EnvironmentTable table(env, std::max(t0 - 1.0, trajectory->StartTime()),
                               std::min(t1 + 1.0, trajectory->EndTime()), 0.05);

  // Measured: volts -> mG, low-pass, decimate.
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  const CalibratedMagnetometer cal = CalibrateMagnetometer(curve, mag);
  std::vector<double> dts;
  for (size_t i = 1; i < mag.size(); i += 97) dts.push_back(mag.t_s[i] - mag.t_s[i - 1]);
  const double dt = MedianOf(dts);
  const int half = o.lowpass_half_taps;
  const std::vector<double> kernel = LowpassKernel(o.lowpass_cutoff_hz, 1.0 / dt, half);
  const CalibratedChannel* ch[3] = {&cal.x, &cal.y, &cal.z};
  MagnetometerParams mp;
  mp.lambda_rad = {config.instruments.magnetometer_x.lambda_rad, config.instruments.magnetometer_y.lambda_rad,
                   config.instruments.magnetometer_z.lambda_rad};
  mp.mu_rad = {config.instruments.magnetometer_x.mu_rad, config.instruments.magnetometer_y.mu_rad,
               config.instruments.magnetometer_z.mu_rad};
  const Eigen::Matrix3d axes_B = MagnetometerAxesB(mp);

  std::vector<double> t;
  std::vector<std::vector<double>> meas(3), pred(3);
  const size_t n = mag.size();
  const size_t h = static_cast<size_t>(half);
  size_t i = static_cast<size_t>(std::lower_bound(mag.t_s.begin(), mag.t_s.end(), t0) - mag.t_s.begin());
  i = std::max(i, h);
  for (; i + h < n && mag.t_s[i] <= t1; i += static_cast<size_t>(o.decimation)) {
    if (std::abs(mag.t_s[i + h] - mag.t_s[i - h] - 2.0 * half * dt) > 0.5 * dt) continue;  // a gap
    bool bad = false;
    for (size_t j = i - h; j <= i + h && !bad; ++j) bad = cal.any_out_of_range[j] != 0;
    if (bad) continue;
    const Eigen::Vector3d f_N = table.FieldN(mag.t_s[i]);
    const double norm = f_N.norm();
    const Eigen::Matrix3d R = InterpolateAttitude(attitude, mag.t_s[i]);
    const Eigen::Vector3d s_mG = axes_B * BodyFromNeu(R, f_N);
    t.push_back(mag.t_s[i]);
    for (int c = 0; c < 3; ++c) {
      double v = 0.0;
      for (int k = -half; k <= half; ++k) v += kernel[static_cast<size_t>(k + half)] * ch[c]->field_mG[i + k];
      meas[c].push_back(RadToDeg(std::acos(std::clamp(v / norm, -1.0, 1.0))));
      pred[c].push_back(RadToDeg(std::acos(std::clamp(s_mG(c) / norm, -1.0, 1.0))));
    }
  }
  if (t.size() < 100) {
    throw InputError("vehicle study: fewer than 100 usable magnetometer samples in [" + std::to_string(t0) + ", " +
                     std::to_string(t1) + "] s");
  }
  VehicleStudy study;
  study.t_begin_s = t.front();
  study.t_end_s = t.back();
  study.samples_used = t.size();

  BiasOptions bo;
  for (const TimeInterval& w : config.segments.bias_windows) {
    const TimeInterval c{std::max(w.start_s, study.t_begin_s), std::min(w.end_s, study.t_end_s + 1e-9)};
    if (c.end_s - c.start_s > 1.0) bo.windows.push_back(c);
  }
  if (bo.windows.empty()) bo.windows.push_back({study.t_begin_s, study.t_end_s + 1e-9});
  const char* names[3] = {"x", "y", "z"};
  for (int c = 0; c < (o.lateral ? 3 : 1); ++c) {
    std::vector<double> bias_m, bias_p;
    try {
      bias_m = FitBiasQuadratic(t, meas[c], bo).AtTimes(t);
      bias_p = FitBiasQuadratic(t, pred[c], bo).AtTimes(t);
    } catch (const InputError&) {  // a window without samples (gaps): one window
      BiasOptions one;
      one.windows.push_back({study.t_begin_s, study.t_end_s + 1e-9});
      bias_m = FitBiasQuadratic(t, meas[c], one).AtTimes(t);
      bias_p = FitBiasQuadratic(t, pred[c], one).AtTimes(t);
    }
    for (ExtremumKind kind : {ExtremumKind::kMaximum, ExtremumKind::kMinimum}) {
      ExtremaOptions eo;
      eo.kind = kind;
      eo.choose_k = true;
      eo.tolerance = o.tolerance;
      VehicleStudyChannel vc;
      vc.channel = names[c];
      vc.kind = kind;
      vc.measured = Records(FindExtrema(t, meas[c], bias_m, eo));
      vc.generated = Records(FindExtrema(t, pred[c], bias_p, eo));
      if (!vc.measured.empty() && !vc.generated.empty()) vc.rows = legacy::PhaseShiftTable(vc.measured, vc.generated);
      double s = 0.0, s2 = 0.0, sp = 0.0;
      for (const legacy::PhaseShiftRow& r : vc.rows) {
        const double signed_chi = r.chi_deg > 180.0 ? r.chi_deg - 360.0 : r.chi_deg;
        const double off = signed_chi / 360.0 * r.measured.delta_t_s;
        s += off;
        s2 += off * off;
        sp += signed_chi;
        if (r.relation == legacy::PhaseRelation::kPredictedLagsOrCoincides) ++vc.predicted_lags;
      }
      if (!vc.rows.empty()) {
        const double m = static_cast<double>(vc.rows.size());
        vc.mean_offset_s = s / m;
        vc.rms_offset_s = std::sqrt(s2 / m);
        vc.mean_phase_deg = sp / m;
      }
      study.channels.push_back(std::move(vc));
    }
  }
  return study;
}

void WriteVehicleStudyCsv(const std::string& path, const VehicleStudy& study) {
  const std::vector<std::string> header = {"channel", "kind",  "t_meas_s", "value_meas_deg", "delta_t_meas_s",
                                           "t_gen_s", "value_gen_deg", "delta_t_gen_s", "chi_deg",
                                           "predicted_lags", "lag_deg"};
  std::vector<std::vector<double>> cols(header.size());
  for (const VehicleStudyChannel& c : study.channels) {
    const double channel = c.channel == "x" ? 0.0 : c.channel == "y" ? 1.0 : 2.0;
    for (const legacy::PhaseShiftRow& r : c.rows) {
      const double v[] = {channel,
                          c.kind == ExtremumKind::kMaximum ? 1.0 : -1.0,
                          r.measured.t_s,
                          r.measured.value_deg,
                          r.measured.delta_t_s,
                          r.generated.t_s,
                          r.generated.value_deg,
                          r.generated.delta_t_s,
                          r.chi_deg,
                          r.relation == legacy::PhaseRelation::kPredictedLagsOrCoincides ? 1.0 : 0.0,
                          r.lag_deg};
      for (size_t k = 0; k < header.size(); ++k) cols[k].push_back(v[k]);
    }
  }
  WriteCsvAtomic(path, header, cols);
}

JsonValue VehicleStudyJson(const VehicleStudy& study) {
  JsonValue channels = JsonValue::MakeArray();
  for (const VehicleStudyChannel& c : study.channels) {
    channels.Push(JsonValue::MakeObject()
                      .Set("channel", c.channel)
                      .Set("kind", c.kind == ExtremumKind::kMaximum ? "maximum" : "minimum")
                      .Set("measured", c.measured.size())
                      .Set("generated", c.generated.size())
                      .Set("pairs", c.rows.size())
                      .Set("mean_offset_s", JsonValue::NumberOrNull(c.mean_offset_s))
                      .Set("rms_offset_s", JsonValue::NumberOrNull(c.rms_offset_s))
                      .Set("mean_phase_deg", JsonValue::NumberOrNull(c.mean_phase_deg))
                      .Set("predicted_lags", c.predicted_lags));
  }
  return JsonValue::MakeObject()
      .Set("window_s", JsonValue::NumberArray({study.t_begin_s, study.t_end_s}))
      .Set("samples_used", study.samples_used)
      .Set("quantity", "angle between each magnetometer axis and the field [deg] (x: magnetic pitch)")
      .Set("offset_note", "offset = T_gen - T_meas taken within half a period; > 0: predicted lags")
      .Set("channels", std::move(channels));
}

}  // namespace spinaxis
