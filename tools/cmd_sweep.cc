// \brief `spinaxis sweep STUDY.yaml [--out DIR] [--trials N] [--jobs N] [--shard K/N] [--scaling]`
//        and `spinaxis sweep merge DIR... --out DIR`: sensitivity studies (docs/sweep.md).
#include <charconv>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "estimator/csv.h"
#include "estimator/sweep.h"
#include "estimator/sweep_study.h"
#include "models/errors.h"
#include "tools/commands.h"

namespace spinaxis::cli {
namespace {

// "K/N" with 1 <= K <= N.
void ParseShard(const std::string& text, int* k, int* n) {
  const size_t slash = text.find('/');
  auto parse = [&text](const std::string& s, int* v) {
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
    if (ec != std::errc() || p != s.data() + s.size() || s.empty()) {
      throw InputError("--shard '" + text + "': expected K/N, e.g. 2/8");
    }
  };
  if (slash == std::string::npos) throw InputError("--shard '" + text + "': expected K/N, e.g. 2/8");
  parse(text.substr(0, slash), k);
  parse(text.substr(slash + 1), n);
  if (*n < 1 || *k < 1 || *k > *n) throw InputError("--shard '" + text + "': expected 1 <= K <= N");
}

// Mean simulate and solve times per method over the records of this run's folder.
std::string TimingText(const std::vector<TrialRecord>& records) {
  std::map<std::string, std::pair<double, size_t>> solve;
  double sim = 0;
  size_t n_sim = 0;
  for (const TrialRecord& r : records) {
    if (std::isfinite(r.solve_s)) {
      solve[r.method].first += r.solve_s;
      ++solve[r.method].second;
    }
    if (std::isfinite(r.simulate_s)) sim += r.simulate_s, ++n_sim;
  }
  char buf[128];
  std::string out;
  if (n_sim) {
    std::snprintf(buf, sizeof buf, "mean simulate %.2f s", sim / n_sim);
    out += buf;
  }
  for (const auto& [method, v] : solve) {
    std::snprintf(buf, sizeof buf, ", mean %s solve %.2f s", method.c_str(), v.first / v.second);
    out += buf;
  }
  return out;
}

}  // namespace

void AddSweepCommand(CLI::App& app, Action* action) {
  struct Options {
    std::string study;
    std::string out;
    int trials = 0;
    int jobs = 0;
    std::string shard = "1/1";
    bool scaling = false;
    int scaling_trials = 4;
    double progress_interval_s = 10.0;
    std::vector<std::string> merge_dirs;
    std::string merge_out;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "sweep", "sensitivity study: Monte Carlo trials of a study YAML (docs/sweep.md), parallel, resumable, shardable");
  cmd->add_option("study", o->study, "study YAML, e.g. configs/studies/lunar_uncertainty.yaml");
  cmd->add_option("--out", o->out, "output folder (default: the study's `out`, else sweeps/<name>)");
  cmd->add_option("--trials", o->trials, "trials per cell (overrides the study's `trials`)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--jobs", o->jobs, "worker threads (default: the hardware concurrency)")->check(CLI::Range(1, 1024));
  cmd->add_option("--shard", o->shard, "run the K-th of N disjoint parts (K from 1 to N), e.g. 3/8");
  cmd->add_flag("--scaling", o->scaling,
                "only measure: run --scaling-trials trials with 1 then 2 workers (in memory) and print the speed-up");
  cmd->add_option("--scaling-trials", o->scaling_trials, "trials of the --scaling measurement")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--progress-interval", o->progress_interval_s,
                  "seconds between progress lines when stderr is not a terminal")
      ->check(CLI::Range(0.05, 3600.0));
  cmd->require_subcommand(0, 1);

  CLI::App* merge = cmd->add_subcommand(
      "merge", "merge shard folders (union of trials.csv, duplicates must agree) and rewrite summary.csv");
  merge->add_option("dirs", o->merge_dirs, "shard output folders")->required();
  merge->add_option("--out", o->merge_out, "merged output folder (may be one of the inputs)")->required();
  merge->callback([action, o] {
    *action = [o] {
      std::vector<std::string> keys;
      const std::vector<TrialRecord> records = MergeSweeps(o->merge_dirs, o->merge_out, &keys);
      size_t failed = 0;
      for (const TrialRecord& r : records) failed += r.ok ? 0 : 1;
      std::cout << "merged " << o->merge_dirs.size() << " folders into " << o->merge_out << ": "
                << records.size() << " records (" << failed << " failed); wrote trials.csv, summary.csv\n";
      std::cout << SummaryTable(keys, SummariseTrials(records));
      return 0;
    };
  });

  cmd->callback([action, o, merge] {
    if (merge->parsed()) return;
    *action = [o] {
      if (o->study.empty()) throw InputError("spinaxis sweep: give a study YAML (or `sweep merge DIR... --out DIR`)");
      SweepStudy study = LoadSweepStudy(o->study);
      if (o->trials > 0) study.trials_per_cell = o->trials;
      const int jobs = o->jobs > 0 ? o->jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      std::string methods;
      for (SweepMethod m : study.methods) methods += (methods.empty() ? "" : ", ") + SweepMethodName(m);
      if (o->scaling) {
        std::cout << "sweep " << study.name << ": scaling measurement, " << o->scaling_trials
                  << " trials (methods " << methods << ") with 1 then 2 workers\n" << std::flush;
        const SweepScaling s = MeasureSweepScaling(study, static_cast<size_t>(o->scaling_trials), 2);
        char buf[256];
        std::snprintf(buf, sizeof buf,
                      "1 worker: %.2f s (%.3f trials/s); %d workers: %.2f s (%.3f trials/s); speed-up %.2f; "
                      "results identical: %s\n",
                      s.seconds_1, s.trials / s.seconds_1, s.workers, s.seconds_n, s.trials / s.seconds_n,
                      s.speedup, s.same_results ? "yes" : "NO");
        std::cout << buf;
        return s.same_results ? 0 : 1;
      }
      SweepRunOptions ro;
      ro.out_dir = o->out.empty() ? study.out_dir : o->out;
      ro.jobs = jobs;
      ParseShard(o->shard, &ro.shard_index, &ro.shard_count);
      ro.progress = &std::cerr;
      ro.progress_tty = ::isatty(STDERR_FILENO) != 0;
      ro.progress_interval_s = o->progress_interval_s;
      ro.study_text = ReadTextFile(o->study);
      std::cout << "sweep " << study.name << ": " << study.cells.size() << " cells x " << study.trials_per_cell
                << " trials x " << study.methods.size() << " methods (" << methods << "), shard " << ro.shard_index
                << "/" << ro.shard_count << ", " << jobs << " workers, into " << ro.out_dir << "\n"
                << std::flush;
      const SweepRunResult r = RunSweep(study, ro);
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "ran %zu trials (%zu records, %zu failed) in %.1f s: %.3f trials/s on %d workers; %zu records "
                    "were done before%s\n",
                    r.trials_run, r.records_written, r.failures, r.seconds, r.trials_per_s, jobs, r.keys_done_before,
                    r.torn_tail_removed ? " (a torn last line was cut off)" : "");
      std::cout << buf;
      const std::string timing = TimingText(r.records);
      if (!timing.empty()) std::cout << timing << "\n";
      std::cout << "wrote " << ro.out_dir << "/trials.csv (" << r.records.size() << " records), " << ro.out_dir
                << "/summary.csv\n";
      std::cout << SummaryTable(study.FactorKeys(), r.summary);
      return 0;
    };
  });
}

}  // namespace spinaxis::cli
