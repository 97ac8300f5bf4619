// \brief The spinaxis command: thin glue over estimator/. Only here are errors printed.
#include <iostream>

#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"spinaxis: attitude of spinning sounding rockets from their telemetry"};
  app.set_version_flag("--version", SPINAXIS_VERSION);
  app.require_subcommand(1);
  CLI11_PARSE(app, argc, argv);
  return 0;
}
