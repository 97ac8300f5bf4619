// \brief Photometers: response, simulated series and the peak reader (see photometer.h).
#include "models/photometer.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "models/errors.h"

namespace spinaxis {
namespace {

[[noreturn]] void Fail(const std::string& where, const std::string& what, double value,
                       const std::string& need) {
  std::ostringstream msg;
  msg << where << ": " << what << " = " << value << "; " << need;
  throw InputError(msg.str());
}

}  // namespace

void PhotometerParams::Check() const {
  const std::string where = "photometer '" + name + "'";
  if (!(lambda_rad >= 0.0 && lambda_rad <= kPi)) Fail(where, "lambda [rad]", lambda_rad, "need 0 <= lambda <= pi");
  if (!std::isfinite(mu_rad)) Fail(where, "mu [rad]", mu_rad, "need a finite azimuth");
  if (!(fwhm_rad > 0.0)) Fail(where, "FWHM [rad]", fwhm_rad, "need a value > 0");
  if (!(cutoff_rad > fwhm_rad && cutoff_rad <= kPi)) {
    Fail(where, "cutoff [rad]", cutoff_rad, "need FWHM < cutoff <= pi");
  }
  if (!std::isfinite(background)) Fail(where, "background", background, "need a finite value");
  if (!(brightness >= 0.0 && std::isfinite(brightness))) Fail(where, "brightness", brightness, "need a finite value >= 0");
  if (!(noise_sigma >= 0.0 && std::isfinite(noise_sigma))) Fail(where, "noise sigma", noise_sigma, "need a finite value >= 0");
  if (!(sample_rate_hz > 0.0 && std::isfinite(sample_rate_hz))) {
    Fail(where, "sample rate [Hz]", sample_rate_hz, "need a finite value > 0");
  }
}

PhotometerParams PhotometerParams::A09209_1_2750A() {
  PhotometerParams p;
  p.name = "p2750";
  p.lambda_rad = 85.0 * kDegToRad;
  return p;
}

PhotometerParams PhotometerParams::A09209_1_2600A() {
  PhotometerParams p;
  p.name = "p2600";
  p.lambda_rad = 80.0 * kDegToRad;
  return p;
}

void PhotometerPeakOptions::Check() const {
  const std::string where = "photometer peak reader";
  if (!std::isfinite(threshold)) Fail(where, "threshold", threshold, "need a finite value");
  if (!(min_separation_s >= 0.0 && std::isfinite(min_separation_s))) {
    Fail(where, "min separation [s]", min_separation_s, "need a finite value >= 0");
  }
  if (!std::isfinite(tilt_toward_nose_rad)) Fail(where, "tilt [rad]", tilt_toward_nose_rad, "need a finite value");
  if (!(sigma_angle_rad >= 0.0 && std::isfinite(sigma_angle_rad))) {
    Fail(where, "angle sigma [rad]", sigma_angle_rad, "need a finite value >= 0");
  }
  if (!(sigma_t_s >= 0.0 && std::isfinite(sigma_t_s))) Fail(where, "time sigma [s]", sigma_t_s, "need a finite value >= 0");
}

double PhotometerTiltTowardNoseRad(const PhotometerParams& photometer, const LunarSensorParams& lunar) {
  const double d_mu = WrapPi(photometer.mu_rad - lunar.mu_rad);
  if (std::abs(d_mu) > 1e-6) {
    Fail("photometer '" + photometer.name + "'", "azimuth minus the lunar sensor's [rad]", d_mu,
         "the peak reading needs the photometer at the lunar sensor's azimuth (section 2.2)");
  }
  return lunar.lambda_rad - photometer.lambda_rad;
}

Photometer::Photometer(const PhotometerParams& params) : params_(params) { params_.Check(); }

double Photometer::Response(double off_axis_rad) const {
  const double a = std::abs(off_axis_rad);
  if (!(a < params_.cutoff_rad)) return 0.0;
  const double k = 4.0 * std::log(2.0) / (params_.fwhm_rad * params_.fwhm_rad);
  const double g_cut = std::exp(-k * params_.cutoff_rad * params_.cutoff_rad);
  return (std::exp(-k * a * a) - g_cut) / (1.0 - g_cut);
}

double Photometer::OffAxisAngleRad(const Eigen::Vector3d& moon_B) const {
  const Eigen::Vector3d p_B = AxisB();
  return std::atan2(p_B.cross(moon_B).norm(), p_B.dot(moon_B));
}

double Photometer::Intensity(const Eigen::Vector3d& moon_B) const {
  return params_.background + params_.brightness * Response(OffAxisAngleRad(moon_B));
}

std::vector<double> Photometer::SampleSeries(const AttitudeFunction& R_NED_B_at,
                                             const DirectionNeuFunction& moon_N_at, double t_start_s,
                                             std::size_t count, std::mt19937_64& rng) const {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<double> out;
  out.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const double t = t_start_s + static_cast<double>(k) / params_.sample_rate_hz;
    const Eigen::Vector3d moon_N = moon_N_at(t);
    const double norm = moon_N.norm();
    if (!(norm > 0.0 && std::isfinite(norm))) {
      std::ostringstream msg;
      msg << "photometer '" << params_.name << "': the Moon direction at t = " << t
          << " s is zero or not finite";
      throw ComputationError(msg.str());
    }
    const double z = normal(rng);
    out.push_back(Intensity(BodyFromNeu(R_NED_B_at(t), moon_N)) + params_.noise_sigma * z);
  }
  return out;
}

std::vector<LunarAngleMeasurement> ReadPhotometerPeaks(const std::vector<double>& t_s,
                                                       const std::vector<double>& intensity,
                                                       const PhotometerPeakOptions& options) {
  options.Check();
  if (t_s.size() != intensity.size()) {
    std::ostringstream msg;
    msg << "photometer peak reader: " << t_s.size() << " times but " << intensity.size()
        << " intensities";
    throw InputError(msg.str());
  }
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i]) || (i > 0 && !(t_s[i] > t_s[i - 1]))) {
      std::ostringstream msg;
      msg << "photometer peak reader: sample " << i + 1 << " time " << t_s[i]
          << " s is not finite or not after the previous sample";
      throw InputError(msg.str());
    }
  }
  const std::size_t n = t_s.size();
  std::vector<LunarAngleMeasurement> out;
  std::size_t i = 0;
  while (i < n) {
    if (!(intensity[i] > options.threshold)) {
      ++i;
      continue;
    }
    // A peak: above-threshold runs joined while the gap to the next run is < min_separation_s.
    std::size_t best = i, last_above = i;
    std::size_t j = i;
    while (j < n) {
      if (intensity[j] > options.threshold) {
        if (intensity[j] > intensity[best]) best = j;
        last_above = j;
        ++j;
      } else if (t_s[j] - t_s[last_above] < options.min_separation_s) {
        ++j;
      } else {
        break;
      }
    }
    // Sub-sample vertex of the parabola through the best sample and its neighbours.
    double t_peak = t_s[best];
    if (best > 0 && best + 1 < n) {
      const double t0 = t_s[best - 1], t1 = t_s[best], t2 = t_s[best + 1];
      const double y0 = intensity[best - 1], y1 = intensity[best], y2 = intensity[best + 1];
      const double d01 = (y1 - y0) / (t1 - t0), d12 = (y2 - y1) / (t2 - t1);
      const double curvature = (d12 - d01) / (t2 - t0);  // half the second derivative
      if (curvature < 0.0) {
        const double vertex = 0.5 * (t0 + t1) - d01 / (2.0 * curvature);
        t_peak = std::clamp(vertex, t0, t2);
      }
    }
    LunarAngleMeasurement m;
    m.t_s = t_peak;
    m.angle_rad = options.tilt_toward_nose_rad;
    m.sigma_angle_rad = options.sigma_angle_rad;
    m.sigma_t_s = options.sigma_t_s;
    m.peak_intensity = intensity[best];
    out.push_back(m);
    i = last_above + 1;
  }
  return out;
}

}  // namespace spinaxis
