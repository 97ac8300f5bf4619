// \brief `spinaxis simulate <experiment.yaml> --out DIR [--seed N]`: simulate a flight bundle.
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "estimator/simulator.h"
#include "tools/commands.h"

namespace spinaxis::cli {

void AddSimulateCommand(CLI::App& app, Action* action) {
  struct Options {
    std::string experiment;
    std::string out;
    std::int64_t seed = -1;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "simulate", "simulate a flight bundle (telemetry + truth) from an experiment YAML (docs/simulation.md)");
  cmd->add_option("experiment", o->experiment, "experiment YAML, e.g. configs/sim/a09_209_1.yaml")->required();
  cmd->add_option("--out", o->out, "bundle folder to write (replaced if it holds a previous simulation)")
      ->required();
  cmd->add_option("--seed", o->seed, "random seed (default: the experiment's seed)")
      ->check(CLI::Range(static_cast<std::int64_t>(0), static_cast<std::int64_t>(9000000000000000LL)));
  cmd->callback([action, o] {
    *action = [o] {
      std::optional<std::uint64_t> seed;
      if (o->seed >= 0) seed = static_cast<std::uint64_t>(o->seed);
      const SimulationResult r = SimulateFile(o->experiment, seed);
      WriteSimulation(r, o->out);
      std::cout << "simulated " << r.bundle.config.name << " (seed " << r.config.seed << ") into " << o->out
                << ": " << r.bundle.magnetometer.size() << " magnetometer rows, " << r.bundle.lunar_sensor.size()
                << " lunar readouts (" << r.bundle.lunar_sensor.CountWithAngle() << " with angle), "
                << (r.bundle.lunar_angles ? r.bundle.lunar_angles->size() : 0) << " photometer lunar angles, "
                << r.bundle.truth->size() << " truth rows; " << r.total_seconds << " s (truth attitude "
                << r.truth_seconds << " s)\n";
      return 0;
    };
  });
}

}  // namespace spinaxis::cli
