// Whole-solver physics on small grids: numbers checkable by hand or against theory.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <tbb/global_control.h>

#include "solver/LiquidSolver.h"
#include "solver/particles/ParticleBins.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip {
namespace {

using testing::box;
using testing::sphere;

double maxParticleSpeed(const Particles& p) {
  double m = 0.0;
  for (const auto& v : p.velocity)
    m = std::max(m, static_cast<double>(v.norm()));
  return m;
}

/// The free surface of column (i, k): the zero crossing of phi above its highest liquid cell
/// counted up from the bottom, linear between the two cells; that cell in `top`.
double surfaceHeight(const CellField& phi, int i, int k, int& top) {
  const GridGeometry& g = phi.geometry();
  top = 0;
  while (top + 1 < g.cells.y() && phi(i, top + 1, k) < 0)
    ++top;
  const double a = phi(i, top, k), b = phi(i, top + 1, k);
  return g.cellCenter(i, top, k).y() + g.h * a / (a - b);
}

class StillWater : public ::testing::TestWithParam<Method> {};

TEST_P(StillWater, StaysStillWithHydrostaticPressure) {
  // A 0.25 m deep pool at rest in a closed tank: gravity and the pressure gradient cancel, so
  // nothing should move and p(depth d) = rho g d.
  Scene s = testing::tank(Vec3d(0.5, 0.5, 0.25), 16, GetParam());
  const double depth = 0.25;
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(0.5, depth, 0.25)), Vec3d::Zero()});
  LiquidSolver solver(s, {});
  solver.initialize();
  const double v0 = solver.liquidVolume();
  solver.advanceTo(1.0);

  // Free fall would reach 9.81 m/s after 1 s; what remains are the spurious currents of a
  // particle-sampled surface, below 0.5% of that.
  EXPECT_LT(maxParticleSpeed(solver.particles()), 0.05);
  EXPECT_LT(solver.velocity().maxAbsComponent(), 0.05);
  EXPECT_NEAR(solver.liquidVolume(), v0, 0.01 * v0);

  // Depth is measured from the simulated free surface: the zero crossing of phi in the column
  // which must stay where the liquid was seeded.
  const GridGeometry& g = solver.geometry();
  const CellField& phi = solver.liquidPhi();
  const int i = g.cells.x() / 2, k = g.cells.z() / 2;
  int top = 0;
  const double surface = surfaceHeight(phi, i, k, top);
  EXPECT_NEAR(surface, depth, 0.1 * g.h);
  const double rhoG = s.solver.density * 9.81;
  for (int j = 0; j < top - 1; ++j) {
    const double expected = rhoG * (surface - g.cellCenter(i, j, k).y());
    EXPECT_NEAR(solver.pressure()(i, j, k), expected, 0.02 * expected) << "cell j=" << j;
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, StillWater,
                         ::testing::Values(Method::NbFlip, Method::Flip, Method::Apic));

TEST(Solver, SubstepsLandExactlyOnFrameTimes) {
  Scene s = testing::damBreak(16, Method::NbFlip);
  LiquidSolver solver(s, {});
  solver.initialize();
  for (int frame = 1; frame <= 6; ++frame) {
    const double t = frame / s.time.fps;
    const FrameAdvance adv = solver.advanceTo(t);
    EXPECT_EQ(solver.time(), t);
    EXPECT_GE(adv.substeps, 1);
    EXPECT_LE(adv.substeps, s.solver.maxSubsteps);
  }
}

TEST(Solver, DamBreakVolumeDriftIsBoundedAndStateStaysFinite) {
  // 1 s of the dam break at 32 cells across (h = 1/32). Until the surge runs up the right wall
  // (t ~ 0.8 s) the level set keeps the volume to 2% (measured: within 1%). The run-up throws
  // spray: droplets smaller than a cell, each of which the cell-centred volume measure
  // clamp(1/2 - phi/h, 0, 1) h^3 counts at up to a whole cell, so the bound at 1 s is 5%
  // (measured 3.5% NB-FLIP, 3.6% FLIP at this resolution; it shrinks as h does).
  for (Method m : {Method::NbFlip, Method::Flip}) {
    Scene s = testing::damBreak(32, m);
    LiquidSolver solver(s, {});
    solver.initialize();
    const double v0 = solver.liquidVolume();
    EXPECT_NEAR(v0, 0.25 * 0.5 * 0.25, 0.02 * 0.25 * 0.5 * 0.25);
    for (int frame = 1; frame <= 24; ++frame)
      solver.advanceTo(frame / 30.0);
    EXPECT_NEAR(solver.liquidVolume(), v0, 0.02 * v0) << toString(m);
    for (int frame = 25; frame <= 30; ++frame)
      solver.advanceTo(frame / 30.0);
    EXPECT_NEAR(solver.liquidVolume(), v0, 0.05 * v0) << toString(m);
    for (std::size_t p = 0; p < solver.particles().size(); ++p) {
      ASSERT_TRUE(solver.particles().position[p].allFinite());
      ASSERT_TRUE(solver.particles().velocity[p].allFinite());
    }
    // The front has crossed the tank: the column collapsed (Martin & Moyce: x/a > 3 by t = 1 s).
    float front = 0.0f;
    for (const auto& x : solver.particles().position)
      front = std::max(front, x.x());
    EXPECT_GT(front, 0.9f) << toString(m);
  }
}

TEST(Solver, NarrowBandKeepsFarFewerParticlesAllWithinTheBand) {
  Scene nb = testing::basinDam(24, Method::NbFlip);
  Scene flip = testing::basinDam(24, Method::Flip);
  LiquidSolver a(nb, {}), b(flip, {});
  a.initialize();
  b.initialize();
  for (int frame = 1; frame <= 6; ++frame) {
    a.advanceTo(frame / 30.0);
    b.advanceTo(frame / 30.0);
  }
  const double ratio = static_cast<double>(a.particles().size()) / b.particles().size();
  EXPECT_LT(ratio, 0.6) << a.particles().size() << " vs " << b.particles().size();
  const double band = a.bandWidth() + 0.5 * a.geometry().h;  // interpolation slack of half a cell
  for (const auto& x : a.particles().position)
    ASSERT_GE(a.liquidPhi().interpolate(x.cast<double>()), -band);
}

TEST(Solver, NarrowBandResamplingHoldsBandCellsAtAQuarterAboveTheSeedingDensity) {
  // Resampling cuts each cell of the resampling band to ppc + ppc/4 = 10 particles (8 per cell
  // seeded). A dam falling into a basin streams particles through the band; with the reference's
  // cut at 2 ppc = 16, cells here hold 11 and more within a few frames.
  Scene s = testing::basinDam(24, Method::NbFlip);
  LiquidSolver solver(s, {});
  solver.initialize();
  ASSERT_EQ(solver.resampleMaxPerCell(), 10);
  const GridGeometry& g = solver.geometry();
  const double h = g.h;
  std::size_t bandCells = 0, deepBandCells = 0;
  for (int frame = 1; frame <= 6; ++frame) {
    solver.advanceTo(frame / 30.0);
    std::vector<int> count(g.cellCount(), 0);
    for (const auto& x : solver.particles().position) {
      const Vec3i c = cellOf(g, x);
      ++count[solver.liquidPhi().index(c.x(), c.y(), c.z())];
    }
    // Cells between -r = -2h and -h lie in the resampling band -R' <= phi <= -h (R' >= r).
    for (std::size_t c = 0; c < count.size(); ++c) {
      const double phi = solver.liquidPhi()[c];
      if (phi > -h || phi < -2.0 * h) continue;
      ++bandCells;
      ASSERT_LE(count[c], 10) << "frame " << frame << " cell " << c << " phi/h " << phi / h;
      // Topped up to ppc: every candidate seeded in a cell this deep lies below -h/2 (phi is a
      // distance, a cell's points lie within 0.87 h of its centre), so none is rejected.
      if (phi <= -1.6 * h) {
        ++deepBandCells;
        ASSERT_GE(count[c], 8) << "frame " << frame << " cell " << c << " phi/h " << phi / h;
      }
    }
  }
  EXPECT_GT(bandCells, 1000u);
  EXPECT_GT(deepBandCells, 300u);
}

TEST(Solver, TheGridStartsWithEachFluidsVelocity) {
  // NB-FLIP's deep interior has no particles: its grid velocity is what initialize() put there.
  // A fluid at rest next to a moving one: y, +0 in both, is filled without a distance per face;
  // x and z take each face's fluid's velocity.
  Scene s = testing::tank(Vec3d(1, 0.5, 0.5), 20, Method::NbFlip);
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(0.45, 0.3, 0.5)), Vec3d::Zero()});
  s.fluids.push_back({box(Vec3d(0.55, 0, 0), Vec3d(1, 0.3, 0.5)), Vec3d(1, 0, -0.5)});
  LiquidSolver solver(s, {});
  solver.initialize();
  const MacGrid& u = solver.velocity();
  EXPECT_EQ(u.velocity(Vec3d(0.2, 0.15, 0.25)), Vec3d::Zero());
  const Vec3d moving = u.velocity(Vec3d(0.8, 0.15, 0.25));
  EXPECT_FLOAT_EQ(moving.x(), 1.0);
  EXPECT_FLOAT_EQ(moving.y(), 0.0);
  EXPECT_FLOAT_EQ(moving.z(), -0.5);
}

TEST(Solver, ResampledParticlesTakeTheGridVelocity) {
  // Ferstl et al. 2016, 4.2: a particle the resampling adds takes the final grid velocity where
  // it is, and no grid-to-particle update of the substep that made it (the resampling's
  // deletions come before G2P, its additions after). With G2P applied to them as well, FLIP
  // would add u_new - u_old: g dt (about 0.03 m/s here) and more where the liquid turns.
  Scene s = testing::basinDam(24, Method::NbFlip);
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(2.0 / 30.0);
  int checked = 0;
  for (int substeps = 0; checked < 100 && substeps < 40; ++substeps) {
    // Those of this substep only: the next one's G2P updates them as any other.
    const std::uint64_t firstNew = solver.particles().nextId;
    ASSERT_EQ(solver.advanceTo(solver.time() + 1e-3).substeps, 1);
    const Particles& p = solver.particles();
    double worst = 0.0;
    for (std::size_t n = 0; n < p.size(); ++n) {
      if (p.id[n] < firstNew) continue;
      ++checked;
      // Its velocity was sampled at the unrounded seed point: the float position is within
      // 1e-7 m of it, where the velocity differs by far less than 1e-5 m/s.
      const Vec3d grid = solver.velocity().velocity(p.position[n].cast<double>());
      worst = std::max(worst, (p.velocity[n].cast<double>() - grid).norm());
    }
    ASSERT_LT(worst, 1e-5) << "substep " << substeps;
  }
  EXPECT_GE(checked, 100);
}

TEST(Solver, ATraceFromTheTransfersSampledVelocitiesIsATraceFromFreshSamples) {
  // The trace's first stage comes from G2P's u_new at each particle (Particles::sampledVelocity),
  // carried through the resampling. restore() drops it, so that the trace samples afresh: a run
  // restored from its own snapshot at every frame must be the uninterrupted one to the bit.
  // NB-FLIP (resampling) and FLIP, with a moving obstacle (the solid push) and an emitter.
  for (Method m : {Method::NbFlip, Method::Flip}) {
    auto run = [&](bool restoreEachFrame) {
      Scene s = testing::damBreak(24, m);
      s.obstacles.push_back(testing::movingObstacle(sphere(Vec3d::Zero(), 0.08),
                                                    Vec3d(0.55, 0.1, 0.125), Vec3d(-0.3, 0, 0)));
      s.emitters.push_back(
          testing::boxEmitter(Vec3d(0.8, 0.5, 0.05), Vec3d(0.9, 0.6, 0.2), Vec3d(-0.5, -1, 0)));
      LiquidSolver solver(s, {});
      solver.initialize();
      for (int frame = 1; frame <= 6; ++frame) {
        solver.advanceTo(frame / 30.0);
        if (restoreEachFrame) solver.restore(solver.snapshot());
      }
      return solver.snapshot();
    };
    const SolverSnapshot straight = run(false), restored = run(true);
    EXPECT_EQ(straight.particles.position, restored.particles.position) << toString(m);
    EXPECT_EQ(straight.particles.velocity, restored.particles.velocity) << toString(m);
    for (int a = 0; a < 3; ++a)
      EXPECT_EQ(straight.velocity[a].array().values(), restored.velocity[a].array().values())
          << toString(m);
  }
}

TEST(Solver, TheLevelSetIsADistanceThroughTheParticleBand) {
  // Resampling tells particles deeper than R = 3h from the rest by phi, so phi must be the
  // distance to the surface down to R and below -R deeper (the redistancing reaches R + 1 cells
  // into the liquid, less the erosion of 0.55 h): checked on a still pool, 16 cells deep, in the
  // middle column. The particles must fill the band (the combination band r = 2h at least) and
  // nothing deeper.
  Scene s = testing::tank(Vec3d(0.5, 0.5, 0.25), 32, Method::NbFlip);
  const double depth = 0.25;
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(0.5, depth, 0.25)), Vec3d::Zero()});
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(0.2);
  const GridGeometry& g = solver.geometry();
  const double h = g.h, R = solver.bandWidth();
  const CellField& phi = solver.liquidPhi();
  const int i = g.cells.x() / 2, k = g.cells.z() / 2;
  int top = 0;
  const double surface = surfaceHeight(phi, i, k, top);
  ASSERT_NEAR(surface, depth, 0.1 * h);
  for (int j = 0; j <= top; ++j) {
    const double d = surface - g.cellCenter(i, j, k).y();
    if (d <= R)
      EXPECT_NEAR(phi(i, j, k), -d, 0.1 * h) << "cell j=" << j << ", depth/h " << d / h;
    else
      EXPECT_LT(phi(i, j, k), -R) << "cell j=" << j << ", depth/h " << d / h;
  }
  double deepest = 0.0;
  for (const auto& x : solver.particles().position)
    deepest = std::max(deepest, surface - x.y());
  EXPECT_GT(deepest, solver.combinationWidth());
  EXPECT_LT(deepest, R + 0.5 * h);
}

TEST(Solver, NoParticleEndsAStepInsideASolid) {
  Scene s = testing::damBreak(24, Method::NbFlip);
  ObstacleSettings o;
  o.shape = sphere(Vec3d(0.55, 0.1, 0.125), 0.12);
  s.obstacles.push_back(o);
  LiquidSolver solver(s, {});
  solver.initialize();
  EXPECT_EQ(solver.particlesInsideSolids(), 0u);
  for (int step = 0; step < 20; ++step) {
    solver.substep(1.0 / 60.0);
    ASSERT_EQ(solver.particlesInsideSolids(), 0u) << "step " << step;
  }
}

TEST(Solver, AMovingBoxPushesTheLiquid) {
  // A paddle moving at 0.5 m/s through a pool (zero gravity, so only the paddle drives the flow):
  // the liquid next to its front face moves with it.
  Scene s = testing::tank(Vec3d(1, 0.5, 0.25), 24, Method::Flip);
  s.gravity = Vec3d::Zero();
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(1, 0.5, 0.25)), Vec3d::Zero()});
  s.obstacles.push_back(
      testing::movingObstacle(box(Vec3d(-0.05, -0.3, -0.3), Vec3d(0.05, 0.3, 0.3)),
                              Vec3d(0.3, 0.25, 0.125), Vec3d(0.5, 0, 0)));
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(0.1);
  // Front face at x = 0.35 + 0.05 = 0.40 at t = 0.1; sample half a cell ahead of it.
  const double h = solver.geometry().h;
  const Vec3d probe(0.40 + 0.5 * h, 0.25, 0.125);
  EXPECT_NEAR(solver.velocity().velocity(probe).x(), 0.5, 0.1);
  EXPECT_EQ(solver.particlesInsideSolids(), 0u);
}

TEST(Solver, EmitterAddsLiquidAtItsFlowRate) {
  // A 0.1 m x 0.1 m square jet at 1 m/s adds 0.01 m^3/s once its column has formed.
  Scene s = testing::tank(Vec3d(0.5, 0.5, 0.5), 20, Method::NbFlip);
  s.gravity = Vec3d::Zero();
  s.emitters.push_back(
      testing::boxEmitter(Vec3d(0.2, 0.35, 0.2), Vec3d(0.3, 0.45, 0.3), Vec3d(0, -1, 0)));
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(0.1);
  const double v1 = solver.liquidVolume();
  solver.advanceTo(0.2);
  const double rate = (solver.liquidVolume() - v1) / 0.1;
  EXPECT_NEAR(rate, 0.01, 0.003);
}

TEST(Solver, TheActiveSetGivesTheDenseSolversSimulation) {
  // The phases that skip air tiles (the CFL measure, grid advection, the combination,
  // resampling, the pressure assembly) do exactly what the dense loops did there, so whole runs
  // agree bit for bit: NB-FLIP and FLIP, on 1 and 2 threads, with an obstacle so that the liquid's
  // neighbourhood is not a box, and an emitter, whose velocity the grid takes after u^0 is
  // advected.
  for (Method m : {Method::NbFlip, Method::Flip})
    for (int threads : {1, 2}) {
      auto run = [&](bool active) {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
        Scene s = testing::damBreak(24, m);
        ObstacleSettings o;
        o.shape = sphere(Vec3d(0.55, 0.1, 0.125), 0.1);
        s.obstacles.push_back(o);
        s.emitters.push_back(
            testing::boxEmitter(Vec3d(0.8, 0.5, 0.05), Vec3d(0.9, 0.6, 0.2), Vec3d(-0.5, -1, 0)));
        LiquidSolver solver(s, {});
        solver.setActiveSet(active);
        solver.initialize();
        int substeps = 0;
        for (int frame = 1; frame <= 6; ++frame)
          substeps += solver.advanceTo(frame / 30.0).substeps;
        return std::make_pair(solver.snapshot(), substeps);
      };
      const auto [dense, denseSteps] = run(false);
      const auto [active, activeSteps] = run(true);
      const std::string what = std::string(toString(m)) + ", " + std::to_string(threads);
      EXPECT_EQ(denseSteps, activeSteps) << what;
      EXPECT_EQ(dense.particles.position, active.particles.position) << what;
      EXPECT_EQ(dense.particles.velocity, active.particles.velocity) << what;
      EXPECT_EQ(dense.liquidPhi.array().values(), active.liquidPhi.array().values()) << what;
      for (int a = 0; a < 3; ++a)
        EXPECT_EQ(dense.velocity[a].array().values(), active.velocity[a].array().values()) << what;
    }
}

TEST(Solver, AirTilesOfALargeBoxAreSkippedToTheDenseSolversBits) {
  // A drop thrown in one corner of a 1 m box at 40^3 (5^3 tiles) with a moving obstacle far from
  // it: most tiles are air, the obstacle's closed faces lie in air tiles, and tile rows with no
  // liquid in them are skipped by the velocity's extrapolation. Still the same bits as the dense
  // loops, NB-FLIP on 1 and 2 threads and FLIP on 1.
  for (const auto& [m, threads] : std::vector<std::pair<Method, int>>{
           {Method::NbFlip, 1}, {Method::NbFlip, 2}, {Method::Flip, 1}}) {
    auto run = [&, m = m, threads = threads](bool active) {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
      Scene s = testing::tank(Vec3d(1, 1, 1), 40, m);
      s.fluids.push_back({sphere(Vec3d(0.15, 0.25, 0.15), 0.1), Vec3d(0.5, 0, 0.3)});
      ObstacleSettings o;
      o.shape = sphere(Vec3d(0.75, 0.6, 0.7), 0.12);
      // Moving and turning: its closed faces carry a solid velocity the projection must give them.
      o.motion.type = MotionSettings::Type::Linear;
      o.motion.velocity = Vec3d(0, 0.3, 0);
      o.motion.angularVelocityDeg = Vec3d(0, 0, 90);
      s.obstacles.push_back(o);
      LiquidSolver solver(s, {});
      solver.setActiveSet(active);
      solver.initialize();
      int substeps = 0;
      std::size_t fewestAir = solver.activeTiles().tileCount();
      for (int frame = 1; frame <= 6; ++frame) {
        substeps += solver.advanceTo(frame / 30.0).substeps;
        fewestAir = std::min(fewestAir, solver.activeTiles().count(ActiveTiles::Kind::Air));
      }
      return std::make_tuple(solver.snapshot(), substeps, fewestAir);
    };
    const auto [dense, denseSteps, denseAir] = run(false);
    const auto [active, activeSteps, activeAir] = run(true);
    const std::string what = std::string(toString(m)) + ", " + std::to_string(threads);
    EXPECT_GE(activeAir, 60u) << what << ": most of the 125 tiles are air";
    EXPECT_EQ(denseSteps, activeSteps) << what;
    EXPECT_EQ(dense.particles.position, active.particles.position) << what;
    EXPECT_EQ(dense.particles.velocity, active.particles.velocity) << what;
    EXPECT_EQ(dense.liquidPhi.array().values(), active.liquidPhi.array().values()) << what;
    EXPECT_EQ(dense.pressure.array().values(), active.pressure.array().values()) << what;
    for (int a = 0; a < 3; ++a)
      EXPECT_EQ(dense.velocity[a].array().values(), active.velocity[a].array().values()) << what;
  }
}

TEST(Solver, OneAndTwoThreadsGiveTheSameSimulation) {
  auto run = [](int threads) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    Scene s = testing::damBreak(20, Method::NbFlip);
    LiquidSolver solver(s, {});
    solver.initialize();
    for (int frame = 1; frame <= 5; ++frame)
      solver.advanceTo(frame / 30.0);
    return solver.snapshot();
  };
  const SolverSnapshot a = run(1), b = run(2);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  double maxDiff = 0.0;
  for (std::size_t c = 0; c < a.liquidPhi.size(); ++c)
    maxDiff = std::max(maxDiff, static_cast<double>(std::fabs(a.liquidPhi[c] - b.liquidPhi[c])));
  EXPECT_LT(maxDiff, 1e-4);
}

}  // namespace
}  // namespace nbflip
