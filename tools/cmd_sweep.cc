// \brief `spinaxis sweep STUDY.yaml --out DIR`: sensitivity studies. INTERFACE STUB.
#include <memory>
#include <string>

#include "models/errors.h"
#include "tools/commands.h"

namespace spinaxis::cli {

void AddSweepCommand(CLI::App& app, Action* action) {
  auto input = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("sweep", "sensitivity studies: not built yet");
  cmd->add_option("study", *input, "study YAML")->required();
  cmd->callback([action] {
    *action = [] () -> int { throw ComputationError("spinaxis sweep is not built yet"); };
  });
}

}  // namespace spinaxis::cli
