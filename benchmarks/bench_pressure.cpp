// MIC(0)-PCG on a 64^3 dam-break-like system: a liquid box filling a quarter of the unit domain
// (x < 0.5, y < 0.5), walls but an open top, right after one gravity step (the rhs of the first
// projection) and with a random velocity (the harder, every-frequency rhs).
#include <benchmark/benchmark.h>

#include "solver/pressure/PoissonSystem.h"
#include "tests/pressure/PressureFixture.h"

namespace nbflip {
namespace {

test::PressureScene damBreak(int n, bool randomVelocity) {
  test::PressureScene s(Vec3i(n, n, n), 1.0 / n, true);
  s.dt = 1.0 / 120;
  s.setLiquid([](const Vec3d& x) {
    return test::boxSdf(x, Vec3d(-1.0, -1.0, -1.0), Vec3d(0.5, 0.5, 2.0));
  });
  if (randomVelocity) {
    s.randomVelocity(1);
    return s;
  }
  const Vec3i d = s.velocity.v().dims();
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        const bool below = j > 0 && s.phi(i, j - 1, k) < 0.0f;
        const bool above = j < n && s.phi(i, j, k) < 0.0f;
        if (below || above) s.velocity.v()(i, j, k) = static_cast<float>(-9.81 * s.dt);
      }
  return s;
}

void solve(benchmark::State& state, Preconditioner pc) {
  const test::PressureScene s = damBreak(static_cast<int>(state.range(0)), state.range(1) != 0);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  PressureSettings settings;
  settings.tolerance = 1e-6;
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
void BM_PlainCg(benchmark::State& state) {
  solve(state, Preconditioner::None);
}

void BM_Project(benchmark::State& state) {
  test::PressureScene s = damBreak(static_cast<int>(state.range(0)), false);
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
  const test::PressureScene s = damBreak(static_cast<int>(state.range(0)), true);
  for (auto _ : state)
    benchmark::DoNotOptimize(assemblePoisson(s.velocity, s.input()).rhs.data());
}

// Args: {cells per side, random velocity?}
BENCHMARK(BM_Mic0Pcg)->Args({64, 0})->Args({64, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainCg)->Args({64, 0})->Args({64, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Project)->Arg(64)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Assemble)->Arg(64)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nbflip

BENCHMARK_MAIN();
