// \brief Errors of a solution against the truth of a simulated flight (`spinaxis eval`).
//
// Axis error at each solution epoch: e = (d_el, cos(el) d_az) in the tangent plane of the true
// axis [rad] (the convention of attitude.csv's covariance), its angle |e|, and the normalised
// error e^T P^-1 e with P the solution's 2x2 covariance (chi-square with 2 degrees of freedom if
// the sigmas are honest: below 5.991 at 95% of epochs). Truth is interpolated to the solution
// times (slerp of q_NED_B).
#pragma once

#include <string>
#include <vector>

#include "estimator/bundle.h"
#include "estimator/json.h"

namespace spinaxis {

/// Statistics over a set of epochs.
struct ErrorStats {
  std::string name;                  ///< "window" or "segment k [t0, t1)"
  double t_begin_s = 0.0, t_end_s = 0.0;  ///< [s]
  size_t epochs = 0;                 ///< epochs evaluated
  double axis_rms_deg = 0.0;         ///< RMS axis error [deg]
  double axis_p95_deg = 0.0;         ///< 95th percentile [deg]
  double axis_max_deg = 0.0;         ///< [deg]
  double roll_rms_deg = 0.0;         ///< RMS roll error, wrapped to +-180 [deg]
  double lunar_pitch_rms_deg = 0.0;  ///< RMS error of the angle axis-Moon [deg]
  double lunar_pitch_max_deg = 0.0;  ///< [deg]
  double sigma_rms_deg = 0.0;        ///< RMS of the predicted sigma_axis [deg] (NaN if none)
  double error_over_sigma = 0.0;     ///< axis_rms / sigma_rms (1 = honest) (NaN if none)
  double chi2_below_95 = 0.0;        ///< fraction of epochs with e^T P^-1 e < 5.991 (NaN if none)
  double sigma_mean_deg = 0.0;       ///< mean of the predicted sigma_axis [deg] (NaN if none)
  double chi2_below_68 = 0.0;        ///< fraction of epochs with e^T P^-1 e < 2.279, the 68.3%
                                     ///< (1-sigma) point of chi-square with 2 dof (NaN if none)
};

/// The evaluation of one solution.
struct Evaluation {
  std::string truth_dir, solution_dir;
  ErrorStats window;                 ///< the config's segment window
  std::vector<ErrorStats> segments;  ///< per segment (boundaries of the config)
};

/// Compare `solution_dir`/attitude.csv with `truth_dir`/truth.csv (a simulated bundle, whose
/// flight.yaml gives the window, the segments and the Moon). Throws InputError on bad files or
/// when no solution epoch lies inside the truth's span.
Evaluation EvaluateSolution(const std::string& truth_dir, const std::string& solution_dir);

/// The same comparison in memory: `solution` against `truth_bundle.truth` (a simulated bundle,
/// e.g. SimulationResult::bundle), with the window, segments and Moon of truth_bundle.config and
/// its trajectory table when it has one (else the config's trajectory). Same statistics, same
/// code path as EvaluateSolution; truth_dir and solution_dir of the result are "(memory)".
/// Throws InputError when the bundle has no truth (or fewer than 2 rows) or when no solution
/// epoch lies inside the truth's span.
Evaluation EvaluateAttitude(const FlightBundle& truth_bundle, const AttitudeSolution& solution);

/// Human-readable table.
std::string EvaluationText(const Evaluation& evaluation);
JsonValue EvaluationJson(const Evaluation& evaluation);

}  // namespace spinaxis
