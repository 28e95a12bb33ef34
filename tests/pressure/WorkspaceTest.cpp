// Reusing memory between solves (PressureWorkspace, assembling into a used PoissonSystem) must
// not change a single bit of the results, and neither may the thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <random>
#include <vector>

#include <tbb/global_control.h>

#include "PressureFixture.h"
#include "solver/grid/ActiveTiles.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip::test {
namespace {

/// Sphere obstacle in a tank with open x- and z+ sides and a free surface: every face kind
/// (wall, open side, fractional solid, ghost fluid) appears.
PressureScene mixedScene(const Vec3i& cells, unsigned seed) {
  PressureScene s(cells, 1.0 / cells.maxCoeff(), true);
  s.boundary[0] = Boundary::Open;
  s.boundary[5] = Boundary::Open;
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.45, 0.3, 0.4), 0.17); });
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.55 - 0.1 * std::sin(6.0 * x.x()); });
  s.randomVelocity(seed);
  return s;
}

/// Left and right chambers sealed and brim-full, the middle one with a free surface: two
/// floating components and one anchored, split by solid slabs around x = 0.3 and x = 0.7.
PressureScene threeChambers() {
  PressureScene s(Vec3i(20, 8, 5), 0.05, false);
  s.setSolid([](const Vec3d& x) {
    return std::min(std::fabs(x.x() - 0.3), std::fabs(x.x() - 0.7)) - 0.06;
  });
  s.setLiquid([](const Vec3d& x) { return x.x() > 0.3 && x.x() < 0.7 ? x.y() - 0.25 : -1.0; });
  s.randomVelocity(4);
  return s;
}

struct Outcome {
  PressureResult result;
  MacGrid velocity;
  CellField pressure;
  FaceMask valid;
};

void expectSame(const Outcome& a, const Outcome& b, const char* what) {
  EXPECT_EQ(a.result.iterations, b.result.iterations) << what;
  EXPECT_EQ(a.result.residual, b.result.residual) << what;
  EXPECT_EQ(a.result.unknowns, b.result.unknowns) << what;
  EXPECT_EQ(a.pressure.array().values(), b.pressure.array().values()) << what;
  for (int axis = 0; axis < 3; ++axis) {
    EXPECT_EQ(a.velocity[axis].array().values(), b.velocity[axis].array().values()) << what;
    EXPECT_EQ(a.valid[axis].array().values(), b.valid[axis].array().values()) << what;
  }
}

Outcome projectFresh(const PressureScene& s) {
  PressureWorkspace ws;
  Outcome o;
  o.velocity = s.velocity;
  o.result = projectPressure(o.velocity, s.input(), o.pressure, o.valid, ws);
  return o;
}

/// Projects into `o`, whose pressure and valid fields may hold anything from an earlier solve.
void projectInto(const PressureScene& s, PressureWorkspace& ws, Outcome& o) {
  o.velocity = s.velocity;
  o.result = projectPressure(o.velocity, s.input(), o.pressure, o.valid, ws);
}

TEST(PressureWorkspace, ReuseGivesBitIdenticalResults) {
  for (const Preconditioner pc :
       {Preconditioner::Multigrid, Preconditioner::Mic0, Preconditioner::None}) {
    PressureScene big = mixedScene(Vec3i(24, 20, 16), 1);
    PressureScene small = damBreakScene(12, true);
    PressureScene floating = threeChambers();
    for (PressureScene* s : {&big, &small, &floating})
      s->settings.preconditioner = pc;
    const Outcome wantBig = projectFresh(big);
    const Outcome wantSmall = projectFresh(small);
    const Outcome wantFloating = projectFresh(floating);
    ASSERT_TRUE(wantBig.result.converged) << preconditionerName(pc);
    ASSERT_TRUE(wantFloating.result.converged) << preconditionerName(pc);

    // Large, then smaller and differently shaped, then floating, then large again in one
    // workspace and one set of outputs (reallocated on each grid change).
    PressureWorkspace ws;
    Outcome got;
    projectInto(big, ws, got);
    expectSame(got, wantBig, preconditionerName(pc));
    projectInto(small, ws, got);
    expectSame(got, wantSmall, preconditionerName(pc));
    projectInto(floating, ws, got);
    expectSame(got, wantFloating, preconditionerName(pc));
    projectInto(big, ws, got);
    expectSame(got, wantBig, preconditionerName(pc));
    // Same grid again, outputs refilled in place: stale values must all be overwritten.
    got.pressure.fill(123.0f);
    got.valid.fill(7);
    projectInto(big, ws, got);
    expectSame(got, wantBig, preconditionerName(pc));

    // The per-thread workspace of the four-argument overload, warm from the scenes above.
    Outcome legacy;
    legacy.velocity = big.velocity;
    legacy.result = projectPressure(legacy.velocity, big.input(), legacy.pressure, legacy.valid);
    expectSame(legacy, wantBig, preconditionerName(pc));
  }
}

TEST(PressureWorkspace, ResultDoesNotDependOnThreadCount) {
  for (const Preconditioner pc : {Preconditioner::Multigrid, Preconditioner::Mic0}) {
    PressureScene s = mixedScene(Vec3i(20, 24, 18), 2);
    s.settings.preconditioner = pc;
    const auto projectWith = [&](int threads) {
      const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
      return projectFresh(s);
    };
    expectSame(projectWith(1), projectWith(2), preconditionerName(pc));
  }
}

void expectSameSystem(const PoissonSystem& a, const PoissonSystem& b) {
  EXPECT_EQ(a.cells, b.cells);
  EXPECT_EQ(a.unknownOfCell, b.unknownOfCell);
  EXPECT_EQ(a.cellOfUnknown, b.cellOfUnknown);
  EXPECT_EQ(a.lineBegin, b.lineBegin);
  EXPECT_EQ(a.lineEnd, b.lineEnd);
  EXPECT_EQ(a.diag, b.diag);
  EXPECT_EQ(a.offX, b.offX);
  EXPECT_EQ(a.offY, b.offY);
  EXPECT_EQ(a.offZ, b.offZ);
  EXPECT_EQ(a.rhs, b.rhs);
  EXPECT_EQ(a.floatingComponent, b.floatingComponent);
  EXPECT_EQ(a.floatingComponentCount, b.floatingComponentCount);
}

TEST(PoissonSystem, AssemblingIntoAUsedSystemMatchesAFreshOne) {
  const PressureScene big = mixedScene(Vec3i(24, 20, 16), 3);
  const PressureScene floating = threeChambers();
  const PressureScene small = damBreakScene(10, false);
  PoissonSystem reused;
  for (const PressureScene* s : {&big, &floating, &small, &big}) {
    assemblePoisson(s->velocity, s->input(), reused);
    expectSameSystem(reused, assemblePoisson(s->velocity, s->input()));
  }
}

/// A lump of liquid in one corner of a 40 x 32 x 24 box, over a sphere obstacle: most tiles air.
PressureScene cornerLump(const Vec3d& centre) {
  PressureScene s(Vec3i(40, 32, 24), 1.0 / 40, true);
  s.boundary[0] = Boundary::Open;
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.15, 0.0, 0.1), 0.08); });
  s.setLiquid([&](const Vec3d& x) { return sphereSdf(x, centre, 0.12); });
  s.randomVelocity(9);
  return s;
}

TEST(PoissonSystem, TheActiveTilesGiveTheSameSystemAndExactSpans) {
  // With tiles the assembly looks for unknowns outside air tiles only, and into a used system it
  // resets unknownOfCell on the last system's spans only: both must leave the system exactly the
  // dense, fresh one. The lumps move between assemblies, into and out of the box's corner at
  // x = 0 (an open side), so stale marks of the last system would show.
  const std::vector<PressureScene> scenes = {
      cornerLump(Vec3d(0.1, 0.1, 0.1)), cornerLump(Vec3d(0.6, 0.5, 0.4)),
      cornerLump(Vec3d(0.05, 0.12, 0.5)), mixedScene(Vec3i(40, 32, 24), 5),
      cornerLump(Vec3d(0.9, 0.7, 0.5))};
  PoissonSystem reused, reusedDense;
  ActiveTiles tiles;
  PressureWorkspace ws;
  Outcome tiled;
  for (const PressureScene& s : scenes) {
    tiles.build(s.phi, 0.0f, -1.0f);
    PressureInput in = s.input();
    in.tiles = &tiles;
    const PoissonSystem fresh = assemblePoisson(s.velocity, s.input());
    assemblePoisson(s.velocity, in, reused);
    assemblePoisson(s.velocity, s.input(), reusedDense);
    expectSameSystem(reused, fresh);
    expectSameSystem(reusedDense, fresh);
    // The whole projection with the tiles (the face update and the pressure's copy skip the
    // liquid tests in air tiles), into fields and a workspace holding an earlier scene's.
    tiled.pressure.fill(5.0f);
    tiled.valid.fill(7);
    tiled.velocity = s.velocity;
    tiled.result = projectPressure(tiled.velocity, in, tiled.pressure, tiled.valid, ws);
    expectSame(tiled, projectFresh(s), "with tiles");
    ASSERT_GT(fresh.size(), 0u);
    // The spans are each line's first and one-past-last unknown, and empty (0, 0) without any.
    const Vec3i n = s.g.cells;
    for (int k = 0; k < n.z(); ++k)
      for (int j = 0; j < n.y(); ++j) {
        int first = -1, last = -1;
        for (int i = 0; i < n.x(); ++i)
          if (fresh.unknownOfCell[s.phi.index(i, j, k)] >= 0) {
            if (first < 0) first = i;
            last = i;
          }
        const std::size_t line = static_cast<std::size_t>(j + n.y() * k);
        ASSERT_EQ(fresh.lineBegin[line], first < 0 ? 0 : first) << j << " " << k;
        ASSERT_EQ(fresh.lineEnd[line], last + 1) << j << " " << k;
      }
  }
  // The corner lumps leave most of the box in air tiles, so the tiles did skip work.
  tiles.build(scenes[0].phi, 0.0f, -1.0f);
  EXPECT_LT(tiles.nonAirCells(), scenes[0].phi.size() / 2);
}

TEST(PressureWorkspace, TilesBuiltOnAHigherLevelSetStillSeeTheLiquidNextToTheirAirTiles) {
  // The solver builds its tiles on the liquid's level set and solves on one that is lower next
  // to solids (buildPressurePhi): air tiles still hold no liquid, but a tile next to one may hold
  // liquid the tiles did not see, right against the air tile. The faces between them (an air
  // tile's lowest faces along each axis) must be projected like any other: here, along each
  // axis, the last layer of cells of a non-air tile below an air tile turns liquid after the
  // tiles were built.
  for (int axis = 0; axis < 3; ++axis) {
    // A lump by the low corner of a 40^3 box: tiles 0 to 2 along each axis are not air.
    PressureScene s(Vec3i(40, 40, 40), 1.0 / 40, true);
    s.setLiquid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.25, 0.25, 0.25), 0.1); });
    s.randomVelocity(11);
    ActiveTiles tiles;
    tiles.build(s.phi, 0.0f, -1.0f);
    const Vec3i nt = tiles.tiles();
    Vec3i air = Vec3i::Constant(-1);
    for (int tk = 0; tk < nt.z() && air.x() < 0; ++tk)
      for (int tj = 0; tj < nt.y() && air.x() < 0; ++tj)
        for (int ti = 0; ti < nt.x() && air.x() < 0; ++ti) {
          Vec3i below(ti, tj, tk);
          below[axis] -= 1;
          if (below[axis] < 0) continue;
          if (tiles.kind(ti, tj, tk) == ActiveTiles::Kind::Air &&
              tiles.kind(below.x(), below.y(), below.z()) != ActiveTiles::Kind::Air)
            air = Vec3i(ti, tj, tk);
        }
    ASSERT_GE(air.x(), 0) << "no air tile above a non-air one along axis " << axis;
    Vec3i lo = air * ActiveTiles::kTile;
    Vec3i hi = (lo + Vec3i::Constant(ActiveTiles::kTile)).cwiseMin(s.g.cells);
    hi[axis] = lo[axis];  // the last layer of the tile below
    lo[axis] -= 1;
    int turned = 0;
    for (int k = lo.z(); k < hi.z(); ++k)
      for (int j = lo.y(); j < hi.y(); ++j)
        for (int i = lo.x(); i < hi.x(); ++i) {
          s.phi(i, j, k) = static_cast<float>(-0.3 * s.g.h);
          ++turned;
        }
    ASSERT_EQ(turned, ActiveTiles::kTile * ActiveTiles::kTile);
    PressureInput in = s.input();
    in.tiles = &tiles;
    PressureWorkspace ws;
    Outcome tiled;
    tiled.velocity = s.velocity;
    tiled.result = projectPressure(tiled.velocity, in, tiled.pressure, tiled.valid, ws);
    expectSame(tiled, projectFresh(s), "liquid next to an air tile");
  }
}

TEST(PoissonSystem, FloatingComponentsAreNumberedInRowOrderAndMadeCompatible) {
  const PressureScene s = threeChambers();
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  ASSERT_EQ(sys.floatingComponentCount, 2);
  // The slabs cover x in 0.24..0.36 and 0.64..0.76: cells 0..4 are the left chamber (row 0 is
  // its corner, so it is component 0), cells 15..19 the right one, 8..11 the anchored middle.
  std::vector<double> sum(2, 0.0), magnitude(2, 0.0);
  std::vector<int> count(2, 0);
  for (std::size_t r = 0; r < sys.size(); ++r) {
    const int i = sys.cellOfUnknown[r] % 20;
    const int want = i <= 4 ? 0 : (i >= 15 ? 1 : -1);
    ASSERT_EQ(sys.floatingComponent[r], want) << "cell x " << i;
    if (want < 0) continue;
    sum[want] += sys.rhs[r];
    magnitude[want] += std::fabs(sys.rhs[r]);
    ++count[want];
  }
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(count[c], 5 * 8 * 5) << c;
    EXPECT_GT(magnitude[c], 0.0) << c;
    // b orthogonal to the constant null vector of the sealed chamber, up to round-off.
    EXPECT_LT(std::fabs(sum[c]), 1e-12 * magnitude[c]) << c;
  }
}

TEST(PoissonSystem, FloatingComponentsMatchAFloodFillWhereverWallsSplitTheLiquid) {
  // A sealed, brim-full box cut into many pieces by randomly closed faces (70% of them, past
  // the percolation threshold), with a few air cells anchoring some pieces: the labels must be
  // those of a breadth-first flood fill over the system's couplings, floating ids in order of each
  // piece's first row. Runs of rows along x coupled to runs above them whose own x-coupling is cut
  // are common here, which is what the union-find's shortcut for joined runs must not take for
  // joined.
  for (unsigned seed = 1; seed <= 4; ++seed) {
    PressureScene s(Vec3i(14, 11, 9), 1.0 / 14, false);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    s.setLiquid([&](const Vec3d&) { return uni(rng) < 0.03 ? 1.0 : -1.0; });
    for (int a = 0; a < 3; ++a)
      for (std::size_t f = 0; f < s.open[a].size(); ++f)
        if (uni(rng) < 0.7) s.open[a][f] = 0.0f;
    s.randomVelocity(seed);
    const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
    ASSERT_GT(sys.size(), 900u);
    const std::size_t n = sys.size();
    // Neighbour lists from the couplings, and the rows with an open face to an air cell.
    std::vector<std::vector<std::int32_t>> near(n);
    for (std::size_t r = 0; r < n; ++r)
      for (int a = 0; a < 3; ++a)
        if (sys.off(a)[r] != 0.0) {
          const std::int32_t u = sys.upperRow(r, a);
          near[r].push_back(u);
          near[static_cast<std::size_t>(u)].push_back(static_cast<std::int32_t>(r));
        }
    std::vector<char> anchored(n, 0);
    for (std::size_t r = 0; r < n; ++r) {
      const int c = sys.cellOfUnknown[r];
      const Vec3i q(c % 14, (c / 14) % 11, c / (14 * 11));
      for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
          Vec3i m = q, face = q;
          m[a] += side ? 1 : -1;
          face[a] += side;
          if (m[a] < 0 || m[a] >= s.g.cells[a]) continue;
          if (s.phi(m.x(), m.y(), m.z()) >= 0.0f && s.open[a](face.x(), face.y(), face.z()) > 0.0f)
            anchored[r] = 1;
        }
    }
    std::vector<int> want(n, -2);
    int floating = 0;
    for (std::size_t first = 0; first < n; ++first) {
      if (want[first] != -2) continue;
      std::vector<std::size_t> members{first};
      std::deque<std::size_t> queue{first};
      want[first] = -3;
      bool isAnchored = false;
      while (!queue.empty()) {
        const std::size_t r = queue.front();
        queue.pop_front();
        isAnchored = isAnchored || anchored[r];
        for (const std::int32_t m : near[r])
          if (want[static_cast<std::size_t>(m)] == -2) {
            want[static_cast<std::size_t>(m)] = -3;
            members.push_back(static_cast<std::size_t>(m));
            queue.push_back(static_cast<std::size_t>(m));
          }
      }
      const int id = isAnchored ? -1 : floating++;
      for (const std::size_t r : members)
        want[r] = id;
    }
    ASSERT_GT(floating, 3) << "seed " << seed;
    ASSERT_EQ(sys.floatingComponentCount, floating) << "seed " << seed;
    for (std::size_t r = 0; r < n; ++r)
      ASSERT_EQ(sys.floatingComponent[r], want[r]) << "seed " << seed << ", row " << r;
  }
}

}  // namespace
}  // namespace nbflip::test
