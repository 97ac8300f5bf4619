// \brief Input resolution of the flight commands (see flight_input.h).
#include "tools/flight_input.h"

#include <filesystem>

#include <yaml-cpp/yaml.h>

#include "estimator/simulator.h"
#include "models/errors.h"

namespace spinaxis::cli {

FlightBundle ResolveFlightInput(const std::string& input, std::uint64_t seed, std::string* origin,
                                const BundleParts& parts) {
  namespace fs = std::filesystem;
  const fs::path in(input);
  if (fs::is_directory(in)) {
    *origin = "bundle " + input;
    return LoadBundle(input, parts);
  }
  if (!fs::exists(in)) throw InputError(input + ": no such bundle folder or YAML file");
  YAML::Node root;
  try {
    root = YAML::LoadFile(input);
  } catch (const YAML::Exception& e) {
    throw InputError(input + ": not readable YAML: " + e.what());
  }
  fs::path experiment;
  if (root.IsMap() && root["flight"] && root["flight"].IsScalar()) {
    experiment = in;  // a simulation experiment
  } else {
    experiment = in.parent_path() / "sim" / in.filename();
    if (!fs::exists(experiment)) {
      throw InputError(input + ": a flight description without telemetry; give a bundle folder, "
                       "or provide the embedded flight's experiment " + experiment.string());
    }
  }
  *origin = "simulated from " + experiment.string() + " (seed " + std::to_string(seed) + ")";
  return SimulateFile(experiment.string(), seed).bundle;
}

}  // namespace spinaxis::cli
