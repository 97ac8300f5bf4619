// \brief The report's method end to end (see legacy_method.h). INTERFACE STUB.
#include "estimator/legacy_method.h"

#include "models/errors.h"

namespace spinaxis {

void LegacyOptions::Check() const {}

LegacySolution SolveLegacy(const FlightBundle&, const LegacyOptions&) {
  throw ComputationError("the legacy pipeline (--method legacy) is not built yet");
}

void WriteLegacySolution(const FlightBundle&, const LegacySolution&, const LegacyOptions&,
                         std::uint64_t, const std::string&) {
  throw ComputationError("the legacy pipeline (--method legacy) is not built yet");
}

std::string LegacySolutionText(const LegacySolution&) { return ""; }

}  // namespace spinaxis
