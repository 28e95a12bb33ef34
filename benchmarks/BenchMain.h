#pragma once
// The main() of the Google Benchmark programs that register their benchmarks per resolution.
#include <cstdio>
#include <exception>
#include <vector>

#include <benchmark/benchmark.h>

#include "benchmarks/BenchScenes.h"

namespace nbflip::bench {

/// Takes --nbflip_resolutions (default 64 and 128), lets Google Benchmark parse its flags, calls
/// registerAll with the resolutions and runs what the filter selects. Exit 2 on a bad flag.
inline int benchmarkMain(int argc, char** argv, const char* program,
                         void (*registerAll)(const std::vector<int>&)) {
  std::vector<int> resolutions;
  try {
    resolutions = takeResolutions(argc, argv, {64, 128});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", program, e.what());
    return 2;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  registerAll(resolutions);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

}  // namespace nbflip::bench
