// bench_frames: Google Benchmark of whole frames. One iteration advances one frame (1/fps) of a
// solver on an example scene that was initialised and warmed up by one untimed frame; the state
// moves on from iteration to iteration, as in a run. BM_FrameOneThread repeats basin_dam in a
// one-thread TBB arena: its ratio to BM_Frame is the thread scaling.
//
// Names: BM_Frame/<scene>/<method>/<cells along the longest side>.
//   bench_frames [--nbflip_resolutions=64,128] [Google Benchmark flags]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include "benchmarks/BenchMain.h"
#include "benchmarks/BenchScenes.h"
#include "solver/LiquidSolver.h"

namespace nbflip {
namespace {

void frames(benchmark::State& state, const std::string& sceneName, Method method) {
  const int resolution = static_cast<int>(state.range(0));
  LiquidSolver solver(bench::exampleScene(sceneName, method, resolution), bench::builtinShapes());
  solver.initialize();
  const double frameDt = 1.0 / solver.scene().time.fps;
  int frame = 1;
  solver.advanceTo(frame * frameDt);  // warm-up, untimed

  int substeps = 0, pcgMax = 0;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const FrameAdvance adv = solver.advanceTo(++frame * frameDt);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    substeps += adv.substeps;
    pcgMax = std::max(pcgMax, adv.maxPcgIterations);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["particles"] = static_cast<double>(solver.particles().size());
  state.counters["substeps_per_frame"] = substeps / n;
  state.counters["s_per_substep"] = seconds / std::max(substeps, 1);
  state.counters["pcg_iterations_max"] = pcgMax;
}

/// Frames per run: a 128^3 FLIP frame of basin_dam takes tens of seconds on 2 cores.
int frameIterations(int resolution) {
  return resolution <= 64 ? 3 : 2;
}

}  // namespace

void registerAll(const std::vector<int>& resolutions) {
  const Method methods[] = {Method::Flip, Method::Apic, Method::NbFlip};
  for (int res : resolutions)
    for (const char* scene : {"basin_dam", "dam_break"})
      for (Method m : methods) {
        const std::string name = std::string("BM_Frame/") + scene + "/" + toString(m);
        benchmark::RegisterBenchmark(
            name.c_str(),
            [scene = std::string(scene), m](benchmark::State& st) { frames(st, scene, m); })
            ->Arg(res)
            ->Iterations(frameIterations(res))
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
      }
  // Thread scaling at the smallest resolution asked for, the two methods nbflip compare reports.
  const int res = *std::min_element(resolutions.begin(), resolutions.end());
  for (Method m : {Method::Flip, Method::NbFlip}) {
    const std::string name = std::string("BM_FrameOneThread/basin_dam/") + toString(m);
    benchmark::RegisterBenchmark(name.c_str(),
                                 [m](benchmark::State& st) {
                                   tbb::task_arena one(1);
                                   one.execute([&] { frames(st, "basin_dam", m); });
                                 })
        ->Arg(res)
        ->Iterations(frameIterations(res))
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
}

}  // namespace nbflip

int main(int argc, char** argv) {
  return nbflip::bench::benchmarkMain(argc, argv, "bench_frames", nbflip::registerAll);
}
