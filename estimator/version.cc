#include "estimator/version.h"

namespace spinaxis {

std::string Version() { return SPINAXIS_VERSION; }

}  // namespace spinaxis
