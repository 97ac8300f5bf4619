// \brief `spinaxis gyro <flight.yaml | bundle-dir> --out DIR`: report section 1. INTERFACE STUB.
#include <memory>
#include <string>

#include "models/errors.h"
#include "tools/commands.h"

namespace spinaxis::cli {

void AddGyroCommand(CLI::App& app, Action* action) {
  auto input = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("gyro", "gyro-platform attitude (report section 1): not built yet");
  cmd->add_option("input", *input, "flight YAML or bundle folder")->required();
  cmd->callback([action] {
    *action = [] () -> int { throw ComputationError("spinaxis gyro is not built yet"); };
  });
}

}  // namespace spinaxis::cli
