// \brief The spinaxis command: thin glue over estimator/. Only here are errors printed.
// Exit codes: 0 success, 1 bad input or failed computation, 2 usage error.
#include <exception>
#include <iostream>

#ifdef __GLIBC__
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#endif

#include <CLI/CLI.hpp>
#include <glog/logging.h>

#include "models/errors.h"
#include "tools/commands.h"

#ifdef __GLIBC__
namespace {

// The heap grown once by 256 MB of address space and that range advised for transparent huge
// pages (where the kernel's THP mode is `madvise`, as on Debian): a whole-flight reprocessing
// touches ~140 MB of fresh memory, and 34k faults of 4 kB pages had cost ~8% of its time (perf;
// 1.61 -> 1.49 s on seed 1 with glibc's own `glibc.malloc.hugetlb=1`, which only the environment
// can set). Only touched pages are resident. Without THP, or on any failure, nothing changes.
void AdviseHugePagesForTheHeap() {
  constexpr size_t kPad = size_t{256} << 20, kHugePage = size_t{2} << 20;
  mallopt(M_TOP_PAD, static_cast<int>(kPad));
  void* probe = std::malloc(kHugePage);  // below the mmap threshold: grows the heap by the pad
  if (probe == nullptr) return;
  const uintptr_t lo = (reinterpret_cast<uintptr_t>(probe) + kHugePage - 1) & ~(kHugePage - 1);
  const uintptr_t hi = reinterpret_cast<uintptr_t>(sbrk(0)) & ~(kHugePage - 1);
  if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // advisory: errors ignored
  std::free(probe);
  mallopt(M_TOP_PAD, 128 << 10);  // glibc's default
}

}  // namespace
#endif

int main(int argc, char** argv) {
#ifdef __GLIBC__
  // Large blocks (the solver's Jacobians, the covariance's matrices, a few MB each, made and freed
  // at every solve) from the heap instead of fresh mmaps, and freed memory kept: a whole-flight
  // reprocessing took 82k page faults (~12% of its time in the kernel's page-fault path, perf),
  // 43k with these; with the heap on huge pages as well, ~1k (seed 1, /usr/bin/time -v).
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);  // above the huge-page range below: it is never given back
  AdviseHugePagesForTheHeap();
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
