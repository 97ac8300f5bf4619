// \brief `spinaxis gyro <flight.yaml | bundle-dir | experiment.yaml> --out DIR [--seed N]
// [--fuse-magnetometer] [--plots]`: report section 1 (estimator/gyro_pipeline.h), optionally fused
// with the magnetometer (estimator/gyro_fusion.h).
//
// Input resolution as `spinaxis reprocess`: a bundle folder; a simulation experiment YAML
// (simulated with --seed); or a flight YAML without telemetry beside it, simulated from the
// experiment sim/<same file name> next to it (configs/gyro_flight.yaml -> configs/sim/gyro_flight.yaml).
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <string>

#include "estimator/bundle.h"
#include "estimator/gyro_fusion.h"
#include "estimator/gyro_pipeline.h"
#include "models/errors.h"
#include "tools/commands.h"
#include "tools/flight_input.h"

namespace spinaxis::cli {
namespace {

namespace fs = std::filesystem;

struct GyroCliOptions {
  std::string input;
  std::string out = "solution";
  std::uint64_t seed = 1;
  double t_begin_s = -1.0, t_end_s = -1.0;
  double angle_noise_deg = std::numeric_limits<double>::quiet_NaN();
  double output_rate_hz = 50.0;
  bool fuse = false, plots = false, no_fits = false;
  double knot_spacing_s = 2.0;
};

int Run(const GyroCliOptions& o) {
  std::string origin;
  const FlightBundle bundle = ResolveFlightInput(o.input, o.seed, &origin);
  GyroPipelineOptions po;
  po.t_begin_s = o.t_begin_s;
  po.t_end_s = o.t_end_s;
  po.angle_noise_sigma_deg = o.angle_noise_deg;
  po.output_rate_hz = o.output_rate_hz;
  po.refine = !o.no_fits;
  const GyroPipelineResult result = RunGyroPipeline(bundle, po);
  std::cout << "gyro attitude of " << bundle.config.name << " (" << origin << ") into " << o.out << "\n"
            << GyroPipelineText(result);
  if (o.fuse) {
    GyroFusionOptions fo;
    fo.knot_spacing_s = o.knot_spacing_s;
    if (std::isfinite(o.angle_noise_deg)) fo.gyro_angle_sigma_deg = o.angle_noise_deg;
    const GyroFusionResult fused = FuseGyroMagnetometer(bundle, result, fo);
    WriteGyroSolution(bundle, result, po, o.seed, o.out, &fused.attitude, {{"fusion", GyroFusionJson(fused, fo)}});
    std::cout << GyroFusionText(fused);
  } else {
    WriteGyroSolution(bundle, result, po, o.seed, o.out);
  }
  if (o.plots) {
    // The repository's tools/ folder, beside data/ (SPINAXIS_DATA_DIR, a public definition of the
    // models library).
    const fs::path script = fs::path(SPINAXIS_DATA_DIR).parent_path() / "tools" / "plot_gyro.py";
    if (!fs::exists("/usr/bin/python3")) {
      std::cout << "plots skipped: /usr/bin/python3 not found\n";
    } else if (!fs::exists(script)) {
      std::cout << "plots skipped: " << script.string() << " not found\n";
    } else {
      const std::string cmd = "/usr/bin/python3 '" + script.string() + "' '" + o.out + "'";
      const int rc = std::system(cmd.c_str());
      std::cout << (rc == 0 ? "plots written into " + o.out : "plots failed (plot_gyro.py exit " + std::to_string(rc) + ")")
                << "\n";
    }
  }
  return 0;
}

}  // namespace

void AddGyroCommand(CLI::App& app, Action* action) {
  auto o = std::make_shared<GyroCliOptions>();
  CLI::App* cmd = app.add_subcommand(
      "gyro", "gyro-platform attitude (report section 1): conversion, axis, probes, fits, vehicle study");
  cmd->add_option("input", o->input, "bundle folder, simulation experiment YAML, or flight YAML with sim/<name>.yaml")
      ->required();
  cmd->add_option("--out", o->out, "solution folder to write")->default_val("solution");
  cmd->add_option("--seed", o->seed, "seed when the input is simulated")->default_val(1);
  cmd->add_option("--t-begin", o->t_begin_s, "window start [s] (default: the config's window)");
  cmd->add_option("--t-end", o->t_end_s, "window end [s]");
  cmd->add_option("--angle-noise-deg", o->angle_noise_deg, "gimbal angle noise [deg] for the sigma columns")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rate-hz", o->output_rate_hz, "attitude.csv rate [Hz]")->default_val(50.0)->check(CLI::PositiveNumber);
  cmd->add_flag("--fuse-magnetometer", o->fuse, "correct the gyro drift with the magnetometer (factor graph)");
  cmd->add_option("--knot-spacing-s", o->knot_spacing_s, "fusion spline knot spacing [s]")->default_val(2.0);
  cmd->add_flag("--no-fits", o->no_fits, "skip the refinement fits of section 1.3.2");
  cmd->add_flag("--plots", o->plots, "angle of attack plots (tools/plot_gyro.py)");
  cmd->callback([action, o] { *action = [o] { return Run(*o); }; });
}

}  // namespace spinaxis::cli
