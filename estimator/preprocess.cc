// \brief Vendor calibration, bias B(t) and phase shifting of the magnetometers (see preprocess.h).
#include "estimator/preprocess.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "models/errors.h"

namespace spinaxis {

// ---- Vendor calibration ----

CalibratedChannel CalibrateChannel(const VendorCurve& curve, const std::vector<double>& volts_V) {
  CalibratedChannel out;
  out.field_mG.resize(volts_V.size());
  out.out_of_range.assign(volts_V.size(), 0);
  VendorCurveInverseMemo memo(curve);  // the telemetry's quantised volts
  for (size_t i = 0; i < volts_V.size(); ++i) {
    bool flagged = false;
    out.field_mG[i] = memo.FieldFromVolts(volts_V[i], &flagged);
    if (flagged) {
      out.out_of_range[i] = 1;
      ++out.out_of_range_count;
    }
  }
  return out;
}

VendorCurve VendorCurveFromConfig(const VendorCalibration& calibration) {
  return VendorCurve(calibration.field_mG, calibration.volts);
}

CalibratedMagnetometer CalibrateMagnetometer(const VendorCurve& curve,
                                             const MagnetometerSamples& samples) {
  const size_t n = samples.t_s.size();
  if (samples.x_v.size() != n || samples.y_v.size() != n || samples.z_v.size() != n) {
    std::ostringstream msg;
    msg << "magnetometer samples: " << n << " times but " << samples.x_v.size() << " X, "
        << samples.y_v.size() << " Y and " << samples.z_v.size() << " Z voltages";
    throw InputError(msg.str());
  }
  CalibratedMagnetometer out;
  out.t_s = samples.t_s;
  out.x = CalibrateChannel(curve, samples.x_v);
  out.y = CalibrateChannel(curve, samples.y_v);
  out.z = CalibrateChannel(curve, samples.z_v);
  out.any_out_of_range.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    if (out.x.out_of_range[i] || out.y.out_of_range[i] || out.z.out_of_range[i]) {
      out.any_out_of_range[i] = 1;
      ++out.any_out_of_range_count;
    }
  }
  return out;
}

// ---- Bias ----

void BiasOptions::Check() const {
  if (windows.empty()) {
    throw InputError("bias: at least one bias window is needed (segments.bias_windows_s)");
  }
  for (size_t j = 0; j < windows.size(); ++j) {
    const TimeInterval& w = windows[j];
    if (!std::isfinite(w.start_s) || !std::isfinite(w.end_s) || !(w.start_s < w.end_s)) {
      std::ostringstream msg;
      msg << "bias window " << j << ": [" << w.start_s << ", " << w.end_s
          << ") s must be finite with start < end";
      throw InputError(msg.str());
    }
  }
  if (decimation < 1) {
    throw InputError("bias: decimation must be >= 1 (2 = every other sample, as the report), got " +
                     std::to_string(decimation));
  }
}

std::vector<double> BiasQuadratic::AtTimes(const std::vector<double>& t_s) const {
  std::vector<double> out(t_s.size());
  for (size_t i = 0; i < t_s.size(); ++i) out[i] = (*this)(t_s[i]);
  return out;
}

std::vector<BiasWindowMean> BiasWindowMeans(const std::vector<double>& t_s,
                                            const std::vector<double>& values,
                                            const BiasOptions& options,
                                            const std::vector<uint8_t>& mask) {
  options.Check();
  if (values.size() != t_s.size() || (!mask.empty() && mask.size() != t_s.size())) {
    std::ostringstream msg;
    msg << "bias: " << t_s.size() << " times, " << values.size() << " values and " << mask.size()
        << " mask entries; the lengths must agree (mask may be empty)";
    throw InputError(msg.str());
  }
  std::vector<BiasWindowMean> means;
  means.reserve(options.windows.size());
  const size_t step = static_cast<size_t>(options.decimation);
  for (const TimeInterval& w : options.windows) {
    BiasWindowMean m;
    m.window = w;
    // Times are increasing: start at the first sample >= start.
    const size_t first =
        static_cast<size_t>(std::lower_bound(t_s.begin(), t_s.end(), w.start_s) - t_s.begin());
    double sum_t = 0.0, sum_v = 0.0;
    for (size_t i = first; i < t_s.size() && t_s[i] < w.end_s; ++i) {
      if (i % step != 0) continue;
      if ((!mask.empty() && mask[i]) || !std::isfinite(values[i])) continue;
      sum_t += t_s[i];
      sum_v += values[i];
      ++m.n;
    }
    if (m.n == 0) {
      std::ostringstream msg;
      msg << "bias window [" << w.start_s << ", " << w.end_s << ") s holds no usable sample";
      if (t_s.empty()) {
        msg << " (the series is empty)";
      } else {
        msg << " (the series spans [" << t_s.front() << ", " << t_s.back()
            << "] s; flagged and non-finite samples are skipped)";
      }
      msg << "; change segments.bias_windows_s";
      throw InputError(msg.str());
    }
    m.mean_t_s = sum_t / static_cast<double>(m.n);
    m.mean_value = sum_v / static_cast<double>(m.n);
    means.push_back(m);
  }
  return means;
}

BiasQuadratic BiasQuadraticFromMeans(const std::vector<BiasWindowMean>& means) {
  if (means.empty()) throw InputError("bias: no window means to fit");
  BiasQuadratic q;
  q.windows = means;
  const int m = static_cast<int>(means.size());
  q.degree = std::min(2, m - 1);
  // Centred, scaled time for conditioning: s = (t - t_ref) / scale.
  double t_ref = 0.0;
  for (const auto& w : means) t_ref += w.mean_t_s;
  t_ref /= m;
  double scale = 0.0;
  for (const auto& w : means) scale = std::max(scale, std::abs(w.mean_t_s - t_ref));
  if (!(scale > 0.0)) scale = 1.0;
  Eigen::MatrixXd V(m, q.degree + 1);
  Eigen::VectorXd b(m);
  for (int j = 0; j < m; ++j) {
    const double s = (means[j].mean_t_s - t_ref) / scale;
    double p = 1.0;
    for (int d = 0; d <= q.degree; ++d, p *= s) V(j, d) = p;
    b(j) = means[j].mean_value;
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(V);
  qr.setThreshold(1e-10);
  if (qr.rank() < q.degree + 1) {
    std::ostringstream msg;
    msg << "bias: the mean times of the windows [s] (";
    for (int j = 0; j < m; ++j) msg << (j ? ", " : "") << means[j].mean_t_s;
    msg << ") do not determine a degree-" << q.degree
        << " polynomial (two windows with the same mean time); use distinct bias windows";
    throw ComputationError(msg.str());
  }
  const Eigen::VectorXd c = qr.solve(b);
  // B = c0 + c1 s + c2 s^2 with s = (t - r) / scale  ->  a t^2 + b t + c.
  const double c0 = c(0);
  const double c1 = q.degree >= 1 ? c(1) / scale : 0.0;
  const double c2 = q.degree >= 2 ? c(2) / (scale * scale) : 0.0;
  q.a = c2;
  q.b = c1 - 2.0 * c2 * t_ref;
  q.c = c0 - c1 * t_ref + c2 * t_ref * t_ref;
  return q;
}

BiasQuadratic FitBiasQuadratic(const std::vector<double>& t_s, const std::vector<double>& values,
                               const BiasOptions& options, const std::vector<uint8_t>& mask) {
  return BiasQuadraticFromMeans(BiasWindowMeans(t_s, values, options, mask));
}

// ---- Phase shifting ----

PhaseShift PhaseShiftFromMountings(const Mounting& magnetometer_y, const Mounting& magnetometer_z,
                                   const Mounting& lunar_sensor) {
  const Eigen::Vector3d y_B = magnetometer_y.AxisB().normalized();
  const Eigen::Vector3d z_B = magnetometer_z.AxisB().normalized();
  const Eigen::Vector3d s_B = lunar_sensor.AxisB().normalized();
  const Eigen::Vector3d yz_B = y_B.cross(z_B);
  if (yz_B.norm() < 1e-6) {
    throw InputError(
        "phase shift: the Y and Z magnetometer axes are parallel (instruments.magnetometer_y, "
        "magnetometer_z); they must span a plane");
  }
  const Eigen::Vector3d n_B = yz_B.normalized();  // + from Y toward Z
  // Projection of the sensor axis onto span(Y, Z): p_y Y + p_z Z with Gram [1 c; c 1] p = [Y.s;
  // Z.s].
  Eigen::Matrix2d gram;
  const double c = y_B.dot(z_B);
  gram << 1.0, c, c, 1.0;
  const Eigen::Vector2d p = gram.inverse() * Eigen::Vector2d(y_B.dot(s_B), z_B.dot(s_B));
  const Eigen::Vector3d up_B = p(0) * y_B + p(1) * z_B;
  const double up_norm = up_B.norm();
  if (up_norm < 1e-6) {
    throw InputError(
        "phase shift: the lunar sensor axis is perpendicular to the plane of the Y and Z "
        "magnetometers; no combination of H_y and H_z measures the field along it");
  }
  PhaseShift ps;
  ps.u_axis_B = up_B / up_norm;
  ps.coef_y = p(0) / up_norm;
  ps.coef_z = p(1) / up_norm;
  ps.chi_rad = std::atan2(y_B.cross(ps.u_axis_B).dot(n_B), y_B.dot(ps.u_axis_B));
  ps.sensor_out_of_plane_rad = std::acos(std::clamp(ps.u_axis_B.dot(s_B), -1.0, 1.0));
  ps.y_z_nonorthogonality_rad = std::abs(0.5 * kPi - std::acos(std::clamp(c, -1.0, 1.0)));
  return ps;
}

std::vector<double> PhaseShiftedChannel(const PhaseShift& shift, const std::vector<double>& h_y,
                                        const std::vector<double>& h_z) {
  if (h_y.size() != h_z.size()) {
    std::ostringstream msg;
    msg << "phase shift: " << h_y.size() << " Y samples but " << h_z.size() << " Z samples";
    throw InputError(msg.str());
  }
  std::vector<double> u(h_y.size());
  for (size_t i = 0; i < u.size(); ++i) u[i] = shift.coef_y * h_y[i] + shift.coef_z * h_z[i];
  return u;
}

// ---- The chain ----

PreprocessOptions DefaultPreprocessOptions(const FlightConfig& config) {
  PreprocessOptions o;
  o.bias.windows = config.segments.bias_windows;
  o.bias.decimation = 1;
  return o;
}

PreprocessedMagnetometer PreprocessMagnetometer(const MagnetometerSamples& samples,
                                                const FlightConfig& config,
                                                const PreprocessOptions& options) {
  options.bias.Check();
  PreprocessedMagnetometer out;
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  out.calibrated = CalibrateMagnetometer(curve, samples);
  if (options.correction) {
    out.x_mG = options.correction->Apply(0, out.calibrated.x.field_mG);
    out.y_mG = options.correction->Apply(1, out.calibrated.y.field_mG);
    out.z_mG = options.correction->Apply(2, out.calibrated.z.field_mG);
  } else {
    out.x_mG = out.calibrated.x.field_mG;
    out.y_mG = out.calibrated.y.field_mG;
    out.z_mG = out.calibrated.z.field_mG;
  }
  out.phase_shift =
      PhaseShiftFromMountings(config.instruments.magnetometer_y, config.instruments.magnetometer_z,
                              config.instruments.lunar_sensor);
  out.u_mG = PhaseShiftedChannel(out.phase_shift, out.y_mG, out.z_mG);
  const auto& t = out.calibrated.t_s;
  out.bias_x = FitBiasQuadratic(t, out.x_mG, options.bias, out.calibrated.x.out_of_range);
  out.bias_y = FitBiasQuadratic(t, out.y_mG, options.bias, out.calibrated.y.out_of_range);
  out.bias_z = FitBiasQuadratic(t, out.z_mG, options.bias, out.calibrated.z.out_of_range);
  std::vector<uint8_t> yz_mask(t.size(), 0);
  for (size_t i = 0; i < t.size(); ++i) {
    yz_mask[i] = out.calibrated.y.out_of_range[i] || out.calibrated.z.out_of_range[i];
  }
  out.bias_u = FitBiasQuadratic(t, out.u_mG, options.bias, yz_mask);
  return out;
}

}  // namespace spinaxis
