// \brief Magnetometer chain: telemetry word, quantisation and the seeded stochastic sampler.
#include "models/magnetometer_model.h"

#include <algorithm>
#include <utility>

namespace spinaxis {

void TelemetryWord::Check() const {
  if (bits < 0 || bits > 24) {
    throw InputError("telemetry word: " + std::to_string(bits) +
                     " bits; need 0 (no quantisation) to 24 bits");
  }
  if (!std::isfinite(min_V) || !std::isfinite(max_V) || !(max_V > min_V)) {
    std::ostringstream msg;
    msg << "telemetry word: range " << min_V << " .. " << max_V
        << " V; need finite min_V < max_V (e.g. 0 .. 5 V)";
    throw InputError(msg.str());
  }
}

double TelemetryWord::StepV() const {
  return bits == 0 ? 0.0 : (max_V - min_V) / static_cast<double>(1L << bits);
}

QuantisedVolts Quantise(double volts_V, const TelemetryWord& word) {
  QuantisedVolts out;
  if (std::isnan(volts_V)) {
    out.clipped = true;
    out.code = word.bits == 0 ? -1 : 0;
    out.volts_V = word.bits == 0 ? word.min_V : word.min_V + 0.5 * word.StepV();
    return out;
  }
  out.clipped = volts_V < word.min_V || volts_V > word.max_V;
  const double v = std::clamp(volts_V, word.min_V, word.max_V);
  if (word.bits == 0) {
    out.volts_V = v;
    return out;
  }
  const double q = word.StepV();
  const long top = (1L << word.bits) - 1;
  const long code = std::clamp(static_cast<long>(std::floor((v - word.min_V) / q)), 0L, top);
  out.code = static_cast<int>(code);
  out.volts_V = word.min_V + (static_cast<double>(code) + 0.5) * q;
  return out;
}

void MagnetometerNoise::Check() const {
  auto fail = [](const std::string& what, double value, const std::string& need) {
    std::ostringstream msg;
    msg << "magnetometer noise: " << what << " = " << value << "; " << need;
    throw InputError(msg.str());
  };
  if (!(white_noise_sigma_V >= 0.0 && std::isfinite(white_noise_sigma_V))) {
    fail("white noise sigma [V]", white_noise_sigma_V, "need a finite value >= 0");
  }
  if (!(sample_rate_hz > 0.0 && std::isfinite(sample_rate_hz))) {
    fail("sample rate [Hz]", sample_rate_hz, "need a finite value > 0 (333 on A09.209-1)");
  }
  if (!(jitter_sigma_s >= 0.0 && jitter_sigma_s < 0.25 / sample_rate_hz)) {
    fail("sample-time jitter sigma [s]", jitter_sigma_s,
         "need 0 <= jitter < a quarter of the sample interval");
  }
  word.Check();
}

MagnetometerModel::MagnetometerModel(MagnetometerParams params, MagnetometerNoise noise)
    : MagnetometerModel(std::move(params), std::move(noise),
                        {VendorCurve::Figure19(), VendorCurve::Figure19(), VendorCurve::Figure19()}) {}

MagnetometerModel::MagnetometerModel(MagnetometerParams params, MagnetometerNoise noise,
                                     std::array<VendorCurve, 3> curves)
    : params_(std::move(params)), noise_(std::move(noise)), curves_(std::move(curves)) {
  params_.Check();
  noise_.Check();
}

MagnetometerSample MagnetometerModel::Sample(const FieldBodyFunction& field_B_mG_at,
                                             double t_nominal_s, std::mt19937_64& rng) const {
  std::normal_distribution<double> normal(0.0, 1.0);
  double z[4];
  for (double& zi : z) zi = normal(rng);  // always 4 draws: common random numbers

  MagnetometerSample s;
  s.t_nominal_s = t_nominal_s;
  s.t_actual_s = t_nominal_s + noise_.jitter_sigma_s * z[0];
  const Eigen::Vector3d field_B_mG = field_B_mG_at(s.t_actual_s);
  s.field_mG = MagnetometerFieldMg(params_, field_B_mG, s.t_actual_s);
  for (std::size_t i = 0; i < 3; ++i) {
    bool clipped = false;
    s.clean_V(static_cast<int>(i)) = curves_[i].VoltsFromField(s.field_mG(static_cast<int>(i)), &clipped);
    s.sensor_saturated[i] = clipped;
    const double noisy_V = s.clean_V(static_cast<int>(i)) + noise_.white_noise_sigma_V * z[i + 1];
    const QuantisedVolts q = Quantise(noisy_V, noise_.word);
    s.volts_V(static_cast<int>(i)) = q.volts_V;
    s.code[i] = q.code;
    s.telemetry_clipped[i] = q.clipped;
  }
  return s;
}

std::vector<MagnetometerSample> MagnetometerModel::SampleSeries(const FieldBodyFunction& field_B_mG_at,
                                                                double t_start_s, std::size_t count,
                                                                std::mt19937_64& rng) const {
  std::vector<MagnetometerSample> out;
  out.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    out.push_back(Sample(field_B_mG_at, t_start_s + static_cast<double>(k) / noise_.sample_rate_hz, rng));
  }
  return out;
}

}  // namespace spinaxis
