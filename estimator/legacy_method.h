// \brief The report's method end to end (`spinaxis reprocess --method legacy`): calibration
// (vendor curve, LSQMAG, B(t)), Appendix A extrema, the closed forms of sections 3.1-3.4, the TxL
// search of section 3.5 and the ascent/descent procedures of section 4, written as the same
// solution folder as every method (attitude.csv, angles.csv, summary.json).
//
// INTERFACE STUB: SolveLegacy throws ComputationError until the pipeline is built.
#pragma once

#include <cstdint>
#include <string>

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
};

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
