#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <tuple>

#include "LevelSetTestUtil.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

using testing::cubeGrid;
using testing::withThreads;

CellField sample(const GridGeometry& g, const std::function<double(const Vec3d&)>& f) {
  return testing::sampleCells(g, f);
}

struct Errors {
  double band = 0.0;      ///< max |phi - exact| where |exact| < (bandCells - 1) h
  double crossing = 0.0;  ///< max shift of a linear zero crossing between neighbours, in metres
  int clampViolations = 0;
  int signChanges = 0;
};

// `where` limits the band error check to cells whose nearest surface point the grid holds.
Errors compare(
    const CellField& before, const CellField& after,
    const std::function<double(const Vec3d&)>& exact, int bandCells,
    const std::function<bool(const Vec3d&)>& where = [](const Vec3d&) { return true; }) {
  const GridGeometry& g = before.geometry();
  const double h = g.h, limit = bandCells * h;
  Errors e;
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i) {
        const double d = exact(g.cellCenter(i, j, k));
        const float a = after(i, j, k);
        if ((before(i, j, k) < 0) != (a < 0)) ++e.signChanges;
        if (std::fabs(d) < limit - h && where(g.cellCenter(i, j, k)))
          e.band = std::max(e.band, std::fabs(a - d));
        if (std::fabs(d) > limit + h && std::fabs(a) != static_cast<float>(limit))
          ++e.clampViolations;
        for (int axis = 0; axis < 3; ++axis) {
          Vec3i q(i, j, k);
          q[axis] += 1;
          if (!before.inBounds(q.x(), q.y(), q.z())) continue;
          const double b0 = before(i, j, k), b1 = before(q.x(), q.y(), q.z());
          if ((b0 < 0) == (b1 < 0)) continue;
          const double a1 = after(q.x(), q.y(), q.z());
          e.crossing = std::max(e.crossing, h * std::fabs(b0 / (b0 - b1) - a / (a - a1)));
        }
      }
  return e;
}

const Vec3d kCentre(0.503, 0.49, 0.512);

double sphereDistance(const Vec3d& x, double r) {
  return (x - kCentre).norm() - r;
}

TEST(Redistance, SteepSphereBecomesItsDistance) {
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double r = 0.3, h = g.h;
  auto exact = [&](const Vec3d& x) { return sphereDistance(x, r); };
  CellField phi = sample(g, [&](const Vec3d& x) { return 3.0 * exact(x); });
  const CellField before = phi;
  const RedistanceResult res = redistance(phi, 6);
  EXPECT_GT(res.interfaceCells, 1000u);
  const Errors e = compare(before, phi, exact, 6);
  EXPECT_LT(e.band, 0.1 * h);
  EXPECT_LT(e.crossing, 0.05 * h);
  EXPECT_EQ(e.clampViolations, 0);
  EXPECT_EQ(e.signChanges, 0);
  RecordProperty("band_error_over_h", std::to_string(e.band / h));
  RecordProperty("crossing_shift_over_h", std::to_string(e.crossing / h));
}

TEST(Redistance, ObliquePlaneIsExact) {
  const GridGeometry g = cubeGrid(24, 0.05);
  const Vec3d nrm = Vec3d(0.3, 0.8, -0.52).normalized();
  const double h = g.h;
  auto exact = [&](const Vec3d& x) { return nrm.dot(x - Vec3d(0.6, 0.55, 0.6)); };
  CellField phi = sample(g, [&](const Vec3d& x) { return 0.4 * exact(x); });
  const CellField before = phi;
  redistance(phi, 5);
  const Errors e = compare(before, phi, exact, 5, [&](const Vec3d& x) {
    const Vec3d foot = x - exact(x) * nrm;
    return (foot.array() > 2 * h).all() && (foot.array() < 1.2 - 2 * h).all();
  });
  EXPECT_LT(e.band, 1e-3 * h);
  EXPECT_LT(e.crossing, 1e-3 * h);
  EXPECT_EQ(e.clampViolations, 0);
  EXPECT_EQ(e.signChanges, 0);
}

TEST(Redistance, ExactDistanceIsAlmostAFixedPoint) {
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double r = 0.25, h = g.h;
  auto exact = [&](const Vec3d& x) { return sphereDistance(x, r); };
  CellField phi = sample(g, exact);
  const CellField sdf = phi;
  redistance(phi, 6);
  const Errors e = compare(sdf, phi, exact, 6);
  EXPECT_LT(e.band, 0.1 * h);
  CellField twice = phi;
  redistance(twice, 6);
  double drift = 0.0;
  for (std::size_t n = 0; n < phi.size(); ++n)
    drift = std::max(drift, static_cast<double>(std::fabs(twice[n] - phi[n])));
  EXPECT_LT(drift, 0.08 * h);  // measured 0.058 h: nearby cells may pick another source
  RecordProperty("second_pass_drift_over_h", std::to_string(drift / h));
}

TEST(Redistance, SheetThinnerThanACellKeepsItsThickness) {
  // |y - y0| < 0.3 h around the centres of row j = 5: one row of liquid cells, whose central
  // differences see no gradient at all; the axis crossings still place both faces.
  const GridGeometry g = cubeGrid(12, 0.1);
  const double h = g.h, y0 = 0.55;
  auto exact = [&](const Vec3d& x) { return std::fabs(x.y() - y0) - 0.3 * h; };
  CellField phi = sample(g, [&](const Vec3d& x) { return 2.0 * exact(x); });
  const CellField before = phi;
  redistance(phi, 4);
  const Errors e = compare(before, phi, exact, 4);
  EXPECT_LT(e.band, 1e-4 * h);
  EXPECT_EQ(e.signChanges, 0);
  EXPECT_NEAR(phi(3, 5, 7), -0.3 * h, 1e-5);
  EXPECT_NEAR(phi(3, 7, 7), 1.7 * h, 1e-5);
}

TEST(Redistance, UnionOfSpheresOutsideTheCrease) {
  // Outside a union of two spheres the distance is the smaller of the two; near the circle where
  // they meet the nearest surface point is on that edge, between the interface cells' points,
  // so the distance there comes out up to ~0.2 h long (measured 0.19 h), the worst case seen.
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double h = g.h;
  const Vec3d a(0.37, 0.5, 0.5), b(0.63, 0.52, 0.49);
  auto exact = [&](const Vec3d& x) { return std::min((x - a).norm(), (x - b).norm()) - 0.2; };
  CellField phi = sample(g, exact);
  const CellField before = phi;
  redistance(phi, 6);
  const Errors e = compare(before, phi, exact, 6, [&](const Vec3d& x) { return exact(x) > 0; });
  EXPECT_LT(e.band, 0.25 * h);
  EXPECT_EQ(e.signChanges, 0);
  RecordProperty("crease_band_error_over_h", std::to_string(e.band / h));
}

TEST(Redistance, NoInterfaceClampsEverything) {
  const GridGeometry g = cubeGrid(6, 0.5);
  CellField phi = sample(g, [](const Vec3d& x) { return -1.0 - x.x(); });
  const RedistanceResult res = redistance(phi, 2);
  EXPECT_EQ(res.interfaceCells, 0u);
  for (std::size_t n = 0; n < phi.size(); ++n)
    ASSERT_EQ(phi[n], -1.0f);
}

TEST(Redistance, InfiniteFarValuesAreClamped) {
  const GridGeometry g = cubeGrid(12, 0.1);
  // A slab 0.35 < x < 0.75 with "unknown" far values on the x+ side.
  CellField phi = sample(g, [](const Vec3d& x) {
    return x.x() > 0.75 ? std::numeric_limits<double>::infinity() : 0.35 - x.x();
  });
  redistance(phi, 3);
  for (int k = 0; k < 12; ++k)
    for (int j = 0; j < 12; ++j) {
      EXPECT_NEAR(phi(3, j, k), 0.0, 1e-6);   // centre 0.35: on the plane
      EXPECT_NEAR(phi(0, j, k), 0.3, 1e-6);   // clamped at 3h
      EXPECT_NEAR(phi(5, j, k), -0.2, 1e-6);  // 0.2 from both crossings
      EXPECT_NEAR(phi(7, j, k), -0.0, 1e-6);  // the last finite cell sits on the crossing
      EXPECT_NEAR(phi(8, j, k), 0.1, 1e-6);
      EXPECT_NEAR(phi(11, j, k), 0.3, 1e-6);
    }
}

TEST(Redistance, SameResultOnOneAndTwoThreads) {
  const GridGeometry g = cubeGrid(40, 0.025);
  CellField one = sample(g, [](const Vec3d& x) {
    return std::min(2.0 * sphereDistance(x, 0.2), 0.5 * (x.y() - 0.3 + 0.1 * std::sin(9 * x.x())));
  });
  CellField two = one;
  withThreads(1, [&] { redistance(one, 8); });
  withThreads(2, [&] { redistance(two, 8); });
  EXPECT_EQ(one.array().values(), two.array().values());
}

TEST(Redistance, AReusedWorkspaceGivesTheSameAsAFreshOne) {
  // One workspace across calls with different grids, surfaces and bands (the solver's pattern):
  // every result, and what redistance reports, must match fresh memory bit for bit, on 1 and 2
  // threads, so no choice or stamp of an earlier call leaks into a later one.
  for (int threads : {1, 2})
    withThreads(threads, [&] {
      LevelSetWorkspace workspace;
      for (auto [n, r, band] :
           {std::tuple{24, 0.3, 4}, {24, 0.22, 6}, {16, 0.35, 3}, {24, 0.3, 5}}) {
        const GridGeometry g = cubeGrid(n, 1.0 / n);
        // A steep sphere (|grad phi| = 3), so every band cell really changes.
        CellField phi = sample(g, [&](const Vec3d& x) { return 3.0 * sphereDistance(x, r); });
        CellField fresh = phi;
        const RedistanceResult a = redistance(phi, band, workspace);
        const RedistanceResult b = redistance(fresh, band);
        EXPECT_EQ(phi.array().values(), fresh.array().values()) << n << " cells, band " << band;
        EXPECT_EQ(a.interfaceCells, b.interfaceCells);
        EXPECT_EQ(a.solvedCells, b.solvedCells);
        EXPECT_EQ(a.sweeps, b.sweeps);
      }
    });
}

// The solver's band is deeper in the liquid than in the air (LiquidSolver::levelSetReach): each
// side is a distance within its own depth and clamped at it, the crossing stays where the
// symmetric band puts it, and {n, n} is the symmetric band bit for bit.
TEST(Redistance, AnAsymmetricBandClampsEachSideAtItsOwnDepth) {
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double r = 0.3, h = g.h;
  auto exact = [&](const Vec3d& x) { return sphereDistance(x, r); };
  const CellField steep = sample(g, [&](const Vec3d& x) { return 3.0 * exact(x); });
  for (int threads : {1, 2})
    withThreads(threads, [&] {
      LevelSetWorkspace workspace;
      CellField phi = steep;
      const RedistanceResult res = redistance(phi, RedistanceBand{5, 3}, workspace);
      EXPECT_GT(res.interfaceCells, 1000u);
      int inside = 0, outside = 0;
      double band = 0.0;
      for (int k = 0; k < g.cells.z(); ++k)
        for (int j = 0; j < g.cells.y(); ++j)
          for (int i = 0; i < g.cells.x(); ++i) {
            const double d = exact(g.cellCenter(i, j, k));
            const float a = phi(i, j, k);
            ASSERT_EQ(a < 0.0f, steep(i, j, k) < 0.0f) << "sign changed at " << i << " " << j;
            if (d < 0.0 && d > -4.0 * h) band = std::max(band, std::fabs(a - d));
            if (d > 0.0 && d < 2.0 * h) band = std::max(band, std::fabs(a - d));
            ASSERT_GE(a, -static_cast<float>(5 * h)) << i << " " << j << " " << k;
            ASSERT_LE(a, static_cast<float>(3 * h)) << i << " " << j << " " << k;
            inside += d < -6.0 * h && a == -static_cast<float>(5 * h);
            outside += d > 4.0 * h && a == static_cast<float>(3 * h);
          }
      EXPECT_LT(band, 0.1 * h);
      // The sphere (radius 9.6 cells) holds cells deeper than 6 cells; the box corners lie far out.
      EXPECT_GT(inside, 100);
      EXPECT_GT(outside, 1000);

      // Fewer sweeps than a symmetric band as deep as the inside.
      CellField deep = steep;
      EXPECT_LE(res.sweeps, redistance(deep, 5, workspace).sweeps);
      CellField sym = steep, same = steep;
      redistance(sym, 4, workspace);
      redistance(same, RedistanceBand{4, 4}, workspace);
      EXPECT_EQ(sym.array().values(), same.array().values());
    });
  CellField phi = steep;
  LevelSetWorkspace workspace;
  EXPECT_THROW(redistance(phi, RedistanceBand{0, 3}, workspace), std::runtime_error);
  EXPECT_THROW(redistance(phi, RedistanceBand{3, 0}, workspace), std::runtime_error);
}

TEST(Redistance, RowsAtTheClampWithinTheBandGetTheirDistance) {
  // A level plane at y = 0.83 whose input holds the distance only on the four rows of cells
  // nearest to it (what the interface points' differences read) and exactly the clamp (+-4 h)
  // everywhere else: rows at the clamp that the sweeps reach must get their distance, the ones
  // beyond the band keep the clamp, and rows of one sign far from the plane hold no interface
  // cell.
  GridGeometry g = cubeGrid(1, 0.1);
  g.cells = Vec3i(12, 20, 9);
  const double h = g.h, y0 = 0.83;
  const float limit = static_cast<float>(4 * h);
  CellField phi = makeCellField(g);
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i) {
        const double d = g.cellCenter(i, j, k).y() - y0;
        phi(i, j, k) = std::fabs(d) < 2 * h ? static_cast<float>(d) : (d < 0 ? -limit : limit);
      }
  LevelSetWorkspace workspace;
  for (int call = 0; call < 2; ++call) {  // a reused workspace must start clean
    CellField got = phi;
    const RedistanceResult res = redistance(got, 4, workspace);
    EXPECT_EQ(res.interfaceCells, std::size_t{12 * 9 * 2});
    int computed = 0;
    for (int k = 0; k < g.cells.z(); ++k)
      for (int j = 0; j < g.cells.y(); ++j)
        for (int i = 0; i < g.cells.x(); ++i) {
          const double d = g.cellCenter(i, j, k).y() - y0;
          if (std::fabs(d) < 3.9 * h) {
            ASSERT_NEAR(got(i, j, k), d, 1e-5) << i << " " << j << " " << k;
            computed += std::fabs(d) > 2 * h;
          } else {
            ASSERT_EQ(got(i, j, k), d < 0 ? -limit : limit) << i << " " << j << " " << k;
          }
        }
    EXPECT_EQ(computed, 12 * 9 * 4);  // rows 5, 6, 11 and 12 were at the clamp
  }
}

TEST(Redistance, RejectsBadInput) {
  CellField phi = makeCellField(cubeGrid(4, 0.25), 1.0f);
  EXPECT_THROW(redistance(phi, 0), std::runtime_error);
  phi(1, 2, 3) = std::nanf("");
  try {
    redistance(phi, 3);
    FAIL() << "expected a throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("(1, 2, 3)"), std::string::npos) << e.what();
  }
}

// Speed and accuracy on the grids the solver runs (R/h + cfl + 2 = 8 band cells).
TEST(Redistance, SphereAt64And128) {
  for (int cells : {64, 128}) {
    const GridGeometry g = cubeGrid(cells, 1.0 / cells);
    const double r = 0.3, h = g.h;
    auto exact = [&](const Vec3d& x) { return sphereDistance(x, r); };
    CellField phi = sample(g, [&](const Vec3d& x) { return 3.0 * exact(x); });
    const CellField before = phi;
    const auto t0 = std::chrono::steady_clock::now();
    const RedistanceResult res = redistance(phi, 8);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Errors e = compare(before, phi, exact, 8);
    EXPECT_LT(e.band, 0.1 * h);
    EXPECT_LT(e.crossing, 0.05 * h);
    const std::string tag = std::to_string(cells);
    RecordProperty("seconds_" + tag, std::to_string(seconds));
    RecordProperty("band_error_over_h_" + tag, std::to_string(e.band / h));
    std::printf("redistance %d^3 sphere, band 8: %.4f s, %zu+%zu cells, err %.4f h\n", cells,
                seconds, res.interfaceCells, res.solvedCells, e.band / h);
  }
}

}  // namespace
}  // namespace nbflip
