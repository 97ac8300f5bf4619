// \brief Sensitivity studies (`spinaxis sweep`): Monte Carlo trials of a study (sweep_study.h) run
//        in parallel, recorded append-only in trials.csv (resumable after a kill), sharded across
//        machines and merged, summarised per cell and method in summary.csv.
//
// A trial is (cell, trial index): one simulation with the seed SweepTrialSeed(study seed, cell,
// trial), then every method of the study on that same flight (common random numbers), each
// evaluated in memory against the truth (EvaluateAttitude). A record is keyed by (cell, trial,
// method). Seeds depend on nothing else, so results do not depend on scheduling, --jobs or
// sharding. Files (docs/sweep.md has the columns):
//   trials.csv  one row per record, each appended whole by one write() on an O_APPEND descriptor;
//               on restart the rows are read back (a torn last line, without its newline, is cut
//               off) and their keys are skipped.
//   summary.csv per cell and method; rewritten atomically at the end of a run and by merge.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "estimator/sweep_study.h"

namespace spinaxis {

/// splitmix64 (Steele, Lea, Flood 2014): the finaliser used to derive seeds.
std::uint64_t SplitMix64(std::uint64_t x);

/// Seed of trial `trial` of cell `cell`: splitmix64 chained over (study seed, cell, trial), modulo
/// 9e15 (the experiment's seed range). A pure function of its arguments.
std::uint64_t SweepTrialSeed(std::uint64_t study_seed, std::size_t cell, std::size_t trial);

/// One row of trials.csv: a method's result on one trial.
struct TrialRecord {
  std::size_t cell = 0;
  std::size_t trial = 0;
  std::string method;               ///< "joint" / "legacy"
  std::uint64_t seed = 0;           ///< simulation seed (SweepTrialSeed)
  std::vector<std::string> levels;  ///< the cell's level per factor (text)
  bool ok = false;                  ///< status "ok" / "failed"
  std::size_t epochs = 0;           ///< solution epochs evaluated
  double axis_rms_deg = NAN;        ///< RMS axis error over the epochs [deg]
  double axis_p95_deg = NAN;        ///< 95th percentile of the axis error [deg]
  double lunar_pitch_rms_deg = NAN; ///< RMS error of the axis-Moon angle [deg]
  double sigma_mean_deg = NAN;      ///< mean predicted sigma_axis [deg] (NaN: none)
  double sigma_rms_deg = NAN;       ///< RMS predicted sigma_axis [deg] (NaN: none)
  double cover_68 = NAN;            ///< fraction of epochs with e^T P^-1 e < 2.279 (1 sigma, 2 dof)
  double cover_95 = NAN;            ///< fraction of epochs with e^T P^-1 e < 5.991 (95%, "2 sigma")
  int converged = -1;               ///< 1 / 0; -1: not applicable (failed, or no such notion)
  double simulate_s = NAN;          ///< wall time of the simulation [s] (timing column)
  double solve_s = NAN;             ///< wall time of the solve [s] (timing column)
  std::string message;              ///< why it failed, or a note ("not converged: ..."); one line

  /// Same key and same values, timing columns (simulate_s, solve_s) excluded; NaN equals NaN.
  bool SameResult(const TrialRecord& other) const;
};

/// (cell, trial, method) as "cell/trial/method", for sets and messages.
std::string TrialKeyText(const TrialRecord& record);

/// trials.csv header for these factor keys.
std::vector<std::string> TrialsCsvHeader(const std::vector<std::string>& factor_keys);
/// One trials.csv line, '\n' included (fields with ',', '"' quoted; numbers round-trip exactly;
/// NaN written empty; newlines in the message replaced by spaces).
std::string TrialCsvLine(const TrialRecord& record);

/// Contents of a trials.csv.
struct TrialsFile {
  std::vector<std::string> factor_keys;  ///< from the header
  std::vector<TrialRecord> records;      ///< complete lines, in file order
  bool torn_tail = false;                ///< the last line had no newline (ignored)
  std::size_t complete_bytes = 0;        ///< bytes up to and including the last newline
};

/// Read trials.csv. A missing or empty file gives no records (factor_keys empty). Throws
/// InputError naming the file and line on a bad header or a bad complete line.
TrialsFile ReadTrialsCsv(const std::string& path);

/// Summary of one (cell, method) over its records.
struct SweepSummaryRow {
  std::size_t cell = 0;
  std::vector<std::string> levels;
  std::string method;
  std::size_t trials = 0;           ///< records
  std::size_t failures = 0;         ///< records with status failed
  double axis_rms_deg = NAN;        ///< RMS over the ok trials of their axis RMS [deg]
  double axis_p95_deg = NAN;        ///< 95th percentile over the ok trials of their axis RMS [deg]
  double lunar_pitch_rms_deg = NAN; ///< RMS over trials of the lunar pitch RMS [deg]
  double sigma_mean_deg = NAN;      ///< mean over trials of the mean predicted sigma_axis [deg]
  double cover_68 = NAN;            ///< mean over trials of cover_68 (0.683 if honest)
  double cover_95 = NAN;            ///< mean over trials of cover_95 (0.95 if honest)
  double error_over_sigma = NAN;    ///< axis_rms_deg / RMS over trials of sigma_rms_deg (1: honest)
  double solve_s_mean = NAN;        ///< mean solve time [s] (timing column)
};

/// Per (cell, method), sorted by cell then method name.
std::vector<SweepSummaryRow> SummariseTrials(const std::vector<TrialRecord>& records);
/// Write summary.csv atomically (cell, factor columns, method, the statistics). Throws InputError.
void WriteSummaryCsv(const std::string& path, const std::vector<std::string>& factor_keys,
                     const std::vector<SweepSummaryRow>& rows);
/// The printed table.
std::string SummaryTable(const std::vector<std::string>& factor_keys,
                         const std::vector<SweepSummaryRow>& rows);

/// One unit of work: a trial and the methods still to run on it.
struct TrialTask {
  std::size_t cell = 0;
  std::size_t trial = 0;
  std::uint64_t seed = 0;
  std::vector<SweepMethod> methods;
};

/// Runs one trial: returns one record per method of the task (key, seed and levels filled by the
/// caller may be overwritten). Must be thread-safe. An exception it throws is caught by the runner
/// and recorded as failed for every method of the task.
using TrialFunction = std::function<std::vector<TrialRecord>(const SweepStudy&, const TrialTask&)>;

/// The real trial: Simulate(cell.experiment, cell.flight, seed), then SolveJoint / SolveLegacy with
/// the cell's options, EvaluateAttitude against the truth. Never throws for a failed simulation or
/// solve: those are records with status failed and the message.
std::vector<TrialRecord> RunSweepTrial(const SweepStudy& study, const TrialTask& task);

/// How to run a study.
struct SweepRunOptions {
  std::string out_dir;          ///< created if needed; holds trials.csv, summary.csv, study.yaml
  int jobs = 0;                 ///< worker threads; <= 0: std::thread::hardware_concurrency()
  int shard_index = 1;          ///< K of --shard K/N, 1-based
  int shard_count = 1;          ///< N
  TrialFunction trial;          ///< empty: RunSweepTrial
  std::ostream* progress = nullptr;  ///< progress lines (nullptr: none)
  bool progress_tty = false;    ///< rewrite one line in place ('\r') instead of printing lines
  double progress_interval_s = 10.0;  ///< seconds between plain lines (TTY: 0.5 s)
  std::string study_text;       ///< copied to out_dir/study.yaml when non-empty and absent
};

/// What a run did.
struct SweepRunResult {
  std::size_t keys_in_shard = 0;   ///< records this shard owns
  std::size_t keys_done_before = 0;  ///< already in trials.csv at start
  std::size_t trials_run = 0;      ///< trials simulated in this run
  std::size_t records_written = 0; ///< rows appended
  std::size_t failures = 0;        ///< failed rows appended
  bool torn_tail_removed = false;  ///< a torn last line was cut off
  double seconds = 0.0;            ///< wall time [s]
  double trials_per_s = 0.0;       ///< trials_run / seconds
  std::vector<TrialRecord> records;  ///< every record of trials.csv after the run
  std::vector<SweepSummaryRow> summary;
};

/// Run (or resume) the study's shard into options.out_dir: skip keys already in trials.csv,
/// run the rest on `jobs` threads, append each record as it completes, then rewrite summary.csv.
/// Throws InputError when out_dir holds a trials.csv of another study (different factors, or a
/// row whose seed or levels disagree with this study), or on bad options.
SweepRunResult RunSweep(const SweepStudy& study, const SweepRunOptions& options);

/// Merge shard folders: union of their trials.csv rows (keys seen twice must hold the same
/// result, timing excluded, else InputError naming both folders and the key), written sorted by
/// key to out_dir/trials.csv with summary.csv, atomically. Returns the merged records.
std::vector<TrialRecord> MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                                     std::vector<std::string>* factor_keys = nullptr);

/// 1 then `max_workers` workers on the same first `trials` trials of the study (in memory, no
/// files): wall times and speed-up.
struct SweepScaling {
  std::size_t trials = 0;
  int workers = 2;
  double seconds_1 = 0.0;        ///< [s] with 1 worker
  double seconds_n = 0.0;        ///< [s] with `workers`
  double speedup = 0.0;          ///< seconds_1 / seconds_n
  bool same_results = false;     ///< both runs gave the same records (timing excluded)
};
SweepScaling MeasureSweepScaling(const SweepStudy& study, std::size_t trials, int workers,
                                 const TrialFunction& trial = {});

}  // namespace spinaxis
