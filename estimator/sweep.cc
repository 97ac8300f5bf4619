// \brief Sensitivity studies: trials, trials.csv, the parallel resumable runner, summary, merge.
#include "estimator/sweep.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <ostream>
#include <set>
#include <thread>
#include <tuple>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include "estimator/bundle.h"
#include "estimator/csv.h"
#include "estimator/evaluation.h"
#include "estimator/json.h"
#include "estimator/simulator.h"
#include "estimator/signal.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Columns after the factor columns, in order.
const std::vector<std::string>& TailColumns() {
  static const std::vector<std::string> cols = {
      "status",         "epochs",    "axis_rms_deg", "axis_p95_deg", "lunar_pitch_rms_deg",
      "sigma_mean_deg", "sigma_rms_deg", "cover_68",  "cover_95",     "converged",
      "simulate_s",     "solve_s",   "message"};
  return cols;
}
const std::vector<std::string> kHeadColumns = {"cell", "trial", "method", "seed"};

// ---- CSV fields with RFC 4180 quoting (factor levels like "[1, 2]" and messages need it). ----

std::string QuoteField(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string JoinFields(const std::vector<std::string>& fields) {
  std::string line;
  for (size_t i = 0; i < fields.size(); ++i) line += (i ? "," : "") + QuoteField(fields[i]);
  return line + "\n";
}

// Split one line (no newline) into fields; nullopt on a bad quote.
std::optional<std::vector<std::string>> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  std::string cur;
  size_t i = 0;
  bool field_start = true;
  while (true) {
    if (field_start && i < line.size() && line[i] == '"') {
      ++i;
      while (true) {
        if (i >= line.size()) return std::nullopt;
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            cur += '"';
            i += 2;
            continue;
          }
          ++i;
          break;
        }
        cur += line[i++];
      }
      if (i < line.size() && line[i] != ',') return std::nullopt;
    }
    while (i < line.size() && line[i] != ',') cur += line[i++];
    fields.push_back(cur);
    cur.clear();
    if (i >= line.size()) break;
    ++i;  // the comma
    field_start = true;
  }
  return fields;
}

std::string Num(double v) { return std::isfinite(v) ? FormatRoundTrip(v) : ""; }

std::string OneLine(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}

bool SameDouble(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

std::tuple<size_t, size_t, std::string> KeyOf(const TrialRecord& r) {
  return {r.cell, r.trial, r.method};
}

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = static_cast<long>(std::lround(s));
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm%02lds", t / 3600, (t / 60) % 60, t % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", t);
  }
  return buf;
}

// Records for `task` all failed with `message`.
std::vector<TrialRecord> FailedRecords(const TrialTask& task, const std::string& message) {
  std::vector<TrialRecord> out;
  for (SweepMethod m : task.methods) {
    TrialRecord r;
    r.method = SweepMethodName(m);
    r.ok = false;
    r.message = message;
    out.push_back(r);
  }
  return out;
}

std::string ExceptionText(const std::exception_ptr& ep) {
  try {
    std::rethrow_exception(ep);
  } catch (const InputError& e) {
    return std::string("input error: ") + e.what();
  } catch (const ComputationError& e) {
    return std::string("computation failed: ") + e.what();
  } catch (const std::exception& e) {
    return std::string("unexpected error: ") + e.what();
  } catch (...) {
    return "unexpected error (not a std::exception)";
  }
}

// Run `tasks` on `jobs` threads; `sink` receives each task's finished records (called under a
// mutex, in completion order). `tick` is called by the calling thread about every `interval_s`
// while the workers run, and once at the end.
void RunTasks(const SweepStudy& study, const std::vector<TrialTask>& tasks, int jobs,
              const TrialFunction& trial,
              const std::function<void(const TrialTask&, std::vector<TrialRecord>&)>& sink,
              const std::function<void()>& tick, double interval_s) {
  std::atomic<size_t> next{0};
  std::mutex mutex;
  std::condition_variable cv;
  size_t finished = 0;
  std::exception_ptr sink_error;
  auto worker = [&] {
    while (true) {
      const size_t i = next.fetch_add(1);
      if (i >= tasks.size()) return;
      const TrialTask& task = tasks[i];
      std::vector<TrialRecord> records;
      try {
        records = trial(study, task);
        if (records.size() != task.methods.size()) {
          records = FailedRecords(task, "computation failed: the trial function returned " +
                                            std::to_string(records.size()) + " records for " +
                                            std::to_string(task.methods.size()) + " methods");
        }
      } catch (...) {
        records = FailedRecords(task, ExceptionText(std::current_exception()));
      }
      // The key, seed, levels and method come from the task, whatever the function set.
      for (size_t k = 0; k < records.size(); ++k) {
        TrialRecord& r = records[k];
        r.cell = task.cell;
        r.trial = task.trial;
        r.seed = task.seed;
        r.method = SweepMethodName(task.methods[k]);
        r.levels = study.cells[task.cell].labels;
        r.message = OneLine(r.message);
        if (!r.ok && r.message.empty()) r.message = "failed (no message)";
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (!sink_error) {
          try {
            sink(task, records);
          } catch (...) {
            sink_error = std::current_exception();
            next.store(tasks.size());  // stop handing out work
          }
        }
        ++finished;
      }
      cv.notify_all();
    }
  };
  const int n = std::max(1, std::min<int>(jobs, static_cast<int>(std::max<size_t>(tasks.size(), 1))));
  std::vector<std::thread> threads;
  for (int k = 0; k < n; ++k) threads.emplace_back(worker);
  {
    std::unique_lock<std::mutex> lock(mutex);
    while (finished < tasks.size() && !sink_error) {
      cv.wait_for(lock, std::chrono::duration<double>(interval_s));
      if (tick) {
        lock.unlock();
        tick();
        lock.lock();
      }
    }
  }
  for (std::thread& t : threads) t.join();
  if (sink_error) std::rethrow_exception(sink_error);
}

// Write a whole buffer with one write() call (a short write is an error: disk full).
void WriteWhole(int fd, const std::string& text, const std::string& path) {
  const ssize_t n = ::write(fd, text.data(), text.size());
  if (n != static_cast<ssize_t>(text.size())) {
    throw InputError(path + ": cannot append a row (" +
                     (n < 0 ? std::string(std::strerror(errno)) : "short write, disk full?") + ")");
  }
}

std::string SummaryCsvText(const std::vector<std::string>& factor_keys,
                           const std::vector<SweepSummaryRow>& rows) {
  std::vector<std::string> header{"cell"};
  for (const std::string& k : factor_keys) header.push_back(k);
  for (const char* c : {"method", "trials", "failures", "axis_rms_deg", "axis_p95_deg",
                        "lunar_pitch_rms_deg", "sigma_mean_deg", "cover_68", "cover_95",
                        "error_over_sigma", "solve_s_mean"}) {
    header.push_back(c);
  }
  std::string text = JoinFields(header);
  for (const SweepSummaryRow& r : rows) {
    std::vector<std::string> f{std::to_string(r.cell)};
    for (size_t k = 0; k < factor_keys.size(); ++k) f.push_back(k < r.levels.size() ? r.levels[k] : "");
    f.push_back(r.method);
    f.push_back(std::to_string(r.trials));
    f.push_back(std::to_string(r.failures));
    for (double v : {r.axis_rms_deg, r.axis_p95_deg, r.lunar_pitch_rms_deg, r.sigma_mean_deg, r.cover_68,
                     r.cover_95, r.error_over_sigma, r.solve_s_mean}) {
      f.push_back(Num(v));
    }
    text += JoinFields(f);
  }
  return text;
}

}  // namespace

// ---- Seeds ----

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

std::uint64_t SweepTrialSeed(std::uint64_t study_seed, std::size_t cell, std::size_t trial) {
  std::uint64_t h = SplitMix64(study_seed);
  h = SplitMix64(h ^ static_cast<std::uint64_t>(cell));
  h = SplitMix64(h ^ static_cast<std::uint64_t>(trial));
  return h % 9000000000000000ULL;  // the experiment's seed range [0, 9e15)
}

// ---- Records and trials.csv ----

bool TrialRecord::SameResult(const TrialRecord& o) const {
  return cell == o.cell && trial == o.trial && method == o.method && seed == o.seed &&
         levels == o.levels && ok == o.ok && epochs == o.epochs &&
         SameDouble(axis_rms_deg, o.axis_rms_deg) && SameDouble(axis_p95_deg, o.axis_p95_deg) &&
         SameDouble(lunar_pitch_rms_deg, o.lunar_pitch_rms_deg) &&
         SameDouble(sigma_mean_deg, o.sigma_mean_deg) && SameDouble(sigma_rms_deg, o.sigma_rms_deg) &&
         SameDouble(cover_68, o.cover_68) && SameDouble(cover_95, o.cover_95) &&
         converged == o.converged && message == o.message;
}

std::string TrialKeyText(const TrialRecord& r) {
  return "cell " + std::to_string(r.cell) + " trial " + std::to_string(r.trial) + " method " + r.method;
}

std::vector<std::string> TrialsCsvHeader(const std::vector<std::string>& factor_keys) {
  std::vector<std::string> h = kHeadColumns;
  h.insert(h.end(), factor_keys.begin(), factor_keys.end());
  h.insert(h.end(), TailColumns().begin(), TailColumns().end());
  return h;
}

std::string TrialCsvLine(const TrialRecord& r) {
  std::vector<std::string> f{std::to_string(r.cell), std::to_string(r.trial), r.method,
                             std::to_string(r.seed)};
  f.insert(f.end(), r.levels.begin(), r.levels.end());
  f.push_back(r.ok ? "ok" : "failed");
  f.push_back(std::to_string(r.epochs));
  for (double v : {r.axis_rms_deg, r.axis_p95_deg, r.lunar_pitch_rms_deg, r.sigma_mean_deg,
                   r.sigma_rms_deg, r.cover_68, r.cover_95}) {
    f.push_back(Num(v));
  }
  f.push_back(r.converged < 0 ? "" : std::to_string(r.converged));
  f.push_back(Num(r.simulate_s));
  f.push_back(Num(r.solve_s));
  f.push_back(OneLine(r.message));
  return JoinFields(f);
}

TrialsFile ReadTrialsCsv(const std::string& path) {
  TrialsFile out;
  std::error_code ec;
  if (!fs::exists(path, ec)) return out;
  const std::string text = ReadTextFile(path);
  const size_t last_nl = text.rfind('\n');
  out.complete_bytes = last_nl == std::string::npos ? 0 : last_nl + 1;
  out.torn_tail = out.complete_bytes < text.size();
  if (out.complete_bytes == 0) return out;
  auto fail = [&path](int line, const std::string& what) -> void {
    throw InputError(path + ":" + std::to_string(line) + ": " + what);
  };
  size_t pos = 0;
  int line_no = 0;
  size_t n_fields = 0;
  const size_t n_tail = TailColumns().size();
  while (pos < out.complete_bytes) {
    const size_t nl = text.find('\n', pos);
    std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto fields = SplitFields(line);
    if (!fields) fail(line_no, "unbalanced quotes");
    if (line_no == 1) {
      const std::vector<std::string>& h = *fields;
      bool good = h.size() >= kHeadColumns.size() + n_tail &&
                  std::equal(kHeadColumns.begin(), kHeadColumns.end(), h.begin()) &&
                  std::equal(TailColumns().begin(), TailColumns().end(), h.end() - n_tail);
      if (!good) {
        fail(1, "not a trials.csv header (expected cell,trial,method,seed,<factor keys>,status,...,message)");
      }
      out.factor_keys.assign(h.begin() + kHeadColumns.size(), h.end() - n_tail);
      n_fields = h.size();
      continue;
    }
    const std::vector<std::string>& f = *fields;
    if (f.size() != n_fields) {
      fail(line_no, std::to_string(f.size()) + " fields, the header has " + std::to_string(n_fields));
    }
    size_t i = 0;
    auto as_uint = [&](const std::string& name) -> std::uint64_t {
      const std::string& s = f[i++];
      std::uint64_t v = 0;
      const auto [p, e] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (e != std::errc() || p != s.data() + s.size() || s.empty()) {
        fail(line_no, name + " '" + s + "' is not a non-negative integer");
      }
      return v;
    };
    auto as_double = [&](const std::string& name) -> double {
      const std::string& s = f[i++];
      if (s.empty()) return NAN;
      double v = 0;
      const auto [p, e] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (e != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) {
        fail(line_no, name + " '" + s + "' is not a finite number");
      }
      return v;
    };
    TrialRecord r;
    r.cell = as_uint("cell");
    r.trial = as_uint("trial");
    r.method = f[i++];
    if (r.method != "joint" && r.method != "legacy") fail(line_no, "method '" + r.method + "' is not joint or legacy");
    r.seed = as_uint("seed");
    for (size_t k = 0; k < out.factor_keys.size(); ++k) r.levels.push_back(f[i++]);
    const std::string status = f[i++];
    if (status != "ok" && status != "failed") fail(line_no, "status '" + status + "' is not ok or failed");
    r.ok = status == "ok";
    r.epochs = as_uint("epochs");
    r.axis_rms_deg = as_double("axis_rms_deg");
    r.axis_p95_deg = as_double("axis_p95_deg");
    r.lunar_pitch_rms_deg = as_double("lunar_pitch_rms_deg");
    r.sigma_mean_deg = as_double("sigma_mean_deg");
    r.sigma_rms_deg = as_double("sigma_rms_deg");
    r.cover_68 = as_double("cover_68");
    r.cover_95 = as_double("cover_95");
    if (f[i].empty()) {
      r.converged = -1;
      ++i;
    } else {
      r.converged = static_cast<int>(as_uint("converged"));
    }
    r.simulate_s = as_double("simulate_s");
    r.solve_s = as_double("solve_s");
    r.message = f[i++];
    out.records.push_back(std::move(r));
  }
  return out;
}

// ---- Summary ----

std::vector<SweepSummaryRow> SummariseTrials(const std::vector<TrialRecord>& records) {
  std::map<std::pair<size_t, std::string>, std::vector<const TrialRecord*>> groups;
  for (const TrialRecord& r : records) groups[{r.cell, r.method}].push_back(&r);
  std::vector<SweepSummaryRow> rows;
  for (const auto& [key, group] : groups) {
    SweepSummaryRow s;
    s.cell = key.first;
    s.method = key.second;
    s.levels = group.front()->levels;
    s.trials = group.size();
    std::vector<double> axis;
    double sum_axis2 = 0, sum_lp2 = 0, sum_sigma = 0, sum_c68 = 0, sum_c95 = 0, sum_solve = 0;
    double sum_axis2_s = 0, sum_sigma2_s = 0;
    size_t n_lp = 0, n_sigma = 0, n_c68 = 0, n_c95 = 0, n_solve = 0, n_ratio = 0;
    for (const TrialRecord* r : group) {
      if (std::isfinite(r->solve_s)) sum_solve += r->solve_s, ++n_solve;
      if (!r->ok) {
        ++s.failures;
        continue;
      }
      if (std::isfinite(r->axis_rms_deg)) {
        axis.push_back(r->axis_rms_deg);
        sum_axis2 += r->axis_rms_deg * r->axis_rms_deg;
        if (std::isfinite(r->sigma_rms_deg)) {
          sum_axis2_s += r->axis_rms_deg * r->axis_rms_deg;
          sum_sigma2_s += r->sigma_rms_deg * r->sigma_rms_deg;
          ++n_ratio;
        }
      }
      if (std::isfinite(r->lunar_pitch_rms_deg)) sum_lp2 += r->lunar_pitch_rms_deg * r->lunar_pitch_rms_deg, ++n_lp;
      if (std::isfinite(r->sigma_mean_deg)) sum_sigma += r->sigma_mean_deg, ++n_sigma;
      if (std::isfinite(r->cover_68)) sum_c68 += r->cover_68, ++n_c68;
      if (std::isfinite(r->cover_95)) sum_c95 += r->cover_95, ++n_c95;
    }
    if (!axis.empty()) {
      s.axis_rms_deg = std::sqrt(sum_axis2 / axis.size());
      s.axis_p95_deg = Percentile(axis, 0.95);
    }
    if (n_lp) s.lunar_pitch_rms_deg = std::sqrt(sum_lp2 / n_lp);
    if (n_sigma) s.sigma_mean_deg = sum_sigma / n_sigma;
    if (n_c68) s.cover_68 = sum_c68 / n_c68;
    if (n_c95) s.cover_95 = sum_c95 / n_c95;
    if (n_ratio && sum_sigma2_s > 0) s.error_over_sigma = std::sqrt(sum_axis2_s / sum_sigma2_s);
    if (n_solve) s.solve_s_mean = sum_solve / n_solve;
    rows.push_back(std::move(s));
  }
  return rows;
}

void WriteSummaryCsv(const std::string& path, const std::vector<std::string>& factor_keys,
                     const std::vector<SweepSummaryRow>& rows) {
  WriteTextAtomic(path, SummaryCsvText(factor_keys, rows));
}

std::string SummaryTable(const std::vector<std::string>& factor_keys,
                         const std::vector<SweepSummaryRow>& rows) {
  std::vector<size_t> widths;
  for (size_t k = 0; k < factor_keys.size(); ++k) {
    size_t w = factor_keys[k].size();
    for (const SweepSummaryRow& r : rows) w = std::max(w, k < r.levels.size() ? r.levels[k].size() : 0);
    widths.push_back(w);
  }
  auto pad = [](const std::string& s, size_t w) { return s + std::string(w > s.size() ? w - s.size() : 0, ' '); };
  std::string out = "cell  ";
  for (size_t k = 0; k < factor_keys.size(); ++k) out += pad(factor_keys[k], widths[k]) + "  ";
  out += "method  trials  failed  axis_rms  axis_p95  sigma_mean  err/sigma  cover68  cover95  solve_s\n";
  auto num = [](double v, int prec) {
    char buf[32];
    if (!std::isfinite(v)) return std::string("-");
    std::snprintf(buf, sizeof buf, "%.*f", prec, v);
    return std::string(buf);
  };
  for (const SweepSummaryRow& r : rows) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "%4zu  ", r.cell);
    out += buf;
    for (size_t k = 0; k < factor_keys.size(); ++k) out += pad(k < r.levels.size() ? r.levels[k] : "", widths[k]) + "  ";
    std::snprintf(buf, sizeof buf, "%-6s  %6zu  %6zu  %8s  %8s  %10s  %9s  %7s  %7s  %7s\n", r.method.c_str(),
                  r.trials, r.failures, num(r.axis_rms_deg, 4).c_str(), num(r.axis_p95_deg, 4).c_str(),
                  num(r.sigma_mean_deg, 4).c_str(), num(r.error_over_sigma, 2).c_str(),
                  num(r.cover_68, 3).c_str(), num(r.cover_95, 3).c_str(), num(r.solve_s_mean, 2).c_str());
    out += buf;
  }
  out += "(axis_rms: RMS over trials of each trial's RMS axis error [deg]; axis_p95: 95th percentile of it;\n"
         " sigma_mean: mean predicted sigma_axis [deg]; cover68/cover95: fraction of epochs with\n"
         " e^T P^-1 e below 2.279 / 5.991, 0.683 / 0.95 when the covariance is honest)\n";
  return out;
}

// ---- The real trial ----

std::vector<TrialRecord> RunSweepTrial(const SweepStudy& study, const TrialTask& task) {
  if (task.cell >= study.cells.size()) throw InputError("sweep: cell " + std::to_string(task.cell) + " out of range");
  const SweepCell& cell = study.cells[task.cell];
  std::vector<TrialRecord> out(task.methods.size());
  for (size_t k = 0; k < out.size(); ++k) out[k].method = SweepMethodName(task.methods[k]);
  const auto t_sim = Clock::now();
  std::optional<SimulationResult> sim;
  try {
    sim = Simulate(cell.experiment, cell.flight, task.seed);
  } catch (...) {
    const std::string msg = "simulation: " + ExceptionText(std::current_exception());
    for (TrialRecord& r : out) r.message = msg, r.simulate_s = Seconds(t_sim);
    return out;
  }
  const double simulate_s = Seconds(t_sim);
  for (size_t k = 0; k < out.size(); ++k) {
    TrialRecord& r = out[k];
    r.simulate_s = simulate_s;
    const auto t_solve = Clock::now();
    try {
      AttitudeSolution attitude;
      if (task.methods[k] == SweepMethod::kJoint) {
        JointSolution js = SolveJoint(sim->bundle, cell.joint);
        r.converged = js.converged ? 1 : 0;
        if (!js.converged) r.message = "not converged: " + js.termination;
        attitude = std::move(js.attitude);
      } else {
        LegacySolution ls = SolveLegacy(sim->bundle, cell.legacy);
        attitude = std::move(ls.attitude);
      }
      r.solve_s = Seconds(t_solve);
      const Evaluation ev = EvaluateAttitude(sim->bundle, attitude);
      const ErrorStats& w = ev.window;
      if (w.epochs == 0) throw InputError("no solution epoch inside the flight's segments.window");
      r.ok = true;
      r.epochs = w.epochs;
      r.axis_rms_deg = w.axis_rms_deg;
      r.axis_p95_deg = w.axis_p95_deg;
      r.lunar_pitch_rms_deg = w.lunar_pitch_rms_deg;
      r.sigma_mean_deg = w.sigma_mean_deg;
      r.sigma_rms_deg = w.sigma_rms_deg;
      r.cover_68 = w.chi2_below_68;
      r.cover_95 = w.chi2_below_95;
    } catch (...) {
      if (!std::isfinite(r.solve_s)) r.solve_s = Seconds(t_solve);
      r.ok = false;
      r.message = SweepMethodName(task.methods[k]) + ": " + ExceptionText(std::current_exception());
    }
  }
  return out;
}

// ---- The runner ----

SweepRunResult RunSweep(const SweepStudy& study, const SweepRunOptions& o) {
  if (o.shard_count < 1 || o.shard_index < 1 || o.shard_index > o.shard_count) {
    throw InputError("sweep: --shard " + std::to_string(o.shard_index) + "/" + std::to_string(o.shard_count) +
                     ": expected K/N with 1 <= K <= N");
  }
  if (o.out_dir.empty()) throw InputError("sweep: no output folder");
  if (study.cells.empty() || study.methods.empty()) throw InputError("sweep: the study has no cell or no method");
  const auto t_start = Clock::now();
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) throw InputError(o.out_dir + ": cannot create the output folder (" + ec.message() + ")");
  const std::string path = (fs::path(o.out_dir) / "trials.csv").string();

  // One run per folder at a time (the lock goes away with the process, even on SIGKILL).
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    throw InputError(path + ": another spinaxis sweep is writing into " + o.out_dir);
  }

  SweepRunResult result;
  TrialsFile existing = ReadTrialsCsv(path);
  const std::vector<std::string> keys = study.FactorKeys();
  if (existing.complete_bytes > 0 && existing.factor_keys != keys) {
    std::string have, want;
    for (const auto& k : existing.factor_keys) have += (have.empty() ? "" : ", ") + k;
    for (const auto& k : keys) want += (want.empty() ? "" : ", ") + k;
    throw InputError(path + ": made by another study (factors [" + have + "], this study has [" + want +
                     "]): use another --out");
  }
  std::set<std::tuple<size_t, size_t, std::string>> done;
  std::vector<TrialRecord> records;
  for (size_t i = 0; i < existing.records.size(); ++i) {
    const TrialRecord& r = existing.records[i];
    const std::string where = path + ":" + std::to_string(i + 2) + ": ";
    if (r.cell >= study.cells.size() || r.seed != SweepTrialSeed(study.seed, r.cell, r.trial) ||
        r.levels != study.cells[r.cell].labels) {
      throw InputError(where + TrialKeyText(r) +
                       " was made by another study (its cell, seed or levels differ from this one's): "
                       "use another --out");
    }
    if (done.insert(KeyOf(r)).second) records.push_back(r);
  }
  if (existing.torn_tail) {
    if (::ftruncate(fd, static_cast<off_t>(existing.complete_bytes)) != 0) {
      throw InputError(path + ": cannot cut the torn last line (" + std::strerror(errno) + ")");
    }
    result.torn_tail_removed = true;
  }
  if (existing.complete_bytes == 0) WriteWhole(fd, JoinFields(TrialsCsvHeader(keys)), path);
  if (!o.study_text.empty()) {
    const std::string copy = (fs::path(o.out_dir) / "study.yaml").string();
    if (!fs::exists(copy, ec)) WriteTextAtomic(copy, o.study_text);
  }

  // This shard's tasks: global trial number g = cell * trials + trial, shard K takes g % N == K-1.
  std::vector<TrialTask> tasks;
  const size_t trials = static_cast<size_t>(study.trials_per_cell);
  for (size_t c = 0; c < study.cells.size(); ++c) {
    for (size_t t = 0; t < trials; ++t) {
      const size_t g = c * trials + t;
      if (g % static_cast<size_t>(o.shard_count) != static_cast<size_t>(o.shard_index - 1)) continue;
      TrialTask task{c, t, SweepTrialSeed(study.seed, c, t), {}};
      for (SweepMethod m : study.methods) {
        ++result.keys_in_shard;
        if (done.count({c, t, SweepMethodName(m)})) {
          ++result.keys_done_before;
        } else {
          task.methods.push_back(m);
        }
      }
      if (!task.methods.empty()) tasks.push_back(std::move(task));
    }
  }

  const int jobs = o.jobs > 0 ? o.jobs : std::max(1u, std::thread::hardware_concurrency());
  const TrialFunction trial = o.trial ? o.trial : TrialFunction(RunSweepTrial);
  size_t tasks_done = 0;
  const auto t_run = Clock::now();
  auto progress_line = [&](bool final_line) {
    if (!o.progress) return;
    const double elapsed = Seconds(t_run);
    const size_t left = tasks.size() - tasks_done;
    const double eta = tasks_done ? elapsed / tasks_done * left : NAN;
    char buf[256];
    std::snprintf(buf, sizeof buf, "sweep: %zu/%zu records (%zu/%zu trials this run), %zu failed, elapsed %s, ETA %s",
                  result.keys_done_before + result.records_written, result.keys_in_shard, tasks_done,
                  tasks.size(), result.failures, Duration(elapsed).c_str(),
                  final_line ? "0s" : Duration(eta).c_str());
    if (o.progress_tty) {
      *o.progress << "\r" << buf << "\x1b[K" << (final_line ? "\n" : "") << std::flush;
    } else {
      *o.progress << buf << "\n" << std::flush;
    }
  };
  std::mutex progress_mutex;  // counters are written under RunTasks' mutex; read here under ours
  auto last_plain = Clock::now();
  RunTasks(
      study, tasks, jobs, trial,
      [&](const TrialTask&, std::vector<TrialRecord>& recs) {
        std::string text;
        for (const TrialRecord& r : recs) text += TrialCsvLine(r);
        // One write() per record keeps every row whole; all rows of a trial in one call is also
        // whole, and a trial is then never half recorded.
        WriteWhole(fd, text, path);
        std::lock_guard<std::mutex> lock(progress_mutex);
        for (TrialRecord& r : recs) {
          if (!r.ok) ++result.failures;
          ++result.records_written;
          records.push_back(std::move(r));
        }
        ++tasks_done;
      },
      [&] {
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (o.progress_tty || Seconds(last_plain) >= o.progress_interval_s) {
          progress_line(false);
          last_plain = Clock::now();
        }
      },
      o.progress_tty ? 0.5 : std::min(1.0, o.progress_interval_s));
  progress_line(true);
  result.trials_run = tasks_done;
  result.seconds = Seconds(t_start);
  const double run_s = Seconds(t_run);
  result.trials_per_s = run_s > 0 ? tasks_done / run_s : 0.0;
  std::sort(records.begin(), records.end(),
            [](const TrialRecord& a, const TrialRecord& b) { return KeyOf(a) < KeyOf(b); });
  result.summary = SummariseTrials(records);
  WriteSummaryCsv((fs::path(o.out_dir) / "summary.csv").string(), keys, result.summary);
  result.records = std::move(records);
  return result;
}

// ---- Merge ----

std::vector<TrialRecord> MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                                     std::vector<std::string>* factor_keys_out) {
  if (dirs.empty()) throw InputError("sweep merge: no folder to merge");
  std::map<std::tuple<size_t, size_t, std::string>, std::pair<TrialRecord, std::string>> merged;
  std::optional<std::vector<std::string>> keys;
  std::string keys_from;
  std::string study_yaml;
  for (const std::string& dir : dirs) {
    const std::string path = (fs::path(dir) / "trials.csv").string();
    std::error_code ec;
    if (!fs::exists(path, ec)) throw InputError(dir + ": no trials.csv (not a sweep output folder)");
    const TrialsFile file = ReadTrialsCsv(path);
    if (file.complete_bytes == 0) throw InputError(path + ": empty (no header)");
    if (!keys) {
      keys = file.factor_keys;
      keys_from = dir;
    } else if (*keys != file.factor_keys) {
      throw InputError(dir + " and " + keys_from + " hold different studies (their factor columns differ)");
    }
    const std::string study_path = (fs::path(dir) / "study.yaml").string();
    if (study_yaml.empty() && fs::exists(study_path, ec)) study_yaml = ReadTextFile(study_path);
    for (const TrialRecord& r : file.records) {
      auto [it, inserted] = merged.emplace(KeyOf(r), std::make_pair(r, dir));
      if (!inserted && !it->second.first.SameResult(r)) {
        throw InputError("sweep merge: " + TrialKeyText(r) + " differs between " + it->second.second + " and " +
                         dir + " (same key, different results): not shards of one study");
      }
    }
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir + ": cannot create the output folder (" + ec.message() + ")");
  std::vector<TrialRecord> records;
  std::string text = JoinFields(TrialsCsvHeader(*keys));
  for (auto& [key, value] : merged) {
    text += TrialCsvLine(value.first);
    records.push_back(std::move(value.first));
  }
  WriteTextAtomic((fs::path(out_dir) / "trials.csv").string(), text);
  WriteSummaryCsv((fs::path(out_dir) / "summary.csv").string(), *keys, SummariseTrials(records));
  const std::string study_copy = (fs::path(out_dir) / "study.yaml").string();
  if (!study_yaml.empty() && !fs::exists(study_copy, ec)) WriteTextAtomic(study_copy, study_yaml);
  if (factor_keys_out) *factor_keys_out = *keys;
  return records;
}

// ---- Scaling ----

SweepScaling MeasureSweepScaling(const SweepStudy& study, std::size_t trials, int workers,
                                 const TrialFunction& trial_fn) {
  SweepScaling s;
  s.workers = std::max(2, workers);
  const TrialFunction trial = trial_fn ? trial_fn : TrialFunction(RunSweepTrial);
  // The first `trials` trials in the order trial-major over the cells (so every cell is sampled).
  std::vector<TrialTask> tasks;
  const size_t per_cell = static_cast<size_t>(study.trials_per_cell);
  for (size_t t = 0; t < per_cell && tasks.size() < trials; ++t) {
    for (size_t c = 0; c < study.cells.size() && tasks.size() < trials; ++c) {
      tasks.push_back({c, t, SweepTrialSeed(study.seed, c, t), study.methods});
    }
  }
  s.trials = tasks.size();
  auto run = [&](int jobs, std::vector<TrialRecord>* out) {
    const auto t0 = Clock::now();
    RunTasks(study, tasks, jobs, trial,
             [out](const TrialTask&, std::vector<TrialRecord>& recs) {
               for (TrialRecord& r : recs) out->push_back(std::move(r));
             },
             {}, 1.0);
    std::sort(out->begin(), out->end(),
              [](const TrialRecord& a, const TrialRecord& b) { return KeyOf(a) < KeyOf(b); });
    return Seconds(t0);
  };
  std::vector<TrialRecord> one, many;
  s.seconds_1 = run(1, &one);
  s.seconds_n = run(s.workers, &many);
  s.speedup = s.seconds_n > 0 ? s.seconds_1 / s.seconds_n : 0.0;
  s.same_results = one.size() == many.size() &&
                   std::equal(one.begin(), one.end(), many.begin(),
                              [](const TrialRecord& a, const TrialRecord& b) { return a.SameResult(b); });
  return s;
}

}  // namespace spinaxis
