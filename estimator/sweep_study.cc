// \brief The study YAML of `spinaxis sweep` (see sweep_study.h).
#include "estimator/sweep_study.h"

#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include <yaml-cpp/yaml.h>

#include "estimator/csv.h"
#include "estimator/yaml_util.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> SplitPath(const std::string& key) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream in(key);
  while (std::getline(in, part, '.')) parts.push_back(part);
  if (!key.empty() && key.back() == '.') parts.push_back("");
  return parts;
}

// The level's text: a scalar as written, anything else as flow YAML ("[0.001, 0.002]").
std::string LevelLabel(const YamlNode& level) {
  if (level.node().IsScalar()) return level.node().Scalar();
  YAML::Emitter e;
  e << YAML::Flow << level.node();
  return e.c_str();
}

// ---- Estimator options settable by key (a factor `joint.<name>` or the study's `joint:` block). ----

using JointSetter = std::function<void(const YamlNode&, JointOptions*)>;
using LegacySetter = std::function<void(const YamlNode&, LegacyOptions*)>;

const std::map<std::string, JointSetter>& JointSetters() {
  static const std::map<std::string, JointSetter> setters = {
      {"use_readout_times", [](const YamlNode& n, JointOptions* o) { o->use_readout_times = n.AsBool(); }},
      {"use_sensor_angles", [](const YamlNode& n, JointOptions* o) { o->use_sensor_angles = n.AsBool(); }},
      {"use_lunar_angles", [](const YamlNode& n, JointOptions* o) { o->use_lunar_angles = n.AsBool(); }},
      {"readout_timing_sigma_s",
       [](const YamlNode& n, JointOptions* o) { o->readout_timing_sigma_s = n.AsNumber(NumberRule::Positive()); }},
      {"sensor_angle_sigma_deg",
       [](const YamlNode& n, JointOptions* o) { o->sensor_angle_sigma_deg = n.AsNumber(NumberRule::Positive()); }},
      {"decimation", [](const YamlNode& n, JointOptions* o) {
         o->decimation = static_cast<int>(n.AsInteger(NumberRule::Closed(0, 100)));  // 0: auto
       }},
      {"hypotheses", [](const YamlNode& n, JointOptions* o) {
         o->hypotheses = static_cast<int>(n.AsInteger(NumberRule::Closed(1, 100)));
       }},
      {"max_iterations", [](const YamlNode& n, JointOptions* o) {
         o->max_iterations = static_cast<int>(n.AsInteger(NumberRule::Closed(1, 100000)));
       }},
      {"output_rate_hz",
       [](const YamlNode& n, JointOptions* o) { o->output_rate_hz = n.AsNumber(NumberRule::Positive()); }},
      {"clock_prior_sigma_s",
       [](const YamlNode& n, JointOptions* o) { o->clock_prior_sigma_s = n.AsNumber(NumberRule::Positive()); }},
  };
  return setters;
}

const std::map<std::string, LegacySetter>& LegacySetters() {
  static const std::map<std::string, LegacySetter> setters = {
      {"output_rate_hz",
       [](const YamlNode& n, LegacyOptions* o) { o->output_rate_hz = n.AsNumber(NumberRule::Positive()); }},
      {"txl_time_half_width_s",
       [](const YamlNode& n, LegacyOptions* o) { o->txl_time_half_width_s = n.AsNumber(NumberRule::Positive()); }},
      {"txl_angle_half_width_deg",
       [](const YamlNode& n, LegacyOptions* o) { o->txl_angle_half_width_deg = n.AsNumber(NumberRule::Positive()); }},
      {"txl_angle_step_deg",
       [](const YamlNode& n, LegacyOptions* o) { o->txl_angle_step_deg = n.AsNumber(NumberRule::Positive()); }},
  };
  return setters;
}

template <typename Map>
std::vector<std::string> KeysOf(const Map& m) {
  std::vector<std::string> keys;
  for (const auto& [k, v] : m) keys.push_back(k);
  return keys;
}

template <typename Map>
std::string KeyList(const Map& m) {
  std::string s;
  for (const auto& [k, v] : m) s += (s.empty() ? "" : ", ") + k;
  return s;
}

// Closest name for "did you mean".
template <typename Map>
std::string Closest(const Map& m, const std::string& name) {
  std::string best;
  size_t best_d = std::string::npos;
  for (const auto& [k, v] : m) {
    const size_t d = EditDistance(k, name);
    if (d < best_d) best_d = d, best = k;
  }
  return best;
}

// The estimator option `name` of `target` must exist; `where` fails with the message.
void CheckOptionName(SweepFactor::Target target, const std::string& name, const YamlNode& where) {
  if (target == SweepFactor::Target::kJoint && !JointSetters().count(name)) {
    where.Fail("'joint." + name + "' is not a sweepable joint option (did you mean 'joint." +
               Closest(JointSetters(), name) + "'? allowed: " + KeyList(JointSetters()) + ")");
  }
  if (target == SweepFactor::Target::kLegacy && !LegacySetters().count(name)) {
    where.Fail("'legacy." + name + "' is not a sweepable legacy option (did you mean 'legacy." +
               Closest(LegacySetters(), name) + "'? allowed: " + KeyList(LegacySetters()) + ")");
  }
}

// ---- Edits of the experiment YAML. ----

// An edit: key path -> value node, with the study node that asked for it (for messages).
struct ExperimentEdit {
  std::vector<std::string> parts;
  YAML::Node value;
  const YamlNode* where = nullptr;
  std::string what;  // "factors[0] = 2.3" for messages
  bool in_base = true;  // the path exists in the base experiment
};

// Set parts[i..] of `node` (a mapping) to `value`. Each level is a new Node handle bound to the
// child (copy construction shares), so no assignment rebinds a handle (the yaml-cpp pitfall).
void SetAt(YAML::Node node, const std::vector<std::string>& parts, size_t i, const YAML::Node& value) {
  if (i + 1 == parts.size()) {
    node[parts[i]] = YAML::Clone(value);
    return;
  }
  YAML::Node child = node[parts[i]];
  SetAt(child, parts, i + 1, value);
}

// Check the path against the base experiment: every part that exists must be a mapping while
// parts follow. Returns whether the whole path exists (an absent tail is created by SetAt and then
// judged by the experiment parser, which knows every key).
bool CheckPathInBase(const YAML::Node& root, const std::vector<std::string>& parts,
                     const std::string& key, const std::string& experiment_path, const YamlNode& where) {
  for (const std::string& p : parts) {
    if (p.empty()) where.Fail("'" + key + "' is not a key path (empty part)");
  }
  std::vector<YAML::Node> chain{root};  // handles only read through const references
  for (size_t i = 0; i < parts.size(); ++i) {
    const YAML::Node& parent = chain.back();
    const YAML::Node child = static_cast<const YAML::Node&>(parent)[parts[i]];
    if (!child.IsDefined()) return false;
    if (i + 1 < parts.size() && !child.IsMap()) {
      std::string prefix;
      for (size_t j = 0; j <= i; ++j) prefix += (j ? "." : "") + parts[j];
      where.Fail("'" + key + "' does not fit the base experiment " + experiment_path + ": '" + prefix +
                 "' is not a mapping");
    }
    chain.push_back(child);
  }
  return true;
}

SimulationConfig ParseEdited(const YAML::Node& base, const std::vector<ExperimentEdit>& edits,
                             const std::string& experiment_path, const std::string& experiment_dir,
                             const YamlNode& fallback_where) {
  YAML::Node doc = YAML::Clone(base);
  for (const ExperimentEdit& e : edits) SetAt(doc, e.parts, 0, e.value);
  YAML::Emitter emitter;
  emitter << doc;
  try {
    return ParseSimulationConfig(emitter.c_str(), experiment_path + " (edited by the study)", experiment_dir);
  } catch (const InputError& err) {
    // Name the study line that made the experiment invalid: the last edit is the usual culprit
    // (levels are tried one at a time at load), but name them all.
    std::string what;
    for (const ExperimentEdit& e : edits) what += (what.empty() ? "" : ", ") + e.what;
    const YamlNode& where = edits.empty() ? fallback_where : *edits.back().where;
    std::string absent;
    for (const ExperimentEdit& e : edits) {
      if (!e.in_base) absent += (absent.empty() ? "" : ", ") + e.what.substr(0, e.what.find(" = "));
    }
    where.Fail("the experiment rejects " + (what.empty() ? std::string("the base") : what) +
               (absent.empty() ? std::string() : " (" + absent + " not in the base experiment " + experiment_path + ")") +
               ": " + err.what());
  }
}

}  // namespace

std::string SweepMethodName(SweepMethod m) { return m == SweepMethod::kJoint ? "joint" : "legacy"; }

SweepMethod SweepMethodFromName(const std::string& name) {
  if (name == "joint") return SweepMethod::kJoint;
  if (name == "legacy") return SweepMethod::kLegacy;
  throw InputError("unknown method '" + name + "': expected joint or legacy");
}

std::vector<std::string> SweepStudy::FactorKeys() const {
  std::vector<std::string> keys;
  for (const SweepFactor& f : factors) keys.push_back(f.key);
  return keys;
}

SweepStudy ParseSweepStudy(const std::string& text, const std::string& source_name,
                           const std::string& base_dir) {
  const YamlNode root = YamlNode::Parse(text, source_name);
  root.CheckKeys({"name", "experiment", "seed", "trials", "methods", "window_s", "out",
                  "experiment_overrides", "joint", "legacy", "factors"});
  SweepStudy s;
  s.source_path = source_name;
  s.name = root.StringOr("name", fs::path(source_name).stem().string());
  const YamlNode exp_node = root.Get("experiment");
  const std::string exp_file = exp_node.AsString();
  s.experiment_path = fs::path(exp_file).is_absolute() ? exp_file : (fs::path(base_dir) / exp_file).string();
  if (root.Has("seed")) {
    s.seed = static_cast<std::uint64_t>(root.Get("seed").AsInteger(NumberRule::Closed(0, 9.0e15)));
  }
  s.trials_per_cell = static_cast<int>(root.Get("trials").AsInteger(NumberRule::Closed(1, 1e6)));
  const YamlNode methods = root.Get("methods");
  for (const YamlNode& m : methods.Items(1, 2)) {
    const std::string name = m.AsString();
    if (name != "joint" && name != "legacy") m.Fail("expected joint or legacy, got '" + name + "'");
    const SweepMethod method = SweepMethodFromName(name);
    for (SweepMethod seen : s.methods) {
      if (seen == method) m.Fail("method '" + name + "' is listed twice");
    }
    s.methods.push_back(method);
  }
  if (const auto w = root.Find("window_s")) {
    const auto [t0, t1] = w->AsInterval(NumberRule::NonNegative());
    s.t_begin_s = t0;
    s.t_end_s = t1;
  }
  s.out_dir = root.StringOr("out", "sweeps/" + s.name);

  // The base experiment, as a YAML tree (edited per cell) and parsed once (to fail early).
  std::string exp_text;
  try {
    exp_text = ReadTextFile(s.experiment_path);
  } catch (const InputError& e) {
    exp_node.Fail(std::string("cannot read the base experiment: ") + e.what());
  }
  const std::string exp_dir = fs::path(s.experiment_path).parent_path().string();
  YAML::Node base;
  try {
    base = YAML::Load(exp_text);
  } catch (const YAML::Exception& e) {
    exp_node.Fail(s.experiment_path + ": not valid YAML: " + e.what());
  }
  if (!base.IsMap()) exp_node.Fail(s.experiment_path + ": the experiment is not a mapping");

  // Fixed edits of the experiment and fixed estimator options.
  std::vector<ExperimentEdit> fixed_edits;
  std::deque<YamlNode> owned;  // keeps the YamlNodes that edits point to alive (stable addresses)
  JointOptions joint_base;
  LegacyOptions legacy_base;
  joint_base.t_begin_s = legacy_base.t_begin_s = s.t_begin_s;
  joint_base.t_end_s = legacy_base.t_end_s = s.t_end_s;
  if (const auto ov = root.Find("experiment_overrides")) {
    for (const auto& [key, value] : ov->Entries()) {
      owned.push_back(value);
      const std::vector<std::string> parts = SplitPath(key);
      const bool in_base = CheckPathInBase(base, parts, key, s.experiment_path, owned.back());
      fixed_edits.push_back({parts, value.node(), &owned.back(), key + " = " + LevelLabel(value), in_base});
    }
  }
  if (const auto j = root.Find("joint")) {
    j->CheckKeys(KeysOf(JointSetters()));
    for (const auto& [key, value] : j->Entries()) JointSetters().at(key)(value, &joint_base);
  }
  if (const auto l = root.Find("legacy")) {
    l->CheckKeys(KeysOf(LegacySetters()));
    for (const auto& [key, value] : l->Entries()) LegacySetters().at(key)(value, &legacy_base);
  }

  // Factors.
  std::vector<std::vector<YamlNode>> factor_levels;
  std::vector<bool> factor_in_base;
  if (const auto fs_node = root.Find("factors")) {
    const std::vector<YamlNode> items = fs_node->Items(0, 8);
    for (const YamlNode& item : items) {
      item.CheckKeys({"key", "levels"});
      SweepFactor f;
      const YamlNode key_node = item.Get("key");
      f.key = key_node.AsString();
      f.line = key_node.line();
      for (const SweepFactor& other : s.factors) {
        if (other.key == f.key) key_node.Fail("factor '" + f.key + "' is listed twice");
      }
      const std::vector<std::string> parts = SplitPath(f.key);
      if (parts.size() == 2 && parts[0] == "joint") {
        f.target = SweepFactor::Target::kJoint;
        CheckOptionName(f.target, parts[1], key_node);
      } else if (parts.size() == 2 && parts[0] == "legacy") {
        f.target = SweepFactor::Target::kLegacy;
        CheckOptionName(f.target, parts[1], key_node);
      } else {
        f.target = SweepFactor::Target::kExperiment;
      }
      factor_in_base.push_back(f.target != SweepFactor::Target::kExperiment ||
                               CheckPathInBase(base, parts, f.key, s.experiment_path, key_node));
      const std::vector<YamlNode> levels = item.Get("levels").Items(1, 1000);
      for (const YamlNode& level : levels) f.labels.push_back(LevelLabel(level));
      factor_levels.push_back(levels);
      s.factors.push_back(std::move(f));
    }
  }

  // Validate each level once on its own (so an error names that level's line), then build cells.
  const SimulationConfig base_config =
      ParseEdited(base, fixed_edits, s.experiment_path, exp_dir, exp_node);
  std::map<std::string, FlightConfig> flights;  // by resolved flight path
  auto flight_of = [&](const SimulationConfig& c, const YamlNode& where) -> const FlightConfig& {
    const std::string path = c.FlightPath();
    auto it = flights.find(path);
    if (it == flights.end()) {
      try {
        it = flights.emplace(path, LoadFlightConfig(path)).first;
      } catch (const InputError& e) {
        where.Fail(std::string("cannot load the experiment's flight: ") + e.what());
      }
    }
    return it->second;
  };
  flight_of(base_config, exp_node);

  auto apply_estimator_level = [](const SweepFactor& f, const YamlNode& level, JointOptions* joint,
                                  LegacyOptions* legacy) {
    const std::string name = SplitPath(f.key)[1];
    if (f.target == SweepFactor::Target::kJoint) JointSetters().at(name)(level, joint);
    if (f.target == SweepFactor::Target::kLegacy) LegacySetters().at(name)(level, legacy);
  };
  auto check_options = [](const JointOptions& joint, const LegacyOptions& legacy, const YamlNode& where) {
    try {
      joint.Check();
      legacy.Check();
    } catch (const InputError& e) {
      where.Fail(e.what());
    }
  };
  check_options(joint_base, legacy_base, root);

  size_t n_cells = 1;
  for (size_t k = 0; k < s.factors.size(); ++k) {
    n_cells *= factor_levels[k].size();
    if (n_cells > 100000) root.Fail("more than 100000 cells: reduce the factors' levels");
    for (size_t i = 0; i < factor_levels[k].size(); ++i) {
      const YamlNode& level = factor_levels[k][i];
      const SweepFactor& f = s.factors[k];
      if (f.target == SweepFactor::Target::kExperiment) {
        std::vector<ExperimentEdit> edits = fixed_edits;
        edits.push_back({SplitPath(f.key), level.node(), &level, f.key + " = " + f.labels[i], factor_in_base[k]});
        const SimulationConfig c = ParseEdited(base, edits, s.experiment_path, exp_dir, level);
        flight_of(c, level);
      } else {
        JointOptions joint = joint_base;
        LegacyOptions legacy = legacy_base;
        apply_estimator_level(f, level, &joint, &legacy);
        check_options(joint, legacy, level);
      }
    }
  }

  // Cells: mixed radix, the last factor fastest.
  for (size_t c = 0; c < n_cells; ++c) {
    SweepCell cell;
    cell.index = c;
    cell.level_index.assign(s.factors.size(), 0);
    size_t rest = c;
    for (size_t k = s.factors.size(); k-- > 0;) {
      cell.level_index[k] = rest % factor_levels[k].size();
      rest /= factor_levels[k].size();
    }
    std::vector<ExperimentEdit> edits = fixed_edits;
    cell.joint = joint_base;
    cell.legacy = legacy_base;
    for (size_t k = 0; k < s.factors.size(); ++k) {
      const SweepFactor& f = s.factors[k];
      const size_t i = cell.level_index[k];
      const YamlNode& level = factor_levels[k][i];
      cell.labels.push_back(f.labels[i]);
      if (f.target == SweepFactor::Target::kExperiment) {
        edits.push_back({SplitPath(f.key), level.node(), &level, f.key + " = " + f.labels[i], factor_in_base[k]});
      } else {
        apply_estimator_level(f, level, &cell.joint, &cell.legacy);
      }
    }
    const YamlNode& where = s.factors.empty() ? exp_node : factor_levels.back()[cell.level_index.back()];
    cell.experiment = edits.size() == fixed_edits.size()
                          ? base_config
                          : ParseEdited(base, edits, s.experiment_path, exp_dir, where);
    cell.flight = flight_of(cell.experiment, where);
    check_options(cell.joint, cell.legacy, where);
    s.cells.push_back(std::move(cell));
  }
  return s;
}

SweepStudy LoadSweepStudy(const std::string& path) {
  const std::string text = ReadTextFile(path);
  return ParseSweepStudy(text, path, fs::path(path).parent_path().string());
}

}  // namespace spinaxis
