// \brief The report's method end to end (`spinaxis reprocess --method legacy`): calibration
// (vendor curve, LSQMAG, B(t)), Appendix A extrema, the closed forms of sections 3.1-3.4, the TxL
// search of section 3.5 and the ascent/descent procedures of section 4, written as the same
// solution folder as every method (attitude.csv, angles.csv, summary.json).
//
// The chain, in the report's order (docs/legacy.md gives every choice where the report is vague):
//   1. vendor curve (volts -> mG) on the motor-filtered channels, LSQMAG grid search + refinement
//      over the well-behaved segment, B(t) from the config's bias windows (lateral channels and H_u
//      have their B(t) removed; the axial channel keeps its mean, which is physical), H_u, H_w;
//   2. Appendix A: lateral extrema -> rotation rate; axial extrema -> cone angle alpha, beta_H,
//      precession period, the times of the axial maxima (phase chi);
//   3. section 3.5's TxL search (estimator/txl_search.h) -> the cone of the well-behaved segment;
//   4. section 4.1: ascent sub-intervals worked backwards from the well-behaved segment's first
//      orientation with each sub-interval's apparent precession (Eqs. 3.2);
//   5. section 4.2: descent with the direct lunar angles and the zero axial field readouts, the
//      precession axis following the midpoint of the axial curve;
//   6. roll from the lateral channels' phase against the field's projection.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "estimator/bundle.h"

namespace spinaxis {

/// Options of the legacy pipeline.
struct LegacyOptions {
  double t_begin_s = -1.0;       ///< window start [s]; < 0: the config's segments.window
  double t_end_s = -1.0;         ///< window end [s]; < 0: the config's segments.window
  double output_rate_hz = 50.0;  ///< attitude.csv rate [Hz]
  double txl_time_half_width_s = 0.5;    ///< T: readout times within +-this of a photometer time [s]
  double txl_angle_half_width_deg = 4.0; ///< L: lunar angles L_pk +- this [deg]
  double txl_angle_step_deg = 1.0;       ///< L grid step [deg]
  double txl_max_phase_lag_deg = 45.0;   ///< TxL phase check: mean |lag| of the axial maxima [deg]
  double txl_lunar_tolerance_deg = 4.0;  ///< TxL lunar check: |generated - L_pk| bound [deg]
  double txl_min_lunar_fraction = 1.0;   ///< TxL lunar check: fraction of photometer times [-]
  size_t txl_table_rows = 12;            ///< rows of the TxL table in the text report
  /// Low-pass cutoff applied to the telemetered volts before everything else [Hz]: removes the
  /// 50 Hz motor line (section 2.4) so that Appendix A's parabolas see the smooth signal that
  /// section 2.5.1 asks for. The spin is at ~5.7 Hz.
  double lowpass_cutoff_hz = 15.0;
  /// FIR half length [samples]; 0 (auto): 0.18 s, 60 samples at 333/s (SamplesAtRate).
  int lowpass_half_taps = 0;
  double lsqmag_half_range_mG = 60.0;    ///< LSQMAG grid alpha_i in [-this, +this] [mG]
  double lsqmag_step_mG = 5.0;           ///< LSQMAG grid step [mG]
  /// Descent: a readout is a "zero axial field" point when |H_x/H| is below this [-] and it is
  /// the readout nearest a zero crossing of the axial channel (section 4.2).
  double zero_axial_tolerance = 0.03;
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// Result of the legacy pipeline.
struct LegacySolution {
  AttitudeSolution attitude;  ///< at output_rate_hz; sigma columns NaN (the method gives none)
  std::string report;         ///< the analyst's tables (LSQMAG, extrema, TxL candidates, ...)
  double t_begin_s = 0.0, t_end_s = 0.0;  ///< [s]
  double seconds_total = 0.0;             ///< wall time [s]
  JsonValue summary;          ///< method-specific summary.json members (parameters, choices)
  std::string txl_table;      ///< the TxL candidate table (TxlTable)
  std::string headline;       ///< one line: window, chosen TxL pair, pitch RMS
};

/// Roll [rad] (models/frames.h convention) of a body whose axis is at (axis_el, axis_az) [rad]
/// and in which the field `field_N` (NEU, any scale) has components (field_y_B, field_z_B) along
/// body +y and +z (any common scale): roll = psi_0 - psi_B, where psi_B = atan2(field_z_B,
/// field_y_B) is the measured spin phase of the field's projection and psi_0 the same angle
/// computed in the roll-0 body. Result in [0, 2 pi). Throws ComputationError when the field is
/// (nearly) along the axis, so that its projection has no direction.
double RollFromLateralField(double axis_el_rad, double axis_az_rad,
                            const Eigen::Vector3d& field_N, double field_y_B, double field_z_B);

/// Run the report's method on a bundle. Throws InputError (bad options or inputs) or
/// ComputationError (a step failed: vanishing determinant, no TxL candidate, ...).
LegacySolution SolveLegacy(const FlightBundle& bundle, const LegacyOptions& options);

/// Write attitude.csv, angles.csv (estimator/solution_output.h) and summary.json into out_dir.
void WriteLegacySolution(const FlightBundle& bundle, const LegacySolution& solution,
                         const LegacyOptions& options, std::uint64_t seed,
                         const std::string& out_dir);

/// The text a user reads after a run.
std::string LegacySolutionText(const LegacySolution& solution);

}  // namespace spinaxis
