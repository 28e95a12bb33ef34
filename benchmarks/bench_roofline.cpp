// bench_roofline: how far each solver phase is from the memory-bandwidth limit, measured in one
// run.
//
// BM_Triad/<threads>: the STREAM triad a[i] = b[i] + s c[i] over three float arrays of 2^25
// elements (384 MB, far beyond any cache), 12 bytes per element as STREAM counts them (two reads,
// one write, no write-allocate), best of kTriadRepeats passes.
// BM_Roofline/nbflip/<cells>/<threads>: whole NB-FLIP substeps of basin_dam on a warmed-up state
// (as bench_phases), each phase's seconds from the solver's PhaseTimer, and for each phase the
// bytes its passes must move per substep (phaseBytes below: every array a pass touches read or
// written once, from the state's sizes), the bandwidth that implies, and its share of the triad
// measured in the same process with the same thread count.
//
// Counters per phase P: ms_P (per substep), mb_P (model bytes per substep), gbps_P and
// triad_pct_P; triad_gbps. scripts/bench_table.py prints them as one roofline table.
// BM_CornerDrop/<cells>: the same drop in the corner of boxes of 32^3, 64^3 and 96^3 cells at one
// h: ms per substep and per phase beside the box's cells and the active set's non-air cells.
//   bench_roofline [--nbflip_resolutions=64,128] [Google Benchmark flags]
#include <algorithm>
#include <chrono>
#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "benchmarks/BenchMain.h"
#include "benchmarks/BenchScenes.h"
#include "solver/LiquidSolver.h"

namespace nbflip {
namespace {

constexpr std::size_t kTriadElements = std::size_t{1} << 25;
constexpr int kTriadRepeats = 5;
constexpr int kWarmupSubsteps = 3;

/// Bytes per second of the triad on `threads` threads (best of kTriadRepeats), in this process.
double triadBandwidth(int threads) {
  static std::map<int, double> measured;
  if (auto it = measured.find(threads); it != measured.end()) return it->second;
  static std::vector<float> a(kTriadElements, 0.0f), b(kTriadElements, 1.0f),
      c(kTriadElements, 2.0f);
  tbb::task_arena arena(threads);
  double best = 0.0;
  for (int r = 0; r < kTriadRepeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    arena.execute([&] {
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(0, kTriadElements, kTriadElements / (16 * threads)),
          [&](const tbb::blocked_range<std::size_t>& range) {
            for (std::size_t i = range.begin(); i < range.end(); ++i)
              a[i] = b[i] + 3.0f * c[i];
          },
          tbb::static_partitioner());
    });
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(a.data());
    best = std::max(best, 12.0 * kTriadElements / s);
  }
  measured[threads] = best;
  return best;
}

void triad(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  double bandwidth = 0.0;
  for (auto _ : state)
    bandwidth = triadBandwidth(threads);
  state.counters["triad_gbps"] = bandwidth / 1e9;
}

/// The bytes each phase's passes move per substep when every array a pass touches is read or
/// written once (float grids, Vec3f particles). C cells, F faces of the three components, N
/// particles, L liquid cells, I PCG iterations, P faces of P2G's footprint. It is a floor for these
/// passes, not for the method: a fused or active-set phase would need less.
std::map<std::string, double> phaseBytes(const LiquidSolver& s, double iterations,
                                         double liquidCells) {
  const double C = static_cast<double>(s.geometry().cellCount());
  const double F =
      static_cast<double>(s.velocity()[0].size() + s.velocity()[1].size() + s.velocity()[2].size());
  const double N = static_cast<double>(s.particles().size());
  const double L = liquidCells, I = iterations;
  const double P = static_cast<double>(footprintFaces(s.p2gFootprint()));
  return {
      // RK3 trace: positions read and written, the velocity grid read.
      {"advect_particles", 24 * N + 4 * F},
      // phi and u read (region test and samples), phi^0 and u^0 written.
      {"advect_grid", 8 * C + 8 * F},
      // Sort: key, positions and velocities read, permuted copies written, cell starts written;
      // splat: positions and velocities read; sums, weights and masks cleared, accumulated and
      // normalised (read and written once more) on the footprint's P faces only.
      {"p2g", (4 + 24 + 24 + 24) * N + 4 * C + 9 * P + 9 * P + 9 * P},
      // Union of spheres (positions, phi^0 read, phi written, occupancy mask and its dilation),
      // three smoothing passes, redistancing (two gathers, the closest-point choice array
      // written and read, phi written), erosion (phi and solid phi read, phi written).
      {"levelset", 12 * N + (4 + 4 + 1 + 6) * C + 3 * 8 * C + (8 + 8 + 9 + 8) * C + 12 * C},
      // Particle velocity, mask, u^0 and face phi read, combined velocity and validity written,
      // the two-layer extrapolation's gather of the masks.
      {"combine_velocity", (4 + 1 + 4) * F + 8 * C + 5 * F + 2 * F},
      {"forces", 8 * F},
      // Assembly from phi, open fractions and solid velocity into the rows (diagonal, three
      // off-diagonals and b in double, the row map); per iteration the PCG vectors (x, r, z, p,
      // Ap in double, each read and written) and the matrix once; the gradient update reads the
      // pressure and writes the velocity. The multigrid preconditioner's levels are not counted.
      {"pressure", 4 * C + 8 * F + 44 * L + I * (5 * 2 * 8 * L + 32 * L) + 4 * C + 8 * F},
      // Front gather over the masks, ring writes, then every invalid face zeroed.
      {"extrapolate", 2 * F + 4 * F + 5 * F},
      // Positions and velocities read, the new and saved grids read, velocities written.
      {"g2p", 24 * N + 8 * F + 12 * N},
      // Positions read with phi, bins and phi per cell, survivors compacted.
      {"resample", 12 * N + 4 * C + 4 * C + 24 * N},
  };
}

const LiquidSolver& warmSolver(int resolution) {
  static std::unique_ptr<LiquidSolver> solver;
  static int key = 0;
  if (!solver || key != resolution) {
    solver = std::make_unique<LiquidSolver>(
        bench::exampleScene("basin_dam", Method::NbFlip, resolution), bench::builtinShapes());
    solver->initialize();
    for (int n = 0; n < kWarmupSubsteps; ++n)
      solver->substep(std::min(solver->cflTimeStep(), 1.0 / solver->scene().time.fps));
    key = resolution;
  }
  return *solver;
}

void roofline(benchmark::State& state) {
  const int resolution = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const double triadBytesPerSecond = triadBandwidth(threads);
  LiquidSolver solver = warmSolver(resolution);
  tbb::task_arena arena(threads);
  solver.timer().reset();
  double iterations = 0.0, liquidCells = 0.0;
  for (auto _ : state) {
    const PressureResult p = arena.execute([&] {
      return solver.substep(std::min(solver.cflTimeStep(), 1.0 / solver.scene().time.fps)).pressure;
    });
    iterations += p.iterations;
    liquidCells += static_cast<double>(p.unknowns);
  }
  const double n = static_cast<double>(state.iterations());
  const auto bytes = phaseBytes(solver, iterations / n, liquidCells / n);
  for (const auto& [phase, seconds] : solver.timer().seconds()) {
    const auto it = bytes.find(phase);
    if (it == bytes.end()) continue;  // obstacles and emit do nothing on basin_dam
    const double perSubstep = seconds / n;
    const double bandwidth = it->second / std::max(perSubstep, 1e-12);
    state.counters["ms_" + phase] = 1e3 * perSubstep;
    state.counters["mb_" + phase] = it->second / 1e6;
    state.counters["gbps_" + phase] = bandwidth / 1e9;
    state.counters["triad_pct_" + phase] = 100.0 * bandwidth / triadBytesPerSecond;
  }
  state.counters["triad_gbps"] = triadBytesPerSecond / 1e9;
  state.counters["particles"] = static_cast<double>(solver.particles().size());
  state.counters["pcg_iterations"] = iterations / n;
}

/// A 0.15 m drop resting in the corner of a cubic box of `cells` cells at h = 1/64 m: the
/// liquid and its surface are the same in every box, only the box grows.
Scene cornerDrop(int cells) {
  Scene s = bench::exampleScene("basin_dam", Method::NbFlip, cells);
  const double size = cells / 64.0;
  s.domain.min = Vec3d::Zero();
  s.domain.max = Vec3d::Constant(size);
  s.fluids.clear();
  FluidSettings drop;
  drop.shape.kind = ShapeKind::Sphere;
  drop.shape.center = Vec3d(0.2, 0.2, 0.2);
  drop.shape.radius = 0.15;
  s.fluids.push_back(drop);
  return s;
}

void cornerDropSubstep(benchmark::State& state) {
  // Substep cost against box size for the same liquid: the non-air cells of the active set stay
  // put while the box's cells grow with its volume; the per-phase times show which phases still
  // sweep the box.
  const int cells = static_cast<int>(state.range(0));
  LiquidSolver solver(cornerDrop(cells), bench::builtinShapes());
  solver.initialize();
  const double dt = 1.0 / 240.0;
  for (int n = 0; n < kWarmupSubsteps; ++n)
    solver.substep(dt);
  solver.timer().reset();
  for (auto _ : state)
    solver.substep(dt);
  const double n = static_cast<double>(state.iterations());
  for (const auto& [phase, seconds] : solver.timer().seconds())
    state.counters["ms_" + phase] = 1e3 * seconds / n;
  state.counters["box_cells"] = static_cast<double>(solver.geometry().cellCount());
  state.counters["nonair_cells"] = static_cast<double>(solver.activeTiles().nonAirCells());
  state.counters["particles"] = static_cast<double>(solver.particles().size());
}

}  // namespace

void registerAll(const std::vector<int>& resolutions) {
  for (int threads : {1, 2})
    benchmark::RegisterBenchmark("BM_Triad", triad)
        ->Arg(threads)
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
  for (int cells : {32, 64, 96})
    benchmark::RegisterBenchmark("BM_CornerDrop", cornerDropSubstep)
        ->Arg(cells)
        ->Iterations(4)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  for (int res : resolutions)
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark("BM_Roofline/nbflip", roofline)
          ->Args({res, threads})
          ->Iterations(res <= 64 ? 6 : 3)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
}

}  // namespace nbflip

int main(int argc, char** argv) {
  return nbflip::bench::benchmarkMain(argc, argv, "bench_roofline", nbflip::registerAll);
}
