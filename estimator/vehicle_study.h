// \brief Section 1.4 vehicle study: the magnetometer's extrema measured (Appendix A) against those
// predicted from an attitude history (the gyro attitude), the merged table and the phase shift chi
// with lag/lead, "to corroborate the initial orientations of on-board sensors".
//
// For each magnetometer channel j (x axial, y, z) the compared quantity is the angle between the
// sensor axis and the field, gamma_j = acos(m_j / |H|) [deg] (for the axial channel the report's
// magnetic pitch angle):
//   measured:  m_j = the channel's volts through the flight's vendor curve (mG), motor line and
//              noise removed by a zero-phase low-pass (cutoff lowpass_cutoff_hz), decimated;
//              samples outside the vendor table, or whose filter window spans one or a time gap,
//              are dropped;
//   predicted: m_j = a_j . (R_NED_B(t)^T f_NED(t)) with R_NED_B the attitude history interpolated
//              (slerp) at the same times, a_j the sensor axis (instrument mountings), f the IGRF
//              field along the trajectory (estimator/environment.h);
//   |H| = |f(t)| for both.
// Each series gets its own bias B(t) (FitBiasQuadratic over the config's bias windows clipped to
// the study window, else the window as one), then FindExtrema (maxima, then minima; Appendix A with
// choose_k) gives T, gamma(T). A record's Delta T is the time to the next proper extremum of the same
// kind (the last one repeats the previous). legacy::PhaseShiftTable merges measured and predicted
// tables and gives chi = (T_gen - T_meas) / Delta T_meas x 360 and the lag/lead relation.
// Summary per channel and kind: the pairs, the mean and RMS of the signed time offset
// dt = T_gen - T_meas taken in (-Delta T/2, Delta T/2] (chi read as a lag up to 180 deg, as a lead
// beyond), the mean signed phase [deg], and how many pairs have the predicted data lagging.
// A constant offset on a lateral channel means a roll (TDC / mounting azimuth) error of
// 360 * dt / spin period; on the axial channel a timing or precession-phase error.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "estimator/bundle.h"
#include "estimator/extrema.h"
#include "estimator/json.h"
#include "estimator/legacy_closed_forms.h"

namespace spinaxis {

/// Options of the vehicle study.
struct VehicleStudyOptions {
  double lowpass_cutoff_hz = 10.0;  ///< removes the motor line (50 Hz) and noise [Hz]
  int lowpass_half_taps = 40;       ///< FIR half length [raw samples]
  int decimation = 3;               ///< keep every n-th filtered sample, >= 1
  bool lateral = true;              ///< also the lateral channels y, z (spin-rate extrema)
  double tolerance = 0.04;          ///< Appendix A tolerance (report: 4%)
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// One channel and kind of extremum.
struct VehicleStudyChannel {
  std::string channel;  ///< "x", "y", "z"
  ExtremumKind kind = ExtremumKind::kMaximum;
  std::vector<legacy::ExtremumRecord> measured;   ///< T_meas, gamma [deg], Delta T_meas
  std::vector<legacy::ExtremumRecord> generated;  ///< T_gen, gamma [deg], Delta T_gen
  std::vector<legacy::PhaseShiftRow> rows;        ///< merged table
  double mean_offset_s = std::numeric_limits<double>::quiet_NaN();  ///< mean T_gen - T_meas [s]
  double rms_offset_s = std::numeric_limits<double>::quiet_NaN();   ///< RMS of it [s]
  double mean_phase_deg = std::numeric_limits<double>::quiet_NaN(); ///< mean signed chi [deg]
  size_t predicted_lags = 0;  ///< rows with 0 <= chi <= 180 deg
};

/// The whole study.
struct VehicleStudy {
  double t_begin_s = 0.0, t_end_s = 0.0;  ///< [s]
  size_t samples_used = 0;                ///< filtered magnetometer samples compared
  std::vector<VehicleStudyChannel> channels;  ///< x max, x min, then y, z when lateral
};

/// Run the study over [t_begin_s, t_end_s] with the attitude history `attitude` (time order, e.g.
/// the gyro attitude at every gyro sample). Throws InputError for bad options, an empty attitude,
/// or fewer than 100 usable magnetometer samples in the window.
VehicleStudy RunVehicleStudy(const FlightBundle& bundle, const std::vector<AttitudeSample>& attitude,
                             double t_begin_s, double t_end_s, const VehicleStudyOptions& options);

/// File name inside a solution folder.
inline constexpr const char* kVehicleStudyCsvName = "vehicle_study.csv";

/// vehicle_study.csv: channel (0 x, 1 y, 2 z), kind (+1 maximum, -1 minimum), t_meas_s,
/// value_meas_deg, delta_t_meas_s, t_gen_s, value_gen_deg, delta_t_gen_s, chi_deg,
/// predicted_lags (1: 0 <= chi <= 180, predicted lags by chi; 0: measured lags by 360 - chi),
/// lag_deg. Written atomically; throws InputError.
void WriteVehicleStudyCsv(const std::string& path, const VehicleStudy& study);

/// summary.json block: per channel and kind the counts and offsets.
JsonValue VehicleStudyJson(const VehicleStudy& study);

}  // namespace spinaxis
