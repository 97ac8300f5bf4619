// \brief `spinaxis eval --truth DIR --solution DIR`: errors of a solution against truth.
#include <iostream>
#include <memory>
#include <string>

#include "estimator/evaluation.h"
#include "tools/commands.h"

namespace spinaxis::cli {

void AddEvalCommand(CLI::App& app, Action* action) {
  struct Options {
    std::string truth, solution;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "errors of a solution against a simulated truth: axis RMS/p95/max per segment, "
              "lunar pitch angle, sigma honesty");
  cmd->add_option("--truth", o->truth, "simulated bundle with truth.csv")->required();
  cmd->add_option("--solution", o->solution, "solution folder with attitude.csv")->required();
  cmd->add_flag("--json", o->json, "print JSON");
  cmd->callback([action, o] {
    *action = [o] {
      const Evaluation ev = EvaluateSolution(o->truth, o->solution);
      std::cout << (o->json ? EvaluationJson(ev).Dump(2) + "\n" : EvaluationText(ev));
      return 0;
    };
  });
}

}  // namespace spinaxis::cli
