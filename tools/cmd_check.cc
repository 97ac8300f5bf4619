// \brief `spinaxis check <bundle-dir>`: validate every file of a flight bundle and summarise it.
#include <iostream>
#include <memory>
#include <string>

#include "estimator/bundle_check.h"
#include "tools/commands.h"

namespace spinaxis::cli {

void AddCheckCommand(CLI::App& app, Action* action) {
  struct Options {
    std::string dir;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  CLI::App* check = app.add_subcommand(
      "check", "validate a flight bundle: every error (file, line, column) or a summary");
  check->add_option("bundle", o->dir, "flight bundle folder (holds flight.yaml)")->required();
  check->add_flag("--json", o->json, "print the report as JSON");
  check->callback([action, o] {
    *action = [o] {
      const BundleReport report = CheckBundle(o->dir);
      if (o->json) {
        std::cout << BundleReportJson(report).Dump(2) << "\n";
      } else {
        (report.valid() ? std::cout : std::cerr) << FormatBundleReportText(report);
      }
      return report.valid() ? 0 : 1;
    };
  });
}

}  // namespace spinaxis::cli
