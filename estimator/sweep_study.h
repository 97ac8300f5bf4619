// \brief The study YAML of `spinaxis sweep` (configs/studies/*.yaml, schema in docs/sweep.md): a base
//        experiment, factors with levels (a cell is one combination), methods, trials per cell, the
//        estimator window; its strict loader, which builds and validates every cell up front.
//
// A factor is a dotted key path. Paths that start with `joint.` or `legacy.` set an estimator
// option (JointOptions / LegacyOptions member of the same name); any other path edits the base
// experiment's YAML (e.g. `photometers.angle_sigma_deg`, `faults.dropout_fraction`), and the
// edited text goes through ParseSimulationConfig, so every experiment key works as a factor with
// the experiment's own validation and units. A path must lead through mappings that exist in the
// base experiment; its last key must exist there too or be one that the experiment parser accepts
// (so that e.g. `faults.spike_fraction` can be swept although the base omits it). Every cell is
// built at load time: a bad path or level is an InputError naming the study file, line and key.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "estimator/flight_config.h"
#include "estimator/joint_estimator.h"
#include "estimator/legacy_method.h"
#include "estimator/simulation_config.h"

namespace spinaxis {

/// The estimation methods a study can compare.
enum class SweepMethod { kJoint, kLegacy };
/// "joint" / "legacy".
std::string SweepMethodName(SweepMethod method);
/// Inverse of SweepMethodName; throws InputError naming the allowed names.
SweepMethod SweepMethodFromName(const std::string& name);

/// One factor: a key path and its levels.
struct SweepFactor {
  enum class Target { kExperiment, kJoint, kLegacy };
  std::string key;                  ///< as written, e.g. "photometers.angle_sigma_deg"
  Target target = Target::kExperiment;
  std::vector<std::string> labels;  ///< each level as written (scalar text, or flow YAML "[a, b]")
  int line = 0;                     ///< study line of the factor's key
};

/// One combination of levels, ready to simulate and solve.
struct SweepCell {
  std::size_t index = 0;                  ///< 0-based; the last factor varies fastest
  std::vector<std::size_t> level_index;   ///< per factor
  std::vector<std::string> labels;        ///< per factor: the level's text
  SimulationConfig experiment;            ///< the edited experiment (seed: set per trial)
  FlightConfig flight;                    ///< the experiment's flight (loaded once per cell)
  JointOptions joint;                     ///< window and factors applied, Check()ed
  LegacyOptions legacy;                   ///< window and factors applied, Check()ed
};

/// A whole study.
struct SweepStudy {
  std::string name;                  ///< key `name` (default: the file's stem)
  std::string source_path;           ///< study file as given
  std::string experiment_path;       ///< base experiment, resolved against the study's folder
  std::uint64_t seed = 1;            ///< study seed: trial seeds derive from it (SweepTrialSeed)
  int trials_per_cell = 1;           ///< key `trials` (--trials overrides), >= 1
  std::vector<SweepMethod> methods;  ///< key `methods`, in file order, no repeats
  double t_begin_s = -1.0;           ///< key `window_s` [s]; < 0: the flight's segments.window
  double t_end_s = -1.0;             ///< [s]
  std::string out_dir;               ///< key `out` (relative to the working directory)
  std::vector<SweepFactor> factors;  ///< may be empty (one cell)
  std::vector<SweepCell> cells;      ///< every combination, in index order

  std::vector<std::string> FactorKeys() const;  ///< factor keys in order
  std::size_t TotalTrials() const { return cells.size() * static_cast<std::size_t>(trials_per_cell); }
};

/// Load a study file (schema: docs/sweep.md). Throws InputError (LocatedInputError for YAML
/// problems) naming the file, line and key, for an unknown key, a bad value, a factor path that is
/// not in the base experiment, a level the experiment or the estimator options reject, or an
/// unreadable base experiment / flight.
SweepStudy LoadSweepStudy(const std::string& path);

/// Same from text; `source_name` names it in messages, `base_dir` resolves `experiment`.
SweepStudy ParseSweepStudy(const std::string& text, const std::string& source_name,
                           const std::string& base_dir);

}  // namespace spinaxis
