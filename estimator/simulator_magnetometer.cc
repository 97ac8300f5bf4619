#include "estimator/simulator_magnetometer.h"

#include "models/magnetometer_model.h"
#include "models/vendor_curve.h"

namespace spinaxis::sim_internal {

namespace {

MagnetometerParams ToParams(const MagnetometerSimSetup& s) {
  MagnetometerParams p;
  p.lambda_rad = s.lambda_rad;
  p.mu_rad = s.mu_rad;
  p.induced = s.induced;
  p.permanent_mG = s.permanent_mG;
  p.bias.c0_mG = s.c0_mG;
  p.bias.c1_mG_per_s = s.c1_mG_per_s;
  p.bias.c2_mG_per_s2 = s.c2_mG_per_s2;
  p.bias.t_ref_s = s.bias_t_ref_s;
  p.motor.amplitude_mG = s.motor_amplitude_mG;
  p.motor.phase_rad = s.motor_phase_rad;
  p.motor.frequency_hz = s.motor_frequency_hz;
  p.motor.frequency_rate_hz_per_s = s.motor_frequency_rate_hz_per_s;
  p.motor.wobble_amplitude_hz = s.motor_wobble_amplitude_hz;
  p.motor.wobble_period_s = s.motor_wobble_period_s;
  p.motor.wobble_phase_rad = s.motor_wobble_phase_rad;
  p.motor.t_ref_s = s.motor_t_ref_s;
  return p;
}

}  // namespace

MagnetometerSimOutput SimulateMagnetometer(const MagnetometerSimSetup& s,
                                           const std::function<Eigen::Vector3d(double)>& field_B_mG_at,
                                           double t_start_s, std::size_t count, std::mt19937_64& rng) {
  MagnetometerNoise noise;
  noise.white_noise_sigma_V = s.noise_sigma_V;
  noise.word.bits = s.telemetry_bits;
  noise.word.min_V = s.telemetry_min_V;
  noise.word.max_V = s.telemetry_max_V;
  noise.jitter_sigma_s = s.jitter_sigma_s;
  noise.sample_rate_hz = s.sample_rate_hz;
  const VendorCurve curve(s.table_field_mG, s.table_volts_V);
  const MagnetometerModel model(ToParams(s), noise, {curve, curve, curve});
  const std::vector<MagnetometerSample> samples = model.SampleSeries(field_B_mG_at, t_start_s, count, rng);
  MagnetometerSimOutput out;
  out.t_s.reserve(samples.size());
  out.volts_V.reserve(samples.size());
  for (const MagnetometerSample& m : samples) {
    out.t_s.push_back(m.t_nominal_s);
    out.volts_V.push_back(m.volts_V);
    for (int i = 0; i < 3; ++i) {
      out.sensor_saturated += m.sensor_saturated[static_cast<std::size_t>(i)] ? 1 : 0;
      out.telemetry_clipped += m.telemetry_clipped[static_cast<std::size_t>(i)] ? 1 : 0;
    }
  }
  return out;
}

Eigen::Vector3d MagnetometerFieldMg(const MagnetometerSimSetup& setup, const Eigen::Vector3d& field_B_mG,
                                    double t_s) {
  return spinaxis::MagnetometerFieldMg(ToParams(setup), field_B_mG, t_s);
}

}  // namespace spinaxis::sim_internal
