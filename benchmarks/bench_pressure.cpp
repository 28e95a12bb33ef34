// PCG on a dam-break-like system (tests/pressure/PressureFixture.h damBreakScene: a liquid box
// filling the corner x < 0.5, y < 0.5 of the unit domain, walls but an open top), right after
// one gravity step (the rhs of the first projection) and with a random velocity (the harder,
// every-frequency rhs), per preconditioner; one multigrid V-cycle and its setup; one product
// A x; assembly and projection.
// Tolerance 1e-6 = the scene default (PressureSettings). Run e.g.
//   build/benchmarks/bench_pressure --benchmark_filter=Pcg
// Threads: --threads N (default: all cores) caps TBB for the whole run.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>

#include <tbb/global_control.h>

#include "solver/pressure/Multigrid.h"
#include "solver/pressure/PoissonSystem.h"
#include "tests/pressure/PressureFixture.h"

namespace nbflip {
namespace {

void solve(benchmark::State& state, Preconditioner pc) {
  const test::PressureScene s =
      test::damBreakScene(static_cast<int>(state.range(0)), state.range(1) != 0);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  PressureSettings settings;
  settings.maxIterations = 10000;
  settings.preconditioner = pc;
  PcgResult r;
  for (auto _ : state) {
    std::vector<double> x(sys.size(), 0.0);
    r = solvePcg(sys, x, settings);
    benchmark::DoNotOptimize(x.data());
  }
  state.counters["unknowns"] = static_cast<double>(sys.size());
  state.counters["iterations"] = r.iterations;
  state.counters["residual"] = r.residual;
  state.counters["converged"] = r.converged ? 1 : 0;
}

void BM_Mic0Pcg(benchmark::State& state) {
  solve(state, Preconditioner::Mic0);
}
void BM_MultigridPcg(benchmark::State& state) {
  solve(state, Preconditioner::Multigrid);
}
void BM_PlainCg(benchmark::State& state) {
  solve(state, Preconditioner::None);
}

/// One application z = M^-1 r of the multigrid preconditioner (the per-iteration cost it adds
/// to CG), and separately its setup (paid once per solve).
void BM_MultigridVCycle(benchmark::State& state) {
  const test::PressureScene s = test::damBreakScene(static_cast<int>(state.range(0)), true);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  MultigridPreconditioner mg(sys);
  std::vector<double> z;
  for (auto _ : state) {
    mg.apply(sys.rhs, z);
    benchmark::DoNotOptimize(z.data());
  }
  state.counters["levels"] = mg.levels();
  state.counters["unknowns"] = static_cast<double>(sys.size());
}

/// Rebuilding the hierarchy in the memory of the previous build, as solvePcg does.
void BM_MultigridSetup(benchmark::State& state) {
  const test::PressureScene s = test::damBreakScene(static_cast<int>(state.range(0)), true);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  MultigridPreconditioner mg(sys);
  for (auto _ : state) {
    mg.build(sys);
    benchmark::DoNotOptimize(&mg);
  }
}

/// One product y = A x (once per CG iteration, besides the preconditioner).
void BM_Multiply(benchmark::State& state) {
  const test::PressureScene s = test::damBreakScene(static_cast<int>(state.range(0)), true);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  std::vector<double> y;
  for (auto _ : state) {
    sys.multiply(sys.rhs, y);
    benchmark::DoNotOptimize(y.data());
  }
}

void BM_Project(benchmark::State& state) {
  test::PressureScene s = test::damBreakScene(static_cast<int>(state.range(0)), false);
  s.settings.preconditioner = static_cast<Preconditioner>(state.range(1));
  const MacGrid start = s.velocity;
  CellField pressure;
  FaceMask valid;
  PressureResult r;
  for (auto _ : state) {
    s.velocity = start;
    r = projectPressure(s.velocity, s.input(), pressure, valid);
  }
  state.counters["iterations"] = r.iterations;
}

void BM_Assemble(benchmark::State& state) {
  const test::PressureScene s = test::damBreakScene(static_cast<int>(state.range(0)), true);
  for (auto _ : state)
    benchmark::DoNotOptimize(assemblePoisson(s.velocity, s.input()).rhs.data());
}

// Args: {cells per side, random velocity?}
// The warm-up keeps the first build of the per-thread multigrid hierarchy (page faults) out of
// the timings, as in a simulation, where every substep after the first reuses its memory.
BENCHMARK(BM_Mic0Pcg)
    ->ArgsProduct({{32, 64, 96, 128}, {0, 1}})
    ->MinWarmUpTime(0.05)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_MultigridPcg)
    ->ArgsProduct({{32, 64, 96, 128}, {0, 1}})
    ->MinWarmUpTime(0.05)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_PlainCg)
    ->ArgsProduct({{64, 128}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_MultigridVCycle)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MultigridSetup)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Multiply)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
// Args: {cells per side, Preconditioner}
BENCHMARK(BM_Project)
    ->ArgsProduct({{64, 128},
                   {static_cast<int>(Preconditioner::Mic0),
                    static_cast<int>(Preconditioner::Multigrid)}})
    ->MinWarmUpTime(0.05)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Assemble)
    ->Arg(64)
    ->Arg(128)
    ->MinWarmUpTime(0.05)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace nbflip

int main(int argc, char** argv) {
  // --threads N is ours; everything else goes to Google Benchmark.
  std::unique_ptr<tbb::global_control> threads;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--threads") == 0 && i + 1 < argc) {
      threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      std::atoi(argv[++i]));
      continue;
    }
    argv[kept++] = argv[i];
  }
  argc = kept;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
