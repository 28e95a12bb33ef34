// The sub-cell volume measure against shapes whose volume is known in closed form.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "LevelSetTestUtil.h"
#include "solver/levelset/LiquidVolume.h"

namespace nbflip {
namespace {

using testing::cubeGrid;

constexpr double kPi = 3.14159265358979323846;

CellField sample(const GridGeometry& g, const std::function<double(const Vec3d&)>& f) {
  return testing::sampleCells(g, f);
}

/// Exact signed distance to an axis-aligned box (negative inside).
double boxDistance(const Vec3d& x, const Vec3d& lo, const Vec3d& hi) {
  const Vec3d c = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  const Vec3d q = (x - c).cwiseAbs() - half;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double relativeError(double measured, double exact) {
  return measured / exact - 1.0;
}

TEST(TetrahedronFraction, MatchesClosedFormsAndIsComplementary) {
  // f = -1 + 2 (y + z) on the reference tetrahedron: negative where y + z < 1/2, which is half of
  // it (the volume with y + z < s grows as s^2 / 2 - s^3 / 3 against the total 1/6).
  const double half[4] = {-1, -1, 1, 1};
  EXPECT_NEAR(tetrahedronNegativeFraction(half), 0.5, 1e-12);
  // One vertex at -1, the others at 1: the corner tetrahedron cut at half of each edge, 1/8.
  const double corner[4] = {-1, 1, 1, 1};
  EXPECT_NEAR(tetrahedronNegativeFraction(corner), 0.125, 1e-12);
  const double values[][4] = {{-0.3, 0.7, 1.1, 0.2},
                              {-0.3, -0.7, 1.1, 0.2},
                              {-0.3, -0.7, -1.1, 0.2},
                              {0.0, -1.0, 2.0, -0.5},
                              {-2.0, -2.0, 1e-9, 3.0}};
  for (const auto& v : values) {
    const double neg[4] = {-v[0], -v[1], -v[2], -v[3]};
    const double f = tetrahedronNegativeFraction(v);
    EXPECT_GE(f, 0.0);
    EXPECT_LE(f, 1.0);
    // Where -f is negative f is positive: the two parts fill the tetrahedron (ties have no volume).
    EXPECT_NEAR(f + tetrahedronNegativeFraction(neg), 1.0, 1e-9);
  }
}

TEST(LiquidVolume, PlanesAreExactAtAnyOrientation) {
  // A tilted planar surface through a closed box: the piecewise linear reading is exact.
  const GridGeometry g = cubeGrid(20, 0.05);
  const Vec3d n = Vec3d(0.3, 1.0, -0.2).normalized();
  const double d = 0.47;  // plane n . x = d
  const CellField phi = sample(g, [&](const Vec3d& x) { return n.dot(x) - d; });
  // Exact volume of {n . x < d} in the unit cube by fine midpoint quadrature along y (the plane
  // is a graph over x, z): y < (d - nx x - nz z) / ny, clamped to [0, 1].
  const int m = 2000;
  double exact = 0.0;
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < m; ++b) {
      const double x = (a + 0.5) / m, z = (b + 0.5) / m;
      exact += std::clamp((d - n.x() * x - n.z() * z) / n.y(), 0.0, 1.0);
    }
  exact /= double(m) * m;
  EXPECT_NEAR(enclosedVolume(phi), exact, 1e-6);
}

/// A cube grid of `cells` + 8 cells on a side, h = 1 / 32 whatever the count: shapes `cells`
/// across fit with 4 cells to spare on each side.
GridGeometry gridAround(int shapeCells, double h) {
  return cubeGrid(shapeCells + 8, h, Vec3d::Constant(-4.0 * h));
}

TEST(LiquidVolume, SphereWithinHalfAPercentAt32CellsAcross) {
  // Second order in h: the chord of the convex distance cuts the surface inwards by ~ h^2 / r.
  for (int cells : {16, 32, 64}) {
    const double h = 1.0 / cells;  // the sphere is 1 m across, `cells` cells
    const GridGeometry g = gridAround(cells, h);
    const Vec3d c = Vec3d(0.5 + 0.31 * h, 0.5 - 0.17 * h, 0.5 + 0.07 * h);
    const double r = 0.5;
    const CellField phi = sample(g, [&](const Vec3d& x) { return (x - c).norm() - r; });
    const double err = relativeError(enclosedVolume(phi), 4.0 / 3.0 * kPi * r * r * r);
    EXPECT_LT(std::fabs(err), cells >= 32 ? 0.005 : 0.01) << cells << " cells";
  }
}

TEST(LiquidVolume, BoxWithinHalfAPercentAt32CellsAcross) {
  // The exterior distance of a box is rounded at its edges; the linear reading cuts the edges
  // by about 0.2 h^2 per unit length (measured), which is what the bound allows at 32 cells.
  for (int cells : {16, 32, 64}) {
    const double h = 1.0 / cells;
    const GridGeometry g = gridAround(cells, h);
    const Vec3d lo(0.23 * h, 0.11 * h, 0.37 * h), hi(1.0 - 0.19 * h, 0.8 + 0.29 * h, 0.9);
    const CellField phi = sample(g, [&](const Vec3d& x) { return boxDistance(x, lo, hi); });
    const double err = relativeError(enclosedVolume(phi), (hi - lo).prod());
    EXPECT_LT(std::fabs(err), cells >= 32 ? 0.005 : 0.01) << cells << " cells";
  }
}

TEST(LiquidVolume, PoolAgainstTheDomainWallsIsExact) {
  // A pool filling the bottom of a closed tank: its sides are the domain faces, which the measure
  // reaches by extending each border cell's value to the face beside it.
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double depth = 0.3131;
  const CellField phi = sample(
      g, [&](const Vec3d& x) { return boxDistance(x, Vec3d(-1, -1, -1), Vec3d(2, depth, 2)); });
  EXPECT_NEAR(enclosedVolume(phi), depth, 1e-6);
}

TEST(LiquidVolume, ThinSlabWithinHalfAPercentAt32Cells) {
  // A sheet 0.1 thick (3.2 cells at 32) across the domain, axis-aligned off the lattice and
  // tilted by 20 degrees about z (so it crosses the cells obliquely).
  for (int cells : {32, 64}) {
    const GridGeometry g = cubeGrid(cells, 1.0 / cells);
    const double t = 0.1;
    const CellField flat =
        sample(g, [&](const Vec3d& x) { return std::fabs(x.y() - 0.4137) - 0.5 * t; });
    EXPECT_LT(std::fabs(relativeError(enclosedVolume(flat), t)), 0.005) << cells << " cells";
    const double a = 20.0 * kPi / 180.0;
    const Vec3d n(-std::sin(a), std::cos(a), 0.0);
    const Vec3d mid(0.5, 0.5, 0.5);
    const CellField tilted =
        sample(g, [&](const Vec3d& x) { return std::fabs(n.dot(x - mid)) - 0.5 * t; });
    // The tilted sheet stays within y in (0.27, 0.73) across x in [0, 1]: inside the domain, so
    // its volume is the thickness over the cross-section, t / cos(a) per unit area of x-z.
    EXPECT_LT(std::fabs(relativeError(enclosedVolume(tilted), t / std::cos(a))), 0.005)
        << cells << " cells";
  }
}

TEST(LiquidVolume, NearCountsExactlyTheDifferenceOfALocalChange) {
  const GridGeometry g = cubeGrid(24, 1.0 / 24);
  CellField phi = sample(g, [](const Vec3d& x) { return x.y() - 0.3; });
  const double before = enclosedVolume(phi);
  const Vec3i lo(5, 10, 6), hi(9, 13, 8);
  const double localBefore = enclosedVolumeNear(phi, lo, hi);
  for (int k = lo.z(); k <= hi.z(); ++k)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int i = lo.x(); i <= hi.x(); ++i)
        phi(i, j, k) = -0.5f * static_cast<float>(g.h);
  const double delta = enclosedVolume(phi) - before;
  EXPECT_GT(delta, 0.0);
  EXPECT_NEAR(enclosedVolumeNear(phi, lo, hi) - localBefore, delta, 1e-12);
  EXPECT_EQ(enclosedVolumeNear(phi, Vec3i(3, 3, 3), Vec3i(2, 9, 9)), 0.0);
}

TEST(ShiftedVolume, EveryShiftMeasuresWhatTheShiftedFieldEncloses) {
  // A sphere and a slab, shifted by d within the reach, with a frozen block: the surface-brick
  // measure must equal the dense measure of the shifted field itself.
  const GridGeometry g = cubeGrid(24, 1.0 / 24);
  const CellField phi = sample(g, [](const Vec3d& x) {
    return std::min((x - Vec3d(0.45, 0.55, 0.5)).norm() - 0.27, x.y() - 0.2);
  });
  CellFlags frozen(g, Location::CellCenter);
  frozen.fill(0);
  for (int k = 4; k <= 9; ++k)
    for (int j = 2; j <= 7; ++j)
      for (int i = 3; i <= 8; ++i)
        frozen(i, j, k) = 1;
  ShiftedVolume shifted;
  const double reach = 0.5 * g.h;
  EXPECT_NEAR(shifted.measure(phi, reach, &frozen), enclosedVolume(phi), 1e-12);
  for (const double d : {-0.5, -0.31, -0.05, 0.0, 0.12, 0.37, 0.5}) {
    CellField moved = phi;
    for (std::size_t c = 0; c < moved.size(); ++c)
      if (!frozen[c]) moved[c] = static_cast<float>(static_cast<double>(moved[c]) + d * g.h);
    // moved holds float values (phi + d rounded), the measure adds d in double: a few ulps of
    // h per corner, far below 1e-9 of the volume.
    EXPECT_NEAR(shifted.at(d * g.h), enclosedVolume(moved), 1e-9) << "d = " << d << " h";
  }
  // Beyond the reach the shift is clamped to it.
  EXPECT_EQ(shifted.at(3.0 * g.h), shifted.at(reach));
}

/// The exact signed distance to a sphere of radius r about the centre of the unit box.
CellField centredSphere(const GridGeometry& g, double r) {
  return sample(g, [&](const Vec3d& x) { return (x - Vec3d(0.5, 0.5, 0.5)).norm() - r; });
}

TEST(ShiftedVolume, KeepsTheSurfaceNotTheBox) {
  // A droplet in a large box: the bricks kept for the shifts follow the droplet's surface
  // (area 4 pi r^2 over h^2, times a band about two bricks deep), not the 33^3 bricks.
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double r = 0.2;
  const CellField phi = centredSphere(g, r);
  ShiftedVolume shifted;
  EXPECT_NEAR(shifted.measure(phi, 0.5 * g.h), enclosedVolume(phi), 1e-12);
  const double surfaceBricks = 4.0 * kPi * r * r / (g.h * g.h);
  EXPECT_GT(static_cast<double>(shifted.surfaceBricks()), 1.0 * surfaceBricks);
  EXPECT_LT(static_cast<double>(shifted.surfaceBricks()), 3.0 * surfaceBricks);
  EXPECT_LT(shifted.surfaceBricks(), std::size_t{33 * 33 * 33 / 8});
}

TEST(ShiftedVolume, OffsetForVolumeMovesASphereToItsTarget) {
  // A sphere measured 2% large: phi + d < 0 is the sphere of radius r - d, so the offset that
  // brings it to the target is about d = r (1 - 0.98^(1/3)).
  const GridGeometry g = cubeGrid(32, 1.0 / 32);
  const double r = 0.3;
  const CellField phi = centredSphere(g, r);
  ShiftedVolume shifted;
  const double volume = shifted.measure(phi, 0.5 * g.h);
  const double target = 0.98 * volume;
  double area = 0.0;  // no seed: the probe step
  const double d = offsetForVolume(shifted, target, 0.5 * g.h, 1e-6, area);
  EXPECT_NEAR(shifted.at(d), target, 1e-6 * target);
  EXPECT_NEAR(d, r * (1.0 - std::cbrt(0.98)), 0.02 * d);
  EXPECT_NEAR(area, 4.0 * kPi * r * r, 0.02 * 4.0 * kPi * r * r);
  // A target out of reach stops at the bound.
  double seeded = area;
  EXPECT_EQ(offsetForVolume(shifted, 0.5 * volume, 0.5 * g.h, 1e-6, seeded), 0.5 * g.h);
}

}  // namespace
}  // namespace nbflip
