// \brief The spinaxis command: thin glue over estimator/. Only here are errors printed.
// Exit codes: 0 success, 1 bad input or failed computation, 2 usage error.
#include <exception>
#include <iostream>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <CLI/CLI.hpp>
#include <glog/logging.h>

#include "models/errors.h"
#include "tools/commands.h"

int main(int argc, char** argv) {
#ifdef __GLIBC__
  // Large blocks (the solver's Jacobians, the covariance's matrices, a few MB each, made and freed
  // at every solve) from the heap instead of fresh mmaps, and freed memory kept: a whole-flight
  // reprocessing took 82k page faults (~12% of its time in the kernel's page-fault path, perf),
  // 43k with these.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
  // Ceres's own log lines (glog, to stderr) off below FATAL: each failure they describe reaches
  // the user as the error the estimator throws, or is one it recovers from (a solve that starts
  // where the integration diverged, retried by the dynamic stage's fallback).
  FLAGS_minloglevel = google::GLOG_FATAL;
  CLI::App app{"spinaxis: attitude of spinning sounding rockets from their telemetry"};
  app.set_version_flag("--version", SPINAXIS_VERSION);
  app.require_subcommand(1);
  spinaxis::cli::Action action;
  spinaxis::cli::AddEnvCommands(app, &action);
  spinaxis::cli::AddCheckCommand(app, &action);
  spinaxis::cli::AddEvalCommand(app, &action);
  spinaxis::cli::AddFitCommand(app, &action);
  spinaxis::cli::AddGyroCommand(app, &action);
  spinaxis::cli::AddReprocessCommand(app, &action);
  spinaxis::cli::AddSimulateCommand(app, &action);
  spinaxis::cli::AddSweepCommand(app, &action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and the usage hint
    return 2;
  }
  if (!action) {
    std::cerr << "spinaxis: no action for this subcommand (see --help)\n";
    return 2;
  }
  try {
    return action();
  } catch (const spinaxis::InputError& e) {
    std::cerr << "spinaxis: error: " << e.what() << "\n";
    return 1;
  } catch (const spinaxis::ComputationError& e) {
    std::cerr << "spinaxis: computation failed: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "spinaxis: unexpected error: " << e.what() << "\n";
    return 1;
  }
}
