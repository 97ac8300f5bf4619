// \brief Typed exceptions of spinaxis: library code throws these, only main() prints and exits.
#pragma once

#include <stdexcept>
#include <string>

namespace spinaxis {

/// Bad user input (a file, a config key, a command-line value). The message names the file,
/// line, column or key and says what is wrong; the command exits with code 1.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A computation that cannot proceed on valid input (no convergence, a singular system).
class ComputationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace spinaxis
