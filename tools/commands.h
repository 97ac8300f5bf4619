// \brief Subcommands of the spinaxis command (each file in tools/ registers one group).
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace spinaxis::cli {

/// A subcommand's action: runs after parsing, returns the process exit code (0 or 1); may throw
/// InputError / ComputationError, which main() prints and turns into exit code 1.
using Action = std::function<int()>;

/// Register `spinaxis env field|moon|report`; the chosen action is stored in *action.
void AddEnvCommands(CLI::App& app, Action* action);
/// Register `spinaxis check <bundle-dir>`.
void AddCheckCommand(CLI::App& app, Action* action);
/// Register `spinaxis simulate <experiment.yaml> --out DIR [--seed N]`.
void AddSimulateCommand(CLI::App& app, Action* action);

/// Register `spinaxis eval --truth DIR --solution DIR`.
void AddEvalCommand(CLI::App& app, Action* action);

/// Register `spinaxis reprocess <input> --out DIR`.
void AddReprocessCommand(CLI::App& app, Action* action);

/// Register `spinaxis fit fourier|poly|linear --csv FILE --t COL --y COL` (report 1.3.2-1.3.3).
void AddFitCommand(CLI::App& app, Action* action);

/// Register `spinaxis gyro <flight.yaml | bundle-dir> --out DIR` (report section 1).
void AddGyroCommand(CLI::App& app, Action* action);

/// Register `spinaxis sweep STUDY.yaml --out DIR` and `spinaxis sweep merge DIR... --out DIR`.
void AddSweepCommand(CLI::App& app, Action* action);

}  // namespace spinaxis::cli
