// \brief Photometers (sections 2.2, 3.5): field-of-view response, simulated series, and lunar angles
// read from photometer peaks the way the experimenter did.
//
// Intensity model [arbitrary intensity units, a.u.]:
//   I = background + brightness * R(theta) + sigma * z,   z ~ N(0, 1)
//   theta = angle between the photometer axis p_B = InstrumentAxisB(lambda, mu) and the Moon
//           (atan2(|p x m|, p . m), accurate near 0)
//   R(theta) = (G(theta) - G(c)) / (1 - G(c)) for theta < c, 0 beyond the cutoff c,
//   G(theta) = exp(-4 ln 2 theta^2 / FWHM^2)      (a Gaussian of the given full width at half
//                                                 maximum, lowered so that R is continuous at c)
// R(0) = 1 and R is smooth inside the cutoff. The report gives no field of view ("limited"), so
// the defaults (FWHM 5 deg, cutoff 10 deg) are assumptions sized to its +-4 deg accuracy.
// A09.209-1 (Figure 1): the 2750 A photometer at lambda 85 deg and the 2600 A at lambda 80 deg,
// both at the lunar sensor's azimuth mu = 0: tilted 5 and 10 deg toward the nose.
//
// Reading peaks (section 3.5, Figures 24 and 28). The samples above `threshold` form runs; runs
// closer than `min_separation_s` are merged into one peak. Each peak gives one lunar angle:
//   t      = time of the largest sample of the peak, refined by the vertex of the parabola through it
//            and its two neighbours (kept inside them),
//   angle  = the photometer's tilt toward the nose from the lunar sensor's centre line
//            (lambda_lunar - lambda_photometer, 90 - lambda for a sensor at 90 deg),
//   sigmas = the report's +-4 deg and +-0.5 s taken as uniform errors: 4/sqrt(3) = 2.31 deg and
//            0.5/sqrt(3) = 0.29 s (DESIGN.md: "uniform +-4 deg is sigma 2.3 deg").
// With min_separation_s below a spin period every pulse (one per spin while the Moon is in the field
// of view) is a peak; with min_separation_s above it a whole pass of the Moon through the field of
// view is one peak at its brightest pulse, the experimenter's reading. No attempt is made to infer
// the angle from the pulse height.
#pragma once

#include <cstddef>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "models/frames.h"
#include "models/lunar_sensor.h"

namespace spinaxis {

/// One photometer: mounting, field of view, signal and noise.
struct PhotometerParams {
  std::string name = "photometer";          ///< label (a column name of photometer.csv)
  double lambda_rad = 85.0 * kDegToRad;     ///< angle of the axis from the rocket axis [rad]
  double mu_rad = 0.0;                      ///< azimuth of the axis about the rocket axis [rad]
  double fwhm_rad = 5.0 * kDegToRad;        ///< full width at half maximum of the response [rad]
  double cutoff_rad = 10.0 * kDegToRad;     ///< the response is 0 beyond this angle [rad]
  double background = 0.1;                  ///< sky background [a.u.]
  double brightness = 1.0;                  ///< Moon signal on axis above the background [a.u.]
  double noise_sigma = 0.01;                ///< white noise [a.u.]
  double sample_rate_hz = 4000.0;           ///< samples per second of SampleSeries [Hz]
  /// Throws InputError unless 0 <= lambda <= pi, mu finite, 0 < FWHM < cutoff <= pi,
  /// brightness >= 0, noise >= 0, sample rate > 0, background finite.
  void Check() const;
  /// A09.209-1's 2750 A photometer (lambda 85 deg, mu 0) with the default response.
  static PhotometerParams A09209_1_2750A();
  /// A09.209-1's 2600 A photometer (lambda 80 deg, mu 0) with the default response.
  static PhotometerParams A09209_1_2600A();
};

/// A lunar angle with its uncertainties: one row of lunar_angles.csv (t, angle_deg, sigma_deg, sigma_t).
struct LunarAngleMeasurement {
  double t_s = 0.0;              ///< time [s] after launch
  double angle_rad = 0.0;        ///< angle of the Moon from the lunar sensor centre line, + toward the nose [rad]
  double sigma_angle_rad = 0.0;  ///< 1-sigma of the angle [rad]
  double sigma_t_s = 0.0;        ///< 1-sigma of the time [s]
  double peak_intensity = 0.0;   ///< the peak's largest sample [a.u.] (diagnostic)
};

/// How to read peaks from a photometer series.
struct PhotometerPeakOptions {
  double threshold = 0.5;                           ///< samples above this belong to a peak [a.u.]
  double min_separation_s = 0.0;                    ///< runs closer than this are one peak [s]
  double tilt_toward_nose_rad = 5.0 * kDegToRad;    ///< angle assigned to every peak [rad]
  double sigma_angle_rad = 4.0 / 1.7320508075688772 * kDegToRad;  ///< uniform +-4 deg [rad]
  double sigma_t_s = 0.5 / 1.7320508075688772;                   ///< uniform +-0.5 s [s]
  /// Throws InputError unless all are finite and min_separation_s, sigma_angle_rad, sigma_t_s >= 0.
  void Check() const;
};

/// Tilt of a photometer toward the nose from the lunar sensor's centre line:
/// lunar.lambda_rad - photometer.lambda_rad [rad] (5 and 10 deg on A09.209-1). Throws InputError
/// when the two azimuths differ (by more than 1e-6 rad): the reading assumes a shared azimuth.
double PhotometerTiltTowardNoseRad(const PhotometerParams& photometer, const LunarSensorParams& lunar);

/// The photometer model.
class Photometer {
 public:
  /// Throws InputError from params.Check().
  explicit Photometer(const PhotometerParams& params = PhotometerParams());

  const PhotometerParams& Params() const { return params_; }
  Eigen::Vector3d AxisB() const { return InstrumentAxisB(params_.lambda_rad, params_.mu_rad); }

  /// Response R(theta) in [0, 1] for the angle theta [rad] off the axis.
  double Response(double off_axis_rad) const;
  /// Angle [rad] between the axis and moon_B (body components, nonzero).
  double OffAxisAngleRad(const Eigen::Vector3d& moon_B) const;
  /// Noise-free intensity [a.u.] for moon_B (body components, nonzero).
  double Intensity(const Eigen::Vector3d& moon_B) const;

  /// Noisy series at t_start_s + k / sample_rate_hz, k = 0 .. count - 1: one standard normal is
  /// drawn per sample. Throws ComputationError if the Moon direction is zero or non-finite.
  std::vector<double> SampleSeries(const AttitudeFunction& R_NED_B_at,
                                   const DirectionNeuFunction& moon_N_at, double t_start_s,
                                   std::size_t count, std::mt19937_64& rng) const;

 private:
  PhotometerParams params_;
};

/// Lunar angles from the peaks of a photometer series (see the file comment). t_s [s] strictly
/// increasing, same length as intensity [a.u.]; throws InputError otherwise or for bad options.
std::vector<LunarAngleMeasurement> ReadPhotometerPeaks(const std::vector<double>& t_s,
                                                       const std::vector<double>& intensity,
                                                       const PhotometerPeakOptions& options);

}  // namespace spinaxis
