// \brief Version of spinaxis, recorded in every solution's summary.json.
#pragma once

#include <string>

namespace spinaxis {

/// Semantic version of this build ("0.1.0").
std::string Version();

}  // namespace spinaxis
