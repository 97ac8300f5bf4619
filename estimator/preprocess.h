// \brief Magnetometer preprocessing of the 1974 report, as written: vendor calibration volts -> mG
//        (section 2.3), the bias B(t) from window means and a quadratic (sections 2.5.1-2.5.2), and
//        the phase-shifted channel H_u along the lunar sensor (section 2.6).
//
// These are the library pieces reused by the legacy method and by the joint estimator's
// initialisation. The LSQMAG gain/offset search (section 2.5) is in estimator/lsqmag.h, the
// extrema of Appendix A in estimator/extrema.h.
//
// Conventions:
//   - Channels are indexed 0, 1, 2 = X (axial), Y, Z magnetometer, as in MagnetometerSamples.
//   - A sample mask is std::vector<uint8_t>, 1 = flagged (e.g. voltage outside the vendor table),
//     0 = good; an empty mask means "nothing flagged".
//   - Bias windows are HALF-OPEN [start_s, end_s), as the report writes them ([65,185), ...), even
//     though TimeInterval itself is documented as closed: a sample exactly at a shared edge belongs
//     to the later window only.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "estimator/bundle.h"
#include "estimator/flight_config.h"
#include "estimator/lsqmag.h"
#include "models/vendor_curve.h"

namespace spinaxis {

// ---- Vendor calibration (section 2.3, Figure 19). ----

/// One channel converted to field units.
struct CalibratedChannel {
  /// Field component [mG]. For a flagged sample this is what VendorCurve::FieldFromVolts returns:
  /// the table's end field (NaN for a NaN voltage), i.e. clamped, never extrapolated. Use the mask.
  std::vector<double> field_mG;
  std::vector<uint8_t> out_of_range;  ///< 1 where the voltage was outside the table (or NaN)
  size_t out_of_range_count = 0;      ///< number of 1s in out_of_range
};

/// Volts -> mG through the vendor curve for a whole series (FieldFromVolts per sample, the exact
/// inverse of the PCHIP curve inside the table). Never throws for values; NaN in -> NaN out,
/// flagged.
CalibratedChannel CalibrateChannel(const VendorCurve& curve, const std::vector<double>& volts_V);

/// The vendor curve of a flight config (magnetometer.vendor_calibration). Throws InputError when
/// the table is invalid (VendorCurve's constructor).
VendorCurve VendorCurveFromConfig(const VendorCalibration& calibration);

/// The three channels of a magnetometer series in mG (same curve for X, Y, Z as the report uses).
struct CalibratedMagnetometer {
  std::vector<double> t_s;                ///< [s] after launch (copied from the samples)
  CalibratedChannel x, y, z;              ///< X (axial), Y, Z [mG]
  std::vector<uint8_t> any_out_of_range;  ///< 1 where any of the three channels is flagged
  size_t any_out_of_range_count = 0;      ///< number of 1s in any_out_of_range
};

/// Calibrates x_v, y_v, z_v of `samples`. Throws InputError when the channels' lengths differ
/// from t_s's.
CalibratedMagnetometer CalibrateMagnetometer(const VendorCurve& curve,
                                             const MagnetometerSamples& samples);

// ---- Bias B(t) (sections 2.5.1-2.5.2). ----

/// How the window means are taken.
struct BiasOptions {
  /// Bias windows [s], half-open [start, end) (report: [65,185), [185,305), [305,425); the flight
  /// config's segments.bias_windows). At least one; see FitBiasQuadratic for the degree.
  std::vector<TimeInterval> windows;
  /// Use every `decimation`-th sample of the whole series (sample index i with i % decimation ==
  /// 0); the report used every other sample (decimation = 2). >= 1.
  int decimation = 1;
  /// Throws InputError unless windows is non-empty, every window has finite start < end and
  /// decimation >= 1.
  void Check() const;
};

/// Mean of one channel over one window (the report's B_j = sum V_i / n).
struct BiasWindowMean {
  TimeInterval window;      ///< [s], half-open
  double mean_t_s = 0.0;    ///< t_j: mean time of the samples used [s]
  double mean_value = 0.0;  ///< B_j [channel unit]
  size_t n = 0;             ///< samples used
};

/// B(t) = a t^2 + b t + c with t in seconds after launch, in the channel's unit (mG or V).
struct BiasQuadratic {
  double a = 0.0;  ///< [unit/s^2]
  double b = 0.0;  ///< [unit/s]
  double c = 0.0;  ///< [unit]
  int degree = 2;  ///< 2 with >= 3 windows, 1 with 2 windows (a = 0), 0 with one window (a = b = 0)
  std::vector<BiasWindowMean> windows;  ///< the means it was fitted to, in window order
  /// B(t) [unit] at t [s].
  double operator()(double t_s) const { return (a * t_s + b) * t_s + c; }
  /// B(t_i) for every time [s].
  std::vector<double> AtTimes(const std::vector<double>& t_s) const;
};

/// Window means of `values` (a channel sampled at t_s) over options.windows. Samples that are
/// flagged in `mask` (when non-empty) or not finite are skipped. Throws InputError on length
/// mismatches, bad options, or a window holding no usable sample (the message names the window
/// and the series' time span).
std::vector<BiasWindowMean> BiasWindowMeans(const std::vector<double>& t_s,
                                            const std::vector<double>& values,
                                            const BiasOptions& options,
                                            const std::vector<uint8_t>& mask = {});

/// The report's B(t): the quadratic through the window means (t_j, B_j). With exactly three windows
/// it is the interpolating quadratic of section 2.5.2; with more, the least-squares quadratic; with
/// two, the line; with one, the constant. Throws InputError as BiasWindowMeans, ComputationError
/// when the mean times do not determine the polynomial (two windows with the same t_j).
///
/// Known property (measured in tests): B_j is the window mean of the drift, not its value at t_j,
/// so a quadratic drift q(t) = a t^2 + ... comes back with c too large by a * var_j(t), the
/// variance of the sample times in the window (W^2 / 12 for a full window of length W); a sinusoid
/// with a non-integer number of cycles per window adds up to amplitude * period / (pi * W).
BiasQuadratic FitBiasQuadratic(const std::vector<double>& t_s, const std::vector<double>& values,
                               const BiasOptions& options, const std::vector<uint8_t>& mask = {});

/// Fits a quadratic to given means (what FitBiasQuadratic does after BiasWindowMeans).
/// Throws InputError when `means` is empty, ComputationError as FitBiasQuadratic.
BiasQuadratic BiasQuadraticFromMeans(const std::vector<BiasWindowMean>& means);

// ---- Phase shifting (section 2.6). ----

/// H_u = coef_y H_y + coef_z H_z: the field component along the lunar sensor axis projected into
/// the plane of the Y and Z magnetometer axes (on A09.209-1 that plane is perpendicular to the
/// rocket axis and holds the sensor, so H_u is exactly the component along the sensor).
struct PhaseShift {
  /// chi [rad], (-pi, pi]: angle from the Y magnetometer axis to the (projected) lunar sensor axis,
  /// positive from Y toward Z. For A09.209-1 (Y at mu 225, Z at mu 315, sensor at mu 0, all at
  /// lambda 90 deg) it is +135 deg: the report's "out of phase by 45 deg" is 45 deg from -Y.
  double chi_rad = 0.0;
  double coef_y = 0.0;                                 ///< cos(chi) when Y is perpendicular to Z
  double coef_z = 0.0;                                 ///< sin(chi) when Y is perpendicular to Z
  Eigen::Vector3d u_axis_B = Eigen::Vector3d::Zero();  ///< unit U in body components
  double sensor_out_of_plane_rad = 0.0;   ///< angle between the sensor axis and U [rad] (0 on A09)
  double y_z_nonorthogonality_rad = 0.0;  ///< |90 deg - angle(Y, Z)| [rad]
};

/// chi and the coefficients from the mountings (unit axes in body components): U is the
/// normalised projection of the sensor axis onto span(Y, Z), and (coef_y, coef_z) solve
/// U = coef_y Y + coef_z Z exactly (a 2x2 system), so H.U = coef_y (H.Y) + coef_z (H.Z) holds for
/// any field even when Y and Z are not perpendicular. Throws InputError when Y and Z are (nearly,
/// within 1e-6 rad) parallel or the sensor axis is (within 1e-6) perpendicular to their plane.
PhaseShift PhaseShiftFromMountings(const Mounting& magnetometer_y, const Mounting& magnetometer_z,
                                   const Mounting& lunar_sensor);

/// H_u per sample [unit of h_y, h_z]. Throws InputError when the lengths differ.
std::vector<double> PhaseShiftedChannel(const PhaseShift& shift, const std::vector<double>& h_y,
                                        const std::vector<double>& h_z);

// ---- The chain of sections 2.3-2.6 for one flight. ----

/// Options of PreprocessMagnetometer.
struct PreprocessOptions {
  BiasOptions bias;  ///< windows (usually the config's segments.bias_windows) and decimation
  /// The LSQMAG correction (lsqmag.h) to apply after the vendor calibration, when known.
  std::optional<LsqmagCorrection> correction;
};

/// A magnetometer series through the report's preprocessing.
struct PreprocessedMagnetometer {
  CalibratedMagnetometer calibrated;  ///< vendor calibration only [mG], with the masks
  /// X, Y, Z [mG] after the LSQMAG correction when one was given (else = calibrated values).
  std::vector<double> x_mG, y_mG, z_mG;
  PhaseShift phase_shift;    ///< from the config's mountings
  std::vector<double> u_mG;  ///< H_u [mG] from y_mG, z_mG
  BiasQuadratic bias_x, bias_y, bias_z,
      bias_u;  ///< B(t) [mG] per channel (flagged samples skipped)
};

/// Vendor calibration (config.magnetometer.vendor_calibration), optional LSQMAG correction, phase
/// shift (config.instruments), biases of X, Y, Z and H_u over options.bias.windows. Throws
/// InputError (bad table, windows without samples, mountings), ComputationError (bias system).
PreprocessedMagnetometer PreprocessMagnetometer(const MagnetometerSamples& samples,
                                                const FlightConfig& config,
                                                const PreprocessOptions& options);

/// options.bias.windows = config.segments.bias_windows and decimation 1: the usual options.
PreprocessOptions DefaultPreprocessOptions(const FlightConfig& config);

}  // namespace spinaxis
