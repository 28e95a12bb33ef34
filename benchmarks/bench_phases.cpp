// bench_phases: Google Benchmark of the solver's phases at 64^3 and 128^3 on a realistic state.
// The state is basin_dam (client_examples/scenes) built for a method at a resolution, initialised
// and stepped kWarmupSubsteps substeps (untimed, built once per (method, resolution)); each
// component function then runs on copies of that state through its public API. Resampling is a
// private phase of LiquidSolver, so BM_SolverSubstep times whole substeps and reports every
// phase's seconds per substep from the solver's own PhaseTimer: the per-phase cost in context.
//
// Names: BM_<phase>[/<variant>]/<method>/<cells along the longest side>.
//   bench_phases [--nbflip_resolutions=64,128] [Google Benchmark flags]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>

#include "benchmarks/BenchMain.h"
#include "benchmarks/BenchScenes.h"
#include "solver/LiquidSolver.h"
#include "solver/levelset/Advection.h"
#include "solver/levelset/LevelSet.h"
#include "solver/shapes/MeshSdf.h"
#include "solver/shapes/MeshSdfFile.h"
#include "solver/transfer/GridToParticle.h"
#include "solver/transfer/ParticleToGrid.h"

namespace nbflip {
namespace {

constexpr int kWarmupSubsteps = 3;
constexpr double kMinSeconds = 0.5;

// ---------------------------------------------------------------------------------------------
// The cached state

/// The basin_dam solver for (method, resolution) after kWarmupSubsteps CFL substeps. One slot:
/// registerAll() groups the benchmarks by state, so each state is built once and at most one
/// large state (about 0.3 GB at 128^3) is alive besides the copies the benchmarks make.
const LiquidSolver& warmSolver(Method method, int resolution) {
  static std::unique_ptr<LiquidSolver> solver;
  static std::pair<Method, int> key;
  if (!solver || key != std::make_pair(method, resolution)) {
    solver.reset();
    auto s = std::make_unique<LiquidSolver>(bench::exampleScene("basin_dam", method, resolution),
                                            bench::builtinShapes());
    s->initialize();
    const double frameDt = 1.0 / s->scene().time.fps;
    for (int n = 0; n < kWarmupSubsteps; ++n)
      s->substep(std::min(s->cflTimeStep(), frameDt));
    solver = std::move(s);
    key = {method, resolution};
  }
  return *solver;
}

/// The substep length advanceTo would start with from this state.
double substepLength(const LiquidSolver& s) {
  return std::min(s.cflTimeStep(), 1.0 / s.scene().time.fps);
}

// The next two restate private choices of LiquidSolver (LiquidSolver.cpp) so the components run
// with the arguments the step gives them.
/// Sphere radius of the particle level set: 0.5 sqrt(3) 1.01 h.
double particleRadius(const LiquidSolver& s) {
  return 0.5 * std::sqrt(3.0) * 1.01 * s.geometry().h;
}

std::size_t faceCount(const MacGrid& g) {
  return g[0].size() + g[1].size() + g[2].size();
}

/// Per-iteration counters: particles or samples per call, and items per second from them.
void setItems(benchmark::State& state, const char* what, std::size_t items) {
  state.counters[what] = static_cast<double>(items);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * items));
}

// ---------------------------------------------------------------------------------------------
// Component benchmarks on copies of the state

void sortParticles(benchmark::State& state, Method method) {
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  Particles p;
  for (auto _ : state) {
    // Each sort starts from the order a substep leaves: sorted at its P2G, then G2P (and, for
    // NB-FLIP, resampling appends new particles). The step's own sort also sees one advection
    // more, so particles that crossed cells make it somewhat slower than this.
    state.PauseTiming();
    p = s.particles();
    state.ResumeTiming();
    benchmark::DoNotOptimize(sortParticlesByCell(p, s.geometry()).start.data());
  }
  setItems(state, "particles", p.size());
}

void particleToGrid(benchmark::State& state, Method method) {
  // APIC particles carry their affine matrices, so the apic state times the APIC splat.
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  Particles p = s.particles();
  const ParticleBins bins = sortParticlesByCell(p, s.geometry());
  MacGrid velocity(s.geometry());
  FaceWeights weight(s.geometry());
  FaceMask mask(s.geometry());
  for (auto _ : state) {
    particlesToGrid(p, bins, velocity, weight, mask);
    benchmark::ClobberMemory();
  }
  setItems(state, "particles", p.size());
  state.counters["affine"] = p.hasAffine() ? 1 : 0;
}

void gridToParticle(benchmark::State& state, Method method) {
  // G2P reads positions and overwrites velocities (and affine matrices), so repeating it on the
  // same particles costs the same every time; no copy per iteration is needed.
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  Particles p = s.particles();
  const MacGrid& newVelocity = s.velocity();
  const MacGrid oldVelocity = s.velocity();  // the values do not change the work
  for (auto _ : state) {
    if (method == Method::Apic)
      gridToParticlesApic(newVelocity, p);
    else
      gridToParticlesFlip(newVelocity, oldVelocity, s.scene().solver.flipRatio, p);
    benchmark::ClobberMemory();
  }
  setItems(state, "particles", p.size());
}

/// NB-FLIP's advection region: cfl + 2 cells around the liquid (LiquidSolver::advectGrid).
AdvectionRegion advectionRegion(const LiquidSolver& s) {
  return AdvectionRegion{s.liquidPhi(),
                         static_cast<float>((s.scene().solver.cfl + 2.0) * s.geometry().h)};
}

void advectVelocityBench(benchmark::State& state, Method method, bool band) {
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  const AdvectionRegion region = advectionRegion(s);
  const double dt = substepLength(s);
  MacGrid dst(s.geometry());
  for (auto _ : state) {
    advectVelocity(s.velocity(), s.velocity(), dt, dst, band ? &region : nullptr);
    benchmark::ClobberMemory();
  }
  setItems(state, "faces", faceCount(dst));
}

void advectLevelSetBench(benchmark::State& state, Method method, bool band) {
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  const AdvectionRegion region = advectionRegion(s);
  const double dt = substepLength(s);
  CellField dst = makeCellField(s.geometry());
  for (auto _ : state) {
    advectScalar(s.liquidPhi(), s.velocity(), dt, dst, band ? &region : nullptr);
    benchmark::ClobberMemory();
  }
  setItems(state, "cells", dst.size());
}

void particleLevelSetBench(benchmark::State& state, Method method) {
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  const float farValue = static_cast<float>(s.levelSetReach().outside * s.geometry().h);
  CellField phi = makeCellField(s.geometry());
  for (auto _ : state) {
    particleLevelSet(s.particles(), particleRadius(s), farValue, phi);
    benchmark::ClobberMemory();
  }
  setItems(state, "particles", s.particles().size());
}

void redistanceBench(benchmark::State& state, Method method) {
  // The input is the level set combination before its redistancing: the union of particle
  // spheres, and for NB-FLIP its minimum with the grid level set shifted by one cell (paper
  // section 4; the current phi stands in for the advected phi^0).
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  const float h = static_cast<float>(s.geometry().h);
  CellField combined = makeCellField(s.geometry());
  particleLevelSet(s.particles(), particleRadius(s),
                   static_cast<float>(s.levelSetReach().outside * h), combined);
  if (method == Method::NbFlip)
    for (std::size_t c = 0; c < combined.size(); ++c)
      combined[c] = std::min(combined[c], s.liquidPhi()[c] + h);
  CellField phi;
  RedistanceResult r;
  LevelSetWorkspace workspace;  // as the solver reuses its own
  for (auto _ : state) {
    state.PauseTiming();
    phi = combined;
    state.ResumeTiming();
    r = redistance(phi, s.levelSetReach(), workspace);
  }
  setItems(state, "cells", phi.size());
  state.counters["band_cells"] = static_cast<double>(r.interfaceCells + r.solvedCells);
  state.counters["sweeps"] = r.sweeps;
}

void extrapolateBench(benchmark::State& state, Method method) {
  // From the liquid's faces (interpolated phi < 0) outward over the redistancing band, as
  // LiquidSolver::extrapolateVelocity does after the projection.
  const LiquidSolver& s = warmSolver(method, static_cast<int>(state.range(0)));
  FaceMask liquidFaces(s.geometry());
  std::size_t known = 0;
  for (int a = 0; a < 3; ++a) {
    auto& m = liquidFaces[a];
    for (int k = 0; k < m.dims().z(); ++k)
      for (int j = 0; j < m.dims().y(); ++j)
        for (int i = 0; i < m.dims().x(); ++i) {
          m(i, j, k) = s.liquidPhi().interpolate(m.position(i, j, k)) < 0.0 ? 1 : 0;
          known += m(i, j, k);
        }
  }
  MacGrid velocity;
  FaceMask valid;
  for (auto _ : state) {
    state.PauseTiming();
    velocity = s.velocity();
    valid = liquidFaces;
    state.ResumeTiming();
    extrapolate(velocity, valid, s.velocityReachCells());
  }
  setItems(state, "faces", faceCount(velocity));
  state.counters["known_faces"] = static_cast<double>(known);
}

// ---------------------------------------------------------------------------------------------
// Whole substeps, every phase from the PhaseTimer

void solverSubstep(benchmark::State& state, Method method) {
  LiquidSolver solver = warmSolver(method, static_cast<int>(state.range(0)));
  solver.timer().reset();
  PressureResult pressure;
  for (auto _ : state)
    pressure = solver.substep(substepLength(solver)).pressure;
  const double n = static_cast<double>(state.iterations());
  for (const auto& [phase, seconds] : solver.timer().seconds())
    state.counters["phase_" + phase] = seconds / n;  // seconds per substep
  state.counters["particles"] = static_cast<double>(solver.particles().size());
  state.counters["pcg_iterations"] = pressure.iterations;
  state.counters["liquid_cells"] = static_cast<double>(pressure.unknowns);
}

// ---------------------------------------------------------------------------------------------
// Mesh SDF of the bunny

struct Bunny {
  TriangleMesh mesh;
  MeshReport report;
  Aabb bounds;
  std::vector<Vec3d> queries;  ///< fixed random points in the bounds grown by 10%
};

const Bunny& bunny() {
  static const Bunny b = [] {
    Bunny out;
    out.mesh = loadTriangleMesh(builtinMeshPath("builtin:bunny"),
                                std::numeric_limits<std::size_t>::max(), &out.report);
    out.bounds = out.mesh.bounds();
    const Vec3d margin = 0.1 * (out.bounds.max - out.bounds.min);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const Vec3d lo = out.bounds.min - margin, size = out.bounds.max - out.bounds.min + 2 * margin;
    for (int n = 0; n < 4096; ++n)
      out.queries.push_back(lo + size.cwiseProduct(Vec3d(u(rng), u(rng), u(rng))));
    return out;
  }();
  return b;
}

/// `nbflip sdf`'s settings (writeMeshSdfVdb) for a grid of `cells` voxels across the bunny's
/// longest side: the OpenVdb method, a band of kSdfFileBandCells voxels.
MeshSdf::Options bunnyFileOptions(int cells) {
  const Aabb& box = bunny().bounds;
  MeshSdf::Options o;
  o.method = MeshSdf::Method::OpenVdb;
  o.voxelSize = (box.max - box.min).maxCoeff() / cells;
  o.bandWidth = (kSdfFileBandCells - 2.0) * o.voxelSize;
  return o;
}

void setSdfCounters(benchmark::State& state, const MeshSdf::BuildInfo& info) {
  state.counters["active_voxels"] = static_cast<double>(info.activeVoxels);
  state.counters["winding_evaluations"] = static_cast<double>(info.windingEvaluations);
  state.counters["openvdb_share"] = info.openvdbSeconds / std::max(info.gridSeconds, 1e-12);
}

void meshSdfFile(benchmark::State& state) {
  const Bunny& b = bunny();
  const MeshSdf::Options options = bunnyFileOptions(static_cast<int>(state.range(0)));
  MeshSdf::BuildInfo info;
  for (auto _ : state) {
    const MeshSdf sdf(b.mesh, b.report, options);
    info = sdf.info();
  }
  setSdfCounters(state, info);
  state.counters["triangles"] = static_cast<double>(b.mesh.triangles.size());
}

void meshSdfInScene(benchmark::State& state) {
  // The obstacle of dam_break_bunny as LiquidSolver's constructor builds it at this resolution
  // (file loading included): voxels of h/2 and a band of R + cfl + 4 cells.
  const Scene scene =
      bench::exampleScene("dam_break_bunny", Method::NbFlip, static_cast<int>(state.range(0)));
  ShapeBuildOptions opt = bench::builtinShapes();
  opt.cellSize = scene.domain.cellSize();
  opt.bandWidth =
      (scene.solver.narrowBand.width + scene.solver.cfl + 4.0) * scene.domain.cellSize();
  MeshSdf::BuildInfo info;
  for (auto _ : state) {
    const auto shape = makeShape(scene.obstacles.at(0).shape, opt);
    info = dynamic_cast<const MeshSdf&>(*shape).info();
  }
  setSdfCounters(state, info);
}

void bvhBuild(benchmark::State& state) {
  const Bunny& b = bunny();
  for (auto _ : state) {
    const TriangleBvh bvh(b.mesh);
    benchmark::DoNotOptimize(bvh.triangleCount());
  }
  state.counters["triangles"] = static_cast<double>(b.mesh.triangles.size());
}

/// Per-point queries (single-threaded: the solver calls them from inside its parallel loops).
template <class Query>
void pointQueries(benchmark::State& state, const Query& query) {
  const Bunny& b = bunny();
  for (auto _ : state)
    for (const Vec3d& x : b.queries)
      benchmark::DoNotOptimize(query(x));
  setItems(state, "points", b.queries.size());
}

void bvhClosest(benchmark::State& state) {
  const TriangleBvh bvh(bunny().mesh);
  pointQueries(state, [&](const Vec3d& x) { return bvh.closest(x).distanceSquared; });
}

void bvhWinding(benchmark::State& state) {
  const TriangleBvh bvh(bunny().mesh);
  pointQueries(state, [&](const Vec3d& x) { return bvh.windingNumber(x); });
}

void meshSdfQuery(benchmark::State& state, MeshSdf::Method method, int cells) {
  MeshSdf::Options options = bunnyFileOptions(cells);
  options.method = method;
  const MeshSdf sdf(bunny().mesh, bunny().report, options);
  pointQueries(state, [&](const Vec3d& x) { return sdf.signedDistance(x); });
}

// ---------------------------------------------------------------------------------------------
// Registration

using Body = std::function<void(benchmark::State&)>;

benchmark::internal::Benchmark* add(const std::string& name, int resolution, Body body) {
  return benchmark::RegisterBenchmark(name.c_str(), std::move(body))
      ->Arg(resolution)
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
}

/// Substeps per BM_SolverSubstep run: a 128^3 FLIP substep takes seconds.
int substepIterations(int resolution) {
  return resolution <= 64 ? 6 : 3;
}

}  // namespace

void registerAll(const std::vector<int>& resolutions) {
  const Method methods[] = {Method::Flip, Method::Apic, Method::NbFlip};
  for (int res : resolutions) {
    // Grouped by state so warmSolver builds each (method, resolution) once.
    for (Method m : methods) {
      const std::string tag = std::string("/") + toString(m);
      const auto withMethod = [m](void (*f)(benchmark::State&, Method)) {
        return [m, f](benchmark::State& st) { f(st, m); };
      };
      add("BM_SolverSubstep" + tag, res, withMethod(solverSubstep))
          ->Iterations(substepIterations(res));
      add("BM_P2G" + tag, res, withMethod(particleToGrid))->MinTime(kMinSeconds);
      add("BM_G2P" + tag, res, withMethod(gridToParticle))->MinTime(kMinSeconds);
      if (m == Method::Apic) continue;  // the rest does not depend on the velocity transfer
      add("BM_SortParticles" + tag, res, withMethod(sortParticles))->MinTime(kMinSeconds);
      add("BM_ParticleLevelSet" + tag, res, withMethod(particleLevelSetBench))
          ->MinTime(kMinSeconds);
      add("BM_Redistance" + tag, res, withMethod(redistanceBench))->MinTime(kMinSeconds);
      add("BM_Extrapolate" + tag, res, withMethod(extrapolateBench))->MinTime(kMinSeconds);
      if (m != Method::NbFlip) continue;  // grid advection is NB-FLIP's
      for (const bool band : {false, true}) {
        const std::string variant = band ? "/band" : "/full";
        add("BM_AdvectVelocity" + variant + tag, res, [m, band](benchmark::State& st) {
          advectVelocityBench(st, m, band);
        })->MinTime(kMinSeconds);
        add("BM_AdvectLevelSet" + variant + tag, res, [m, band](benchmark::State& st) {
          advectLevelSetBench(st, m, band);
        })->MinTime(kMinSeconds);
      }
    }
    add("BM_MeshSdfBuild/file", res, meshSdfFile)->MinTime(kMinSeconds);
    add("BM_MeshSdfBuild/dam_break_bunny", res, meshSdfInScene)->MinTime(kMinSeconds);
    add("BM_MeshSdfQuery/openvdb", res, [res](benchmark::State& st) {
      meshSdfQuery(st, MeshSdf::Method::OpenVdb, res);
    })->MinTime(kMinSeconds);
  }
  // Independent of any grid resolution.
  benchmark::RegisterBenchmark("BM_BvhBuild", bvhBuild)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_BvhClosest", bvhClosest)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_BvhWinding", bvhWinding)->Unit(benchmark::kMillisecond);
  // The Exact method keeps no grid, so the cell count it is given does not matter.
  benchmark::RegisterBenchmark("BM_MeshSdfQuery/exact", [](benchmark::State& st) {
    meshSdfQuery(st, MeshSdf::Method::Exact, 64);
  })->Unit(benchmark::kMillisecond);
}

}  // namespace nbflip

int main(int argc, char** argv) {
  return nbflip::bench::benchmarkMain(argc, argv, "bench_phases", nbflip::registerAll);
}
