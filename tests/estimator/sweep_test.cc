// \brief Tests of `spinaxis sweep`: study YAML (cells, located errors), trial seeds, trials.csv
//        (quoting, torn line), the parallel runner with a fake solver (order independence, resume
//        after SIGKILL, shards + merge == one run), summaries, the in-memory evaluation, and one
//        real trial on a 10 s window.
#include "estimator/sweep.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "estimator/bundle.h"
#include "estimator/csv.h"
#include "estimator/evaluation.h"
#include "estimator/simulator.h"
#include "estimator/sweep_study.h"
#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

const std::string kStudiesDir = std::string(SPINAXIS_SOURCE_DIR) + "/configs/studies";

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("spinaxis_sweep_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

// A study text on the A09.209-1 experiment (parsed as if it were in configs/studies/).
SweepStudy StudyFromText(const std::string& text, const std::string& name = "test_study.yaml") {
  return ParseSweepStudy(text, name, kStudiesDir);
}

const char* kTwoFactorStudy = R"(name: two
experiment: ../sim/a09_209_1.yaml
seed: 11
trials: 5
methods: [joint, legacy]
window_s: [150, 160]
experiment_overrides:
  span_s: [145, 165]
factors:
  - key: photometers.angle_sigma_deg
    levels: [0.5, 2.3, 8]
  - key: joint.use_readout_times
    levels: [true, false]
)";

// A deterministic fake solver: values from the seed alone; trial 3 of every cell throws, and
// `sleep_ms` per trial so that a kill lands mid-run.
TrialFunction FakeTrial(int sleep_ms = 0) {
  return [sleep_ms](const SweepStudy&, const TrialTask& task) {
    if (sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
    if (task.trial % 7 == 3) throw ComputationError("fake failure, with a comma");
    std::vector<TrialRecord> out;
    for (SweepMethod m : task.methods) {
      TrialRecord r;
      r.ok = true;
      r.epochs = 100 + task.seed % 50;
      r.axis_rms_deg = static_cast<double>(task.seed % 10007) / 1000.0 + (m == SweepMethod::kLegacy ? 1.0 : 0.0);
      r.axis_p95_deg = 2.0 * r.axis_rms_deg;
      r.lunar_pitch_rms_deg = 0.5 * r.axis_rms_deg;
      r.sigma_mean_deg = r.sigma_rms_deg = 1.0 / 3.0;
      r.cover_68 = 0.7;
      r.cover_95 = 0.9;
      r.converged = 1;
      out.push_back(r);
    }
    return out;
  };
}

std::vector<TrialRecord> SortedRecords(const std::string& dir) {
  std::vector<TrialRecord> r = ReadTrialsCsv(dir + "/trials.csv").records;
  std::sort(r.begin(), r.end(), [](const TrialRecord& a, const TrialRecord& b) {
    return std::tie(a.cell, a.trial, a.method) < std::tie(b.cell, b.trial, b.method);
  });
  return r;
}

void ExpectSameRecords(const std::vector<TrialRecord>& a, const std::vector<TrialRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(a[i].SameResult(b[i])) << "row " << i << ": " << TrialCsvLine(a[i]) << " vs " << TrialCsvLine(b[i]);
  }
}

size_t CountLines(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  size_t n = 0;
  while (std::getline(in, line)) ++n;
  return n;
}

// ---- Seeds ----

TEST(SweepSeed, SplitMix64MatchesTheReferenceSequence) {
  // splitmix64.c (Vigna): state 0 gives 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, ...; SplitMix64(x)
  // is the output for state x (the increment is applied inside).
  EXPECT_EQ(SplitMix64(0), 0xE220A8397B1DCDAFULL);
  EXPECT_EQ(SplitMix64(0x9E3779B97F4A7C15ULL), 0x6E789E6AA1B965F4ULL);
}

TEST(SweepSeed, TrialSeedsArePureDistinctAndBelowTheExperimentLimit) {
  std::set<std::uint64_t> seen;
  for (size_t c = 0; c < 20; ++c) {
    for (size_t t = 0; t < 50; ++t) {
      const std::uint64_t s = SweepTrialSeed(42, c, t);
      EXPECT_EQ(s, SweepTrialSeed(42, c, t));
      EXPECT_LT(s, 9000000000000000ULL);
      seen.insert(s);
    }
  }
  EXPECT_EQ(seen.size(), 1000u);
  EXPECT_NE(SweepTrialSeed(42, 1, 2), SweepTrialSeed(42, 2, 1));
  EXPECT_NE(SweepTrialSeed(42, 0, 0), SweepTrialSeed(43, 0, 0));
}

// ---- Study YAML ----

TEST(SweepStudy, QuickStudyBuildsEditedCells) {
  const SweepStudy s = LoadSweepStudy(kStudiesDir + "/quick.yaml");
  ASSERT_EQ(s.cells.size(), 2u);
  EXPECT_EQ(s.FactorKeys(), std::vector<std::string>{"photometers.angle_sigma_deg"});
  EXPECT_EQ(s.cells[0].labels, std::vector<std::string>{"1"});
  EXPECT_EQ(s.cells[1].labels, std::vector<std::string>{"4"});
  EXPECT_NEAR(s.cells[0].experiment.photometers.angle_sigma_rad, 1.0 * kDegToRad, 1e-15);
  EXPECT_NEAR(s.cells[1].experiment.photometers.angle_sigma_rad, 4.0 * kDegToRad, 1e-15);
  // The fixed override and the untouched keys of the base experiment.
  EXPECT_DOUBLE_EQ(s.cells[1].experiment.span.start_s, 145.0);
  EXPECT_DOUBLE_EQ(s.cells[1].experiment.span.end_s, 165.0);
  EXPECT_DOUBLE_EQ(s.cells[1].experiment.lunar_sensor.timing_sigma_s, 0.0005);
  EXPECT_DOUBLE_EQ(s.cells[0].joint.t_begin_s, 150.0);
  EXPECT_DOUBLE_EQ(s.cells[0].joint.t_end_s, 160.0);
  ASSERT_EQ(s.methods.size(), 2u);
  EXPECT_EQ(s.methods[1], SweepMethod::kLegacy);
}

TEST(SweepStudy, CellsAreTheProductWithTheLastFactorFastest) {
  const SweepStudy s = StudyFromText(kTwoFactorStudy);
  ASSERT_EQ(s.cells.size(), 6u);
  EXPECT_EQ(s.cells[1].labels, (std::vector<std::string>{"0.5", "false"}));
  EXPECT_EQ(s.cells[4].labels, (std::vector<std::string>{"8", "true"}));
  EXPECT_TRUE(s.cells[4].joint.use_readout_times);
  EXPECT_FALSE(s.cells[5].joint.use_readout_times);
  EXPECT_NEAR(s.cells[5].experiment.photometers.angle_sigma_rad, 8.0 * kDegToRad, 1e-15);
  EXPECT_EQ(s.TotalTrials(), 30u);
}

TEST(SweepStudy, AKeyAbsentFromTheBaseButKnownToTheExperimentIsAllowed) {
  const SweepStudy s = StudyFromText(R"(experiment: ../sim/a09_209_1.yaml
trials: 1
methods: [joint]
factors:
  - key: faults.spikes.fraction
    levels: [0, 0.001]
)");
  ASSERT_EQ(s.cells.size(), 2u);
  EXPECT_DOUBLE_EQ(s.cells[1].experiment.faults.spike_fraction, 0.001);
}

// Parse `text` and return the InputError's message ("" when it parses).
std::string StudyError(const std::string& text) {
  try {
    StudyFromText(text, "bad_study.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepStudy, BadStudiesNameFileLineAndKey) {
  const std::string head = "experiment: ../sim/a09_209_1.yaml\ntrials: 1\nmethods: [joint]\n";
  // Unknown top-level key, with a suggestion.
  std::string e = StudyError(head + "factorz: []\n");
  EXPECT_NE(e.find("bad_study.yaml:4:"), std::string::npos) << e;
  EXPECT_NE(e.find("factorz"), std::string::npos) << e;
  EXPECT_NE(e.find("factors"), std::string::npos) << e;
  // A factor path that is not in the base experiment (nor in the experiment's schema).
  e = StudyError(head + "factors:\n  - key: photometerz.angle_sigma_deg\n    levels: [1]\n");
  EXPECT_NE(e.find("bad_study.yaml:6:"), std::string::npos) << e;
  EXPECT_NE(e.find("photometerz"), std::string::npos) << e;
  EXPECT_NE(e.find("not in the base experiment"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'photometers'"), std::string::npos) << e;
  // A path through a scalar of the base experiment.
  e = StudyError(head + "factors:\n  - key: seed.value\n    levels: [1]\n");
  EXPECT_NE(e.find("bad_study.yaml:5:"), std::string::npos) << e;
  EXPECT_NE(e.find("not a mapping"), std::string::npos) << e;
  // A leaf the experiment does not know: located at the factor's level, with the parser's words.
  e = StudyError(head + "factors:\n  - key: photometers.angle_sigma_dg\n    levels: [1]\n");
  EXPECT_NE(e.find("bad_study.yaml:6:"), std::string::npos) << e;
  EXPECT_NE(e.find("angle_sigma_dg"), std::string::npos) << e;
  // A level the experiment rejects (a negative sigma), at the level's line.
  e = StudyError(head + "factors:\n  - key: photometers.angle_sigma_deg\n    levels:\n      - 1\n      - -2\n");
  EXPECT_NE(e.find("bad_study.yaml:8:"), std::string::npos) << e;
  EXPECT_NE(e.find("-2"), std::string::npos) << e;
  // Unknown estimator option.
  e = StudyError(head + "factors:\n  - key: joint.use_readout_time\n    levels: [true]\n");
  EXPECT_NE(e.find("bad_study.yaml:5:"), std::string::npos) << e;
  EXPECT_NE(e.find("use_readout_times"), std::string::npos) << e;
  // Bad method and missing trials.
  e = StudyError("experiment: ../sim/a09_209_1.yaml\ntrials: 1\nmethods: [joint, magic]\n");
  EXPECT_NE(e.find("bad_study.yaml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("magic"), std::string::npos) << e;
  e = StudyError("experiment: ../sim/a09_209_1.yaml\nmethods: [joint]\n");
  EXPECT_NE(e.find("trials"), std::string::npos) << e;
  // Missing base experiment.
  e = StudyError("experiment: ../sim/no_such.yaml\ntrials: 1\nmethods: [joint]\n");
  EXPECT_NE(e.find("bad_study.yaml:1:"), std::string::npos) << e;
  EXPECT_NE(e.find("no_such.yaml"), std::string::npos) << e;
}

// ---- trials.csv ----

TEST(SweepCsv, LinesRoundTripWithQuotingAndNaN) {
  TrialRecord r;
  r.cell = 3;
  r.trial = 12;
  r.method = "legacy";
  r.seed = 123456789012345ULL;
  r.levels = {"[0.001, 0.002]", "say \"hi\""};
  r.ok = false;
  r.message = "computation failed: a, b\nand \"c\"";
  r.solve_s = 0.25;
  TrialRecord ok = r;
  ok.method = "joint";
  ok.ok = true;
  ok.epochs = 501;
  ok.axis_rms_deg = 0.1 + 0.2;  // not exactly 0.3: the round trip must be exact
  ok.cover_68 = 2.0 / 3.0;
  ok.converged = 0;
  ok.message = "";
  const std::string dir = TempDir("csv");
  fs::create_directories(dir);
  std::string text;
  for (const std::string& h : TrialsCsvHeader({"a.b", "c"})) text += (text.empty() ? "" : ",") + h;
  text += "\n" + TrialCsvLine(r) + TrialCsvLine(ok);
  WriteTextAtomic(dir + "/trials.csv", text);
  const TrialsFile f = ReadTrialsCsv(dir + "/trials.csv");
  EXPECT_EQ(f.factor_keys, (std::vector<std::string>{"a.b", "c"}));
  ASSERT_EQ(f.records.size(), 2u);
  EXPECT_FALSE(f.torn_tail);
  r.message = "computation failed: a, b and \"c\"";  // newline replaced by a space
  EXPECT_TRUE(f.records[0].SameResult(r)) << TrialCsvLine(f.records[0]);
  EXPECT_TRUE(f.records[1].SameResult(ok)) << TrialCsvLine(f.records[1]);
  EXPECT_EQ(f.records[1].axis_rms_deg, 0.1 + 0.2);
  EXPECT_TRUE(std::isnan(f.records[1].axis_p95_deg));
  EXPECT_EQ(f.records[1].converged, 0);
  EXPECT_EQ(f.records[0].converged, -1);
  EXPECT_DOUBLE_EQ(f.records[0].solve_s, 0.25);
  fs::remove_all(dir);
}

TEST(SweepCsv, TornLastLineIsIgnoredAndCutOnResume) {
  SweepStudy s = LoadSweepStudy(kStudiesDir + "/quick.yaml");
  s.trials_per_cell = 4;
  const std::string full = TempDir("torn_full"), torn = TempDir("torn");
  SweepRunOptions o;
  o.jobs = 2;
  o.trial = FakeTrial();
  o.out_dir = full;
  RunSweep(s, o);
  // The same file with its last row cut in the middle (as a crash during a write would leave it).
  fs::create_directories(torn);
  std::string text = ReadTextFile(full + "/trials.csv");
  text.pop_back();
  const size_t last_nl = text.rfind('\n');
  const size_t keep = last_nl + 1 + (text.size() - last_nl - 1) / 2;
  text.resize(keep);
  {
    std::ofstream out(torn + "/trials.csv", std::ios::binary);
    out << text;
  }
  const TrialsFile f = ReadTrialsCsv(torn + "/trials.csv");
  EXPECT_TRUE(f.torn_tail);
  EXPECT_EQ(f.records.size(), 2u * 4u * 2u - 1u);
  o.out_dir = torn;
  const SweepRunResult r = RunSweep(s, o);
  EXPECT_TRUE(r.torn_tail_removed);
  EXPECT_EQ(r.keys_done_before, 15u);
  EXPECT_EQ(r.records_written, 1u);
  EXPECT_EQ(CountLines(torn + "/trials.csv"), 1u + 16u);
  ExpectSameRecords(SortedRecords(torn), SortedRecords(full));
  fs::remove_all(full);
  fs::remove_all(torn);
}

// ---- Runner ----

TEST(SweepRun, ResultsDoNotDependOnWorkersAndFailuresAreRecorded) {
  SweepStudy s = StudyFromText(kTwoFactorStudy);
  const std::string one = TempDir("jobs1"), four = TempDir("jobs4");
  SweepRunOptions o;
  o.trial = FakeTrial();
  o.jobs = 1;
  o.out_dir = one;
  const SweepRunResult r1 = RunSweep(s, o);
  o.jobs = 4;
  o.out_dir = four;
  RunSweep(s, o);
  EXPECT_EQ(r1.keys_in_shard, 6u * 5u * 2u);
  EXPECT_EQ(r1.records_written, 60u);
  EXPECT_EQ(r1.failures, 6u * 2u);  // trial 3 of each cell, both methods
  const std::vector<TrialRecord> a = SortedRecords(one), b = SortedRecords(four);
  ExpectSameRecords(a, b);
  for (const TrialRecord& r : a) {
    EXPECT_EQ(r.seed, SweepTrialSeed(11, r.cell, r.trial));
    EXPECT_EQ(r.levels, s.cells[r.cell].labels);
    if (r.trial == 3) {
      EXPECT_FALSE(r.ok);
      EXPECT_EQ(r.message, "computation failed: fake failure, with a comma");
    }
  }
  EXPECT_EQ(ReadTextFile(one + "/summary.csv"), ReadTextFile(four + "/summary.csv"));
  // Another study into the same folder is refused.
  SweepStudy other = LoadSweepStudy(kStudiesDir + "/quick.yaml");
  o.out_dir = one;
  EXPECT_THROW(RunSweep(other, o), InputError);
  fs::remove_all(one);
  fs::remove_all(four);
}

TEST(SweepRun, ResumeAfterSigkillLosesAndDuplicatesNothing) {
  SweepStudy s = LoadSweepStudy(kStudiesDir + "/quick.yaml");
  s.trials_per_cell = 30;  // 60 trials, 120 records
  const std::string killed = TempDir("killed"), clean = TempDir("clean");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // the child runs the sweep slowly until it is killed
    SweepRunOptions o;
    o.jobs = 2;
    o.trial = FakeTrial(40);
    o.out_dir = killed;
    try {
      RunSweep(s, o);
    } catch (...) {
      ::_exit(3);
    }
    ::_exit(0);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (CountLines(killed + "/trials.csv") < 1 + 20 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the child finished before it was killed";
  const size_t rows_at_kill = ReadTrialsCsv(killed + "/trials.csv").records.size();
  EXPECT_GE(rows_at_kill, 20u);
  EXPECT_LT(rows_at_kill, 120u);

  SweepRunOptions o;
  o.jobs = 2;
  o.trial = FakeTrial();
  o.out_dir = killed;
  const SweepRunResult resumed = RunSweep(s, o);
  EXPECT_EQ(resumed.keys_done_before, rows_at_kill);
  EXPECT_EQ(resumed.keys_done_before + resumed.records_written, 120u);
  o.out_dir = clean;
  RunSweep(s, o);
  EXPECT_EQ(CountLines(killed + "/trials.csv"), 1u + 120u);  // header + each key once
  ExpectSameRecords(SortedRecords(killed), SortedRecords(clean));
  EXPECT_EQ(ReadTextFile(killed + "/summary.csv"), ReadTextFile(clean + "/summary.csv"));
  // A second resume has nothing to do.
  o.out_dir = killed;
  EXPECT_EQ(RunSweep(s, o).records_written, 0u);
  fs::remove_all(killed);
  fs::remove_all(clean);
}

TEST(SweepRun, ShardsMergedEqualOneRunAndConflictsAreErrors) {
  const SweepStudy s = StudyFromText(kTwoFactorStudy);
  const std::string whole = TempDir("whole"), merged = TempDir("merged");
  SweepRunOptions o;
  o.jobs = 2;
  o.trial = FakeTrial();
  o.out_dir = whole;
  RunSweep(s, o);
  std::vector<std::string> shards;
  size_t total = 0;
  std::set<std::string> keys;
  for (int k = 1; k <= 3; ++k) {
    shards.push_back(TempDir("shard" + std::to_string(k)));
    o.out_dir = shards.back();
    o.shard_index = k;
    o.shard_count = 3;
    const SweepRunResult r = RunSweep(s, o);
    total += r.records_written;
    for (const TrialRecord& rec : r.records) keys.insert(TrialKeyText(rec));
  }
  EXPECT_EQ(total, 60u);  // disjoint and complete
  EXPECT_EQ(keys.size(), 60u);
  const std::vector<TrialRecord> m = MergeSweeps(shards, merged);
  EXPECT_EQ(m.size(), 60u);
  ExpectSameRecords(SortedRecords(merged), SortedRecords(whole));
  EXPECT_EQ(ReadTextFile(merged + "/summary.csv"), ReadTextFile(whole + "/summary.csv"));
  // Merging overlapping folders is fine when they agree...
  EXPECT_EQ(MergeSweeps({merged, shards[0]}, merged).size(), 60u);
  // ...and an error naming the key when they do not.
  std::string text = ReadTextFile(shards[1] + "/trials.csv");
  const size_t pos = text.find(",ok,");
  ASSERT_NE(pos, std::string::npos);
  const size_t digits = text.find(',', pos + 4) + 1;  // first digit of axis_rms_deg
  text[digits] = text[digits] == '9' ? '8' : '9';
  WriteTextAtomic(shards[1] + "/trials.csv", text);
  try {
    MergeSweeps({whole, shards[1]}, merged);
    ADD_FAILURE() << "conflicting shards merged";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("differs between"), std::string::npos) << e.what();
  }
  for (const std::string& d : shards) fs::remove_all(d);
  fs::remove_all(whole);
  fs::remove_all(merged);
}

// ---- Summary ----

TEST(SweepSummary, StatisticsOverTrials) {
  std::vector<TrialRecord> recs(3);
  for (size_t i = 0; i < 3; ++i) {
    recs[i].cell = 2;
    recs[i].trial = i;
    recs[i].method = "joint";
    recs[i].levels = {"4"};
  }
  recs[0].ok = recs[1].ok = true;
  recs[0].axis_rms_deg = 1.0;
  recs[1].axis_rms_deg = 3.0;
  recs[0].sigma_mean_deg = 1.0;
  recs[1].sigma_mean_deg = 2.0;
  recs[0].sigma_rms_deg = 1.0;
  recs[1].sigma_rms_deg = 2.0;
  recs[0].cover_68 = 0.5;
  recs[1].cover_68 = 0.7;
  recs[0].cover_95 = 1.0;
  recs[1].cover_95 = 0.8;
  recs[2].ok = false;
  const std::vector<SweepSummaryRow> rows = SummariseTrials(recs);
  ASSERT_EQ(rows.size(), 1u);
  const SweepSummaryRow& r = rows[0];
  EXPECT_EQ(r.trials, 3u);
  EXPECT_EQ(r.failures, 1u);
  EXPECT_NEAR(r.axis_rms_deg, std::sqrt(5.0), 1e-12);
  EXPECT_NEAR(r.axis_p95_deg, 1.0 + 0.95 * 2.0, 1e-12);
  EXPECT_NEAR(r.sigma_mean_deg, 1.5, 1e-12);
  EXPECT_NEAR(r.cover_68, 0.6, 1e-12);
  EXPECT_NEAR(r.cover_95, 0.9, 1e-12);
  EXPECT_NEAR(r.error_over_sigma, std::sqrt(10.0 / 5.0), 1e-12);
  EXPECT_NE(SummaryTable({"photometers.angle_sigma_deg"}, rows).find("2.2361"), std::string::npos);
}

// ---- In-memory evaluation (shared code path with the file version) ----

TEST(SweepEvaluation, InMemoryEqualsFileAndCountsOneAndTwoSigma) {
  const SimulationResult sim = SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/clean_cone.yaml", 5);
  const std::string dir = TempDir("eval_truth");
  WriteSimulation(sim, dir);
  const std::vector<AttitudeSample>& truth = *sim.bundle.truth;
  // Axis moved by d in elevation; covariance diag(s^2, s^2): e^T P^-1 e = (d / s)^2.
  auto solution = [&](double d_rad, double s_rad) {
    AttitudeSolution sol;
    for (size_t i = 0; i < truth.size(); i += 10) {
      const AttitudeSample& a = truth[i];
      SolutionAttitudeRow row;
      row.attitude =
          AttitudeSampleFromRotation(a.t_s, RotationNedFromAxisRoll(a.axis_el_rad + d_rad, a.axis_az_rad, a.roll_rad));
      row.cov_ee_rad2 = row.cov_aa_rad2 = s_rad * s_rad;
      row.cov_ea_rad2 = 0.0;
      row.sigma_axis_rad = std::sqrt(2.0) * s_rad;
      sol.rows.push_back(row);
    }
    return sol;
  };
  const double d = 0.2 * kDegToRad;
  const AttitudeSolution one_sigma = solution(d, d / 1.2);   // chi2 1.44 < 2.279
  const AttitudeSolution two_sigma = solution(d, d / 2.0);   // chi2 4 in [2.279, 5.991)
  const Evaluation m1 = EvaluateAttitude(sim.bundle, one_sigma);
  const Evaluation m2 = EvaluateAttitude(sim.bundle, two_sigma);
  EXPECT_NEAR(m1.window.axis_rms_deg, 0.2, 1e-3);
  EXPECT_NEAR(m1.window.chi2_below_68, 1.0, 1e-12);
  EXPECT_NEAR(m1.window.chi2_below_95, 1.0, 1e-12);
  EXPECT_NEAR(m2.window.chi2_below_68, 0.0, 1e-12);
  EXPECT_NEAR(m2.window.chi2_below_95, 1.0, 1e-12);
  EXPECT_NEAR(m1.window.sigma_mean_deg, std::sqrt(2.0) * 0.2 / 1.2, 1e-9);
  // The file version on the same data gives the same numbers.
  const std::string sol_dir = dir + "_solution";
  fs::create_directories(sol_dir);
  WriteAttitudeCsv(sol_dir + "/attitude.csv", one_sigma);
  const Evaluation f1 = EvaluateSolution(dir, sol_dir);
  EXPECT_EQ(f1.window.epochs, m1.window.epochs);
  EXPECT_NEAR(f1.window.axis_rms_deg, m1.window.axis_rms_deg, 1e-9);
  EXPECT_NEAR(f1.window.lunar_pitch_rms_deg, m1.window.lunar_pitch_rms_deg, 1e-9);
  EXPECT_NEAR(f1.window.chi2_below_68, m1.window.chi2_below_68, 1e-12);
  EXPECT_EQ(f1.segments.size(), m1.segments.size());
  FlightBundle no_truth = sim.bundle;
  no_truth.truth.reset();
  EXPECT_THROW(EvaluateAttitude(no_truth, one_sigma), InputError);
  fs::remove_all(dir);
  fs::remove_all(sol_dir);
}

// ---- The real trial: simulate, joint solve on 10 s, legacy stub recorded as failed. ----

TEST(SweepTrial, RealTrialSolvesJointAndRecordsTheLegacyFailure) {
  const SweepStudy s = LoadSweepStudy(kStudiesDir + "/quick.yaml");
  const TrialTask task{0, 0, SweepTrialSeed(s.seed, 0, 0), s.methods};
  const std::vector<TrialRecord> r = RunSweepTrial(s, task);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_TRUE(r[0].ok) << r[0].message;
  EXPECT_EQ(r[0].method, "joint");
  EXPECT_GT(r[0].epochs, 400u);  // 10 s at 50 Hz
  EXPECT_GT(r[0].axis_rms_deg, 0.0);
  EXPECT_LT(r[0].axis_rms_deg, 3.0);
  EXPECT_GT(r[0].sigma_mean_deg, 0.0);
  EXPECT_GE(r[0].cover_95, r[0].cover_68);
  EXPECT_LE(r[0].cover_95, 1.0);
  EXPECT_GT(r[0].solve_s, 0.0);
  // Today's legacy pipeline throws: a failed record with its message, not a dead study.
  if (!r[1].ok) {
    EXPECT_NE(r[1].message.find("legacy"), std::string::npos) << r[1].message;
  }
  // Same seed, same numbers (what resume and merge rely on).
  const std::vector<TrialRecord> again = RunSweepTrial(s, task);
  EXPECT_EQ(again[0].axis_rms_deg, r[0].axis_rms_deg);
  EXPECT_EQ(again[0].sigma_mean_deg, r[0].sigma_mean_deg);
}

}  // namespace
}  // namespace spinaxis
