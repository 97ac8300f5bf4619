// \brief The input of the flight commands (reprocess, gyro): a bundle folder; a simulation
// experiment YAML (simulated with the seed); or a flight YAML without telemetry beside it, the
// embedded flight, simulated from the experiment sim/<same file name> next to it.
#pragma once

#include <cstdint>
#include <string>

#include "estimator/bundle.h"

namespace spinaxis::cli {

/// The bundle `input` names; *origin says where it came from (for the printed summary). A
/// bundle folder is read with `parts` only (a simulated bundle holds everything). Throws
/// InputError naming the input when it is none of the three.
FlightBundle ResolveFlightInput(const std::string& input, std::uint64_t seed, std::string* origin,
                                const BundleParts& parts = {});

}  // namespace spinaxis::cli
