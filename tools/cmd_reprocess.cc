// \brief `spinaxis reprocess <bundle-dir | flight.yaml | experiment.yaml> --out DIR`: a whole
// flight through the joint estimator.
//
// The input is a flight bundle folder; or a simulation experiment YAML (configs/sim/*.yaml),
// simulated first with --seed; or a flight YAML whose telemetry is not beside it (the embedded
// A09.209-1 flight: configs/a09_209_1.yaml), which is reprocessed on its embedded simulated
// flight, the experiment sim/<same file name> beside it (configs/sim/a09_209_1.yaml).
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "estimator/bundle.h"
#include "estimator/joint_estimator.h"
#include "estimator/legacy_method.h"
#include "models/errors.h"
#include "tools/commands.h"
#include "tools/flight_input.h"

namespace spinaxis::cli {
namespace {

namespace fs = std::filesystem;

struct ReprocessOptions {
  std::string input;
  std::string out;
  std::string method = "joint";
  std::uint64_t seed = 1;
  double t_begin_s = -1.0, t_end_s = -1.0;
  bool no_readouts = false, no_angles = false, no_lunar_angles = false;
  bool no_line_model = false;
  bool no_lowpass_prediction = false;
  bool no_dynamics = false;
  bool fixed_process_noise = false;
  bool no_log_torque = false;
  JointOptions joint;  // numerical options of the joint estimator (defaults in joint_estimator.h)
};

int Run(const ReprocessOptions& o) {
  if (o.method != "joint" && o.method != "legacy") {
    throw InputError("--method " + o.method + ": expected joint or legacy");
  }
  std::string origin;
  // Neither method reads the raw photometer series (the photometer-derived angles are their own
  // file) or the truth.
  BundleParts parts;
  parts.photometer = false;
  parts.truth = false;
  const FlightBundle bundle = ResolveFlightInput(o.input, o.seed, &origin, parts);
  if (o.method == "legacy") {
    LegacyOptions lo;
    lo.t_begin_s = o.t_begin_s;
    lo.t_end_s = o.t_end_s;
    const LegacySolution sol = SolveLegacy(bundle, lo);
    WriteLegacySolution(bundle, sol, lo, o.seed, o.out);
    std::cout << "reprocessed " << bundle.config.name << " (" << origin << ") with the report's "
              << "method into " << o.out << "\n"
              << LegacySolutionText(sol);
    return 0;
  }
  JointOptions jo = o.joint;
  jo.model_lowpassed_line = !o.no_line_model;
  jo.lowpass_prediction = !o.no_lowpass_prediction;
  jo.dynamics = !o.no_dynamics;
  jo.estimate_process_noise = !o.fixed_process_noise;
  jo.dynamic_log_torque = !o.no_log_torque;
  jo.t_begin_s = o.t_begin_s;
  jo.t_end_s = o.t_end_s;
  jo.use_readout_times = !o.no_readouts;
  jo.use_sensor_angles = !o.no_angles;
  jo.use_lunar_angles = !o.no_lunar_angles;
  const JointSolution sol = SolveJoint(bundle, jo);
  WriteJointSolution(bundle, sol, jo, o.seed, o.out);
  std::cout << "reprocessed " << bundle.config.name << " (" << origin << ") into " << o.out << "\n"
            << JointSolutionText(sol);
  if (sol.fit_failed)
    throw ComputationError("the model did not follow the data (magnetometer residuals above 3x the torque-free "
                           "anchor's or 1% of the data's spread, or lunar readouts above 1.5x their timing sigma; "
                           "summary.json convergence.fit_failed): the solution in " +
                           o.out + " is written for diagnosis, not for use");
  return 0;
}

}  // namespace

void AddReprocessCommand(CLI::App& app, Action* action) {
  auto o = std::make_shared<ReprocessOptions>();
  CLI::App* cmd = app.add_subcommand(
      "reprocess", "reconstruct a flight's attitude (joint estimator) and write a solution folder");
  cmd->add_option("input", o->input,
                  "bundle folder, simulation experiment YAML, or flight YAML of the embedded flight")
      ->required();
  cmd->add_option("--out", o->out, "solution folder to write")->default_val("solution");
  cmd->add_option("--method", o->method, "joint (the factor graph) or legacy (the report's stepwise method)")->default_val("joint");
  cmd->add_option("--seed", o->seed, "seed when the input is simulated")->default_val(1);
  cmd->add_option("--t-begin", o->t_begin_s, "fit window start [s] (default: the config's window)");
  cmd->add_option("--t-end", o->t_end_s, "fit window end [s]");
  cmd->add_flag("--no-readouts", o->no_readouts, "ignore the lunar readout times");
  cmd->add_flag("--no-sensor-angles", o->no_angles, "ignore unsaturated lunar sensor angles");
  cmd->add_flag("--no-lunar-angles", o->no_lunar_angles, "ignore lunar_angles.csv");
  cmd->add_option("--piece-s", o->joint.drift_piece_s,
                  "joint: longest piece of a drifting segment [s]")
      ->capture_default_str();
  cmd->add_option("--lowpass-hz", o->joint.lowpass_cutoff_hz,
                  "joint: magnetometer low-pass cutoff [Hz]")
      ->capture_default_str();
  cmd->add_option("--lowpass-half-taps", o->joint.lowpass_half_taps,
                  "joint: low-pass half length [raw samples]; 0 (auto): 0.3 s of samples, 100 at 333/s")
      ->capture_default_str();
  cmd->add_option("--decimation", o->joint.decimation,
                  "joint: keep every n-th low-passed magnetometer sample; 0 (auto): one per 9 ms, every 3rd at 333/s")
      ->capture_default_str();
  cmd->add_option("--hypotheses", o->joint.hypotheses, "joint: initial hypotheses tried")
      ->capture_default_str();
  cmd->add_flag("--no-line-model", o->no_line_model,
                "joint: do not model the low-passed motor line through the vendor curve");
  cmd->add_flag("--no-lowpass-prediction", o->no_lowpass_prediction,
                "joint: compare the low-passed samples with the prediction at the sample time instead of "
                "the prediction through the same low-pass (dynamic model)");
  cmd->add_flag("--no-dynamics", o->no_dynamics,
                "joint: torque-free pieces instead of the dynamic model (aero torque integrated)");
  cmd->add_option("--node-s", o->joint.dynamic_node_s, "joint: node spacing of the dynamic model [s]")
      ->capture_default_str();
  cmd->add_option("--interval-loss", o->joint.interval_loss_factor,
                  "joint: Cauchy loss on each dynamic interval's magnetometer block, scale^2 = this x its rows (0: none)")
      ->capture_default_str();
  cmd->add_option("--covariance-cluster-s", o->joint.covariance_cluster_s,
                  "joint: attitude sigmas from the cluster-robust covariance, the magnetometer residuals in clusters of this "
                  "length [s] (0: the model covariance scaled by each interval's misfit)")
      ->capture_default_str();
  cmd->add_option("--dynamic-step-s", o->joint.dynamic_step_s,
                  "joint: integration step of the dynamic model where the motion is not known yet [s]")
      ->capture_default_str();
  cmd->add_option("--dynamic-step-turn", o->joint.dynamic_step_turn_rad,
                  "joint: each interval's step adapted to its motion, this much turn per step at its fastest "
                  "rate [rad] (0: the fixed --dynamic-step-s everywhere)")
      ->capture_default_str();
  cmd->add_option("--jacobian-step-factor", o->joint.dynamic_jacobian_step_factor,
                  "joint: the dynamic model's Jacobians integrated at this many times each interval's step "
                  "(1: the same step as its residuals)")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  cmd->add_option("--process-h", o->joint.dynamic_h_sigma_rad_s_per_sqrt_s,
                  "joint: random walk of H / I_t at the nodes [rad/s/sqrt(s)] (a torque the model lacks); "
                  "the start of its estimate from the data, or the value with --fixed-process-noise")
      ->capture_default_str();
  cmd->add_flag("--fixed-process-noise", o->fixed_process_noise,
                "joint: keep --process-h at every join (and the photometer angles' stated sigmas) instead of "
                "estimating them from the data");
  cmd->add_flag("--no-log-torque", o->no_log_torque,
                "joint: hold the nodes' log torque offsets at 0 (the torque model's form exactly) "
                "instead of a random walk estimated from the data");
  cmd->add_option("--process-log-torque", o->joint.dynamic_log_torque_sigma_per_sqrt_s,
                  "joint: random walk of the nodes' log torque offsets [1/sqrt(s)]; the start of its estimate "
                  "from the data")
      ->capture_default_str();
  cmd->add_option("--log-torque-prior", o->joint.dynamic_log_torque_prior_sigma,
                  "joint: prior sigma of each node's log torque offset about 0 where the torque matters [-]")
      ->capture_default_str();
  cmd->add_option("--asymmetry-prior", o->joint.inertia_asymmetry_prior_sigma,
                  "joint: prior sigma of the transverse inertia asymmetry c1 = (I_yy - I_zz) / (I_yy + I_zz), "
                  "c2 = 2 I_yz / (I_yy + I_zz) about 0 (dynamic model: the body's wobble at twice the spin) [-]")
      ->capture_default_str();
  cmd->add_option("--anchor-trim", o->joint.anchor_trim_factor,
                  "joint: shrink the anchor where its misfit exceeds this x the median (0: never)")
      ->capture_default_str();
  cmd->callback([action, o] { *action = [o] { return Run(*o); }; });
}

}  // namespace spinaxis::cli
