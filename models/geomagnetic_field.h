// \brief Geomagnetic main field (IGRF/DGRF) from an IAGA SHC coefficient file, evaluated with
// GeographicLib at geodetic (WGS84) positions, in NEU components [nT] or [mG].
//
// Model: the internal potential V = a sum_{n,m} (a/r)^(n+1) [g_nm cos(m lon) + h_nm sin(m lon)]
// P_nm(cos colat), Schmidt semi-normalised P_nm, reference radius a = 6371.2 km, coefficients in
// [nT]; the field is B = -grad V. Coefficients are linear in time between the file's epochs
// (IAGA: DGRF/IGRF every 5 years; after the last main-field epoch the last column, which is the
// main field plus 5 years of predictive secular variation, makes linear interpolation the same as
// the secular-variation extrapolation). 1 mG = 100 nT.
//
// Threading: a loaded GeomagneticModel is immutable; all const members are safe to call from
// several threads. FieldAtEpoch is a cheap, copyable, immutable handle (shared coefficients).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "models/frames.h"

namespace spinaxis {

inline constexpr double kNanoteslaPerMilligauss = 100.0;            ///< 1 mG = 1e-7 T = 100 nT
inline constexpr double kGeomagneticReferenceRadius_m = 6371200.0;  ///< IGRF reference radius a [m]

/// The field model frozen at one decimal year: one GeographicLib::SphericalHarmonic over the
/// interpolated coefficient set. Build it once per epoch (GeomagneticModel::AtYear) and evaluate
/// it many times; copies share the coefficients.
class FieldAtEpoch {
 public:
  /// Decimal year [yr] this set was interpolated to.
  double DecimalYear() const;
  /// Degree of the spherical-harmonic sum actually evaluated (10 before 1995/2000, 13 after).
  int Degree() const;

  /// Interpolated Schmidt semi-normalised coefficients [nT] at DecimalYear() (h(n, 0) = 0).
  /// Throws InputError unless 1 <= n <= the file's maximum degree and 0 <= m <= n.
  double g(int n, int m) const;
  double h(int n, int m) const;

  /// Main field at geodetic position `p` (WGS84 latitude/longitude [rad], height [m]) in NEU
  /// components at `p` (north, east, up) [nT]. Throws InputError when p is not finite or its
  /// latitude is outside [-pi/2, pi/2].
  Eigen::Vector3d FieldN_nT(const Geodetic& p) const;
  /// Same in [mG].
  Eigen::Vector3d FieldN_mG(const Geodetic& p) const;

 private:
  friend class GeomagneticModel;
  struct Harmonic;  // coefficients + GeographicLib::SphericalHarmonic (defined in the .cc)
  explicit FieldAtEpoch(std::shared_ptr<const Harmonic> harmonic);
  std::shared_ptr<const Harmonic> harmonic_;
};

/// A time-dependent main-field model read from an IAGA SHC file (e.g. data/IGRF13.shc).
class GeomagneticModel {
 public:
  /// Read an IAGA SHC file: '#' comment lines, a header "N_MIN N_MAX N_TIMES SPLINE_ORDER N_STEPS
  /// [START END]" (SPLINE_ORDER must be 2: piecewise linear), a line of N_TIMES increasing epochs
  /// [decimal year], then one line "n m c_1 ... c_N_TIMES" [nT] per coefficient (m >= 0: g_nm,
  /// m < 0: h_n|m|), every (n, m) with N_MIN <= n <= N_MAX exactly once.
  /// Throws InputError naming the path and line when the file cannot be read or is malformed.
  static GeomagneticModel LoadShc(const std::string& path);

  /// IGRF-13 (SPINAXIS_DATA_DIR "/IGRF13.shc"), loaded once on first use (thread-safe).
  /// Throws InputError if the shipped file is missing or malformed (retried on the next call).
  static const GeomagneticModel& Igrf13();

  /// Path the model was read from.
  const std::string& Path() const { return path_; }
  /// Validity interval [decimal year]: first and last epoch of the file (IGRF-13: 1900, 2025).
  double MinYear() const { return epochs_yr_.front(); }
  double MaxYear() const { return epochs_yr_.back(); }
  /// Epochs of the file [decimal year], increasing.
  const std::vector<double>& EpochsYear() const { return epochs_yr_; }
  /// Maximum degree in the file (IGRF-13: 13).
  int MaxDegree() const { return n_max_; }
  /// Highest degree with a nonzero coefficient at file epoch `epoch_index` (IGRF-13: 10 up to
  /// 1995, 13 from 2000). Throws InputError on a bad index.
  int DegreeAtEpoch(int epoch_index) const;

  /// Schmidt semi-normalised coefficients [nT] linearly interpolated to `decimal_year`
  /// (h(n, 0) = 0). Throws InputError when the year is outside [MinYear(), MaxYear()] or unless
  /// 1 <= n <= MaxDegree() and 0 <= m <= n.
  double g(int n, int m, double decimal_year) const;
  double h(int n, int m, double decimal_year) const;

  /// The model frozen at `decimal_year` (interpolates all coefficients once).
  /// Throws InputError when the year is not finite or outside [MinYear(), MaxYear()].
  FieldAtEpoch AtYear(double decimal_year) const;

  /// Field at geodetic `p` and `decimal_year` in NEU components at p [nT]. Keeps the last
  /// year's FieldAtEpoch (mutex-protected cache shared by copies of this model), so calls at
  /// one epoch cost one evaluation each. Throws InputError as AtYear and FieldAtEpoch::FieldN_nT.
  Eigen::Vector3d FieldN_nT(const Geodetic& p, double decimal_year) const;
  /// Same in [mG].
  Eigen::Vector3d FieldN_mG(const Geodetic& p, double decimal_year) const;

 private:
  GeomagneticModel() = default;
  /// Coefficients interpolated to `decimal_year`, in GeographicLib's layout (see the .cc).
  std::shared_ptr<const FieldAtEpoch::Harmonic> Interpolate(double decimal_year) const;
  void CheckYear(double decimal_year) const;

  std::string path_;
  int n_min_ = 1;
  int n_max_ = 0;
  std::vector<double> epochs_yr_;          // [decimal year]
  std::vector<int> degree_at_epoch_;       // highest degree with a nonzero coefficient
  std::vector<std::vector<double>> g_nT_;  // [epoch][ColumnIndex(n, m)]
  std::vector<std::vector<double>> h_nT_;  // [epoch][ColumnIndex(n, m)], m = 0 entries 0
  struct Cache;
  std::shared_ptr<Cache> cache_;
};

/// The classical field elements.
struct FieldElements {
  double north_nT = 0.0;         ///< X, north component [nT]
  double east_nT = 0.0;          ///< Y, east component [nT]
  double down_nT = 0.0;          ///< Z, downward component [nT]
  double total_nT = 0.0;         ///< F, magnitude [nT]
  double horizontal_nT = 0.0;    ///< H, horizontal magnitude [nT]
  double inclination_rad = 0.0;  ///< I, dip, positive down from the horizontal [rad]
  double declination_rad = 0.0;  ///< D, from true north, positive east, in (-pi, pi] [rad]
};

/// Field elements from a field vector in NEU components [nT] (north, east, up).
FieldElements FieldElementsFromN(const Eigen::Vector3d& field_N_nT);

}  // namespace spinaxis
