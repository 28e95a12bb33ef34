#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "solver/grid/MacGrid.h"
#include "solver/grid/MacStencil.h"
#include "solver/grid/PointBatch.h"

namespace nbflip {
namespace {

GridGeometry smallGrid() {
  return {Vec3i(4, 5, 6), 0.1, Vec3d(-0.2, 0.0, 0.3)};
}

TEST(Location, StorageDimsFollowTheMacStaggering) {
  const Vec3i n(4, 5, 6);
  EXPECT_EQ(storageDims(Location::CellCenter, n), n);
  EXPECT_EQ(storageDims(Location::FaceX, n), Vec3i(5, 5, 6));
  EXPECT_EQ(storageDims(Location::FaceY, n), Vec3i(4, 6, 6));
  EXPECT_EQ(storageDims(Location::FaceZ, n), Vec3i(4, 5, 7));
  EXPECT_EQ(storageDims(Location::Node, n), Vec3i(5, 6, 7));
}

TEST(Field3, SamplePositionsSitWhereTheLocationSays) {
  const GridGeometry g = smallGrid();
  MacGrid mac(g);
  // u(1,2,3) sits on the x-face between cells (0,2,3) and (1,2,3).
  const Vec3d pu = mac.u().position(1, 2, 3);
  EXPECT_NEAR(pu.x(), -0.2 + 0.1, 1e-12);
  EXPECT_NEAR(pu.y(), 0.25, 1e-12);
  EXPECT_NEAR(pu.z(), 0.3 + 0.35, 1e-12);
  const CellField c = makeCellField(g);
  EXPECT_TRUE(c.position(0, 0, 0).isApprox(g.cellCenter(0, 0, 0)));
}

TEST(Field3, TrilinearInterpolationIsExactForLinearFields) {
  const GridGeometry g = smallGrid();
  for (Location loc :
       {Location::CellCenter, Location::FaceX, Location::FaceY, Location::FaceZ, Location::Node}) {
    Field3<float> f(g, loc);
    auto linear = [](const Vec3d& x) { return 1.0 + 2.0 * x.x() - 3.0 * x.y() + 0.5 * x.z(); };
    for (int k = 0; k < f.dims().z(); ++k)
      for (int j = 0; j < f.dims().y(); ++j)
        for (int i = 0; i < f.dims().x(); ++i)
          f(i, j, k) = linear(f.position(i, j, k));
    // Interior points (inside the sample hull) are reproduced exactly.
    const Vec3d x(-0.03, 0.27, 0.61);
    EXPECT_NEAR(f.interpolate(x), linear(x), 1e-5) << static_cast<int>(loc);
  }
}

TEST(Field3, InterpolationClampsOutsideTheGrid) {
  const GridGeometry g = smallGrid();
  CellField f = makeCellField(g, 7.0f);
  f(0, 0, 0) = 1.0f;
  EXPECT_FLOAT_EQ(f.interpolate(Vec3d(-5, -5, -5)), 1.0f);
  EXPECT_FLOAT_EQ(f.interpolate(Vec3d(50, 50, 50)), 7.0f);
}

TEST(MacGrid, DivergenceOfALinearFieldIsItsTrace) {
  const GridGeometry g = smallGrid();
  MacGrid mac(g);
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < mac[a].dims().z(); ++k)
      for (int j = 0; j < mac[a].dims().y(); ++j)
        for (int i = 0; i < mac[a].dims().x(); ++i)
          mac[a](i, j, k) = static_cast<float>((a + 1) * mac[a].position(i, j, k)[a]);
  // u = x, v = 2y, w = 3z: div = 6 everywhere.
  EXPECT_NEAR(mac.divergence(1, 2, 3), 6.0, 1e-4);
  EXPECT_NEAR(mac.maxAbsComponent(), 3.0 * (0.3 + 0.6), 1e-5);
}

TEST(MacGrid, CellFieldAtFaceIsTheTrilinearValueThere) {
  const GridGeometry g = smallGrid();
  CellField phi = makeCellField(g);
  for (std::size_t n = 0; n < phi.size(); ++n)
    phi[n] = static_cast<float>(std::sin(0.7 * n) + 0.01 * n);  // not linear: tests the stencil
  for (int a = 0; a < 3; ++a) {
    const Field3<float> faces(g, faceLocation(a));
    for (int k = 0; k < faces.dims().z(); ++k)
      for (int j = 0; j < faces.dims().y(); ++j)
        for (int i = 0; i < faces.dims().x(); ++i)  // includes the border faces on both sides
          ASSERT_NEAR(cellFieldAtFace(phi, a, i, j, k), phi.interpolate(faces.position(i, j, k)),
                      1e-6)
              << "axis " << a << " face " << i << " " << j << " " << k;
  }
}

TEST(MacGrid, AFaceRowGivesEachFacesCellsAndTheStretchWhereTheyAdvanceTogether) {
  // CellFieldAlongFaceRow along every face row of every axis: its value is cellFieldAtFace's,
  // from the cells lowCell and highCell point at, and within [strideBegin, strideEnd) those
  // cells advance one per face (what a vectorised loop over the stretch reads). The two x faces
  // at the domain's sides read their end cell twice.
  const GridGeometry g = smallGrid();
  CellField phi = makeCellField(g);
  for (std::size_t n = 0; n < phi.size(); ++n)
    phi[n] = static_cast<float>(std::sin(0.7 * n) + 0.01 * n);
  for (int a = 0; a < 3; ++a) {
    const Field3<float> faces(g, faceLocation(a));
    const int nf = faces.dims().x();
    for (int k = 0; k < faces.dims().z(); ++k)
      for (int j = 0; j < faces.dims().y(); ++j) {
        const CellFieldAlongFaceRow row(phi, a, j, k);
        const int b = row.strideBegin(), e = row.strideEnd(nf);
        ASSERT_EQ(b, a == 0 ? 1 : 0);
        ASSERT_EQ(e, a == 0 ? nf - 1 : nf);
        for (int i = 0; i < nf; ++i) {
          ASSERT_EQ(row(i), cellFieldAtFace(phi, a, i, j, k)) << a << " " << i << " " << j;
          Vec3i lo(std::clamp(i - (a == 0), 0, g.cells.x() - 1), j, k);
          Vec3i hi(std::min(i, g.cells.x() - 1), j, k);
          if (a > 0) {
            lo = Vec3i(i, j, k);
            lo[a] = std::max(0, lo[a] - 1);
            hi = Vec3i(i, j, k);
            hi[a] = std::min(g.cells[a] - 1, hi[a]);
          }
          ASSERT_EQ(row.lowCell(i), &phi(lo.x(), lo.y(), lo.z())) << a << " " << i << " " << j;
          ASSERT_EQ(row.highCell(i), &phi(hi.x(), hi.y(), hi.z())) << a << " " << i << " " << j;
          if (i >= b && i < e) {
            ASSERT_EQ(row.lowCell(b) + (i - b), row.lowCell(i));
            ASSERT_EQ(row.highCell(b) + (i - b), row.highCell(i));
          }
        }
      }
  }
}

TEST(MacStencil, AtASampleEqualsTheGeneralStencilAtItsPosition) {
  const GridGeometry g = smallGrid();
  MacGrid v(g);
  for (int a = 0; a < 3; ++a)
    for (std::size_t n = 0; n < v[a].size(); ++n)
      v[a][n] = static_cast<float>(std::cos(1.3 * n + a) + 0.02 * n);
  const MacLayout layout(g);
  for (const Location loc :
       {Location::CellCenter, Location::FaceX, Location::FaceY, Location::FaceZ}) {
    const Field3<float> samples(g, loc);
    for (int k = 0; k < samples.dims().z(); ++k)
      for (int j = 0; j < samples.dims().y(); ++j)
        for (int i = 0; i < samples.dims().x(); ++i) {  // border samples included
          const MacStencil st = MacStencil::atSample(layout, loc, Vec3i(i, j, k));
          const Vec3d fast = st.sample(layout, v);
          // Skipping the blends of axes on a sample and finding the row's part of the stencils
          // once change nothing (-0 == +0 here).
          const Vec3d byRow = RowOfSamplesVelocity(layout, v, loc, j, k)(i);
          for (int c = 0; c < 3; ++c)
            ASSERT_EQ(byRow[c], fast[c])
                << "component " << c << " at " << i << " " << j << " " << k;
          const Vec3d general = MacStencil(layout, samples.position(i, j, k)).sample(layout, v);
          const Vec3d reference = v.velocity(samples.position(i, j, k));
          ASSERT_LT((fast - general).cwiseAbs().maxCoeff(), 1e-6) << i << " " << j << " " << k;
          ASSERT_LT((fast - reference).cwiseAbs().maxCoeff(), 1e-5) << i << " " << j << " " << k;
        }
  }
}

TEST(Field3, InterpolateLanesIsInterpolateBitForBit) {
  // interpolateLanes must give each lane what interpolate gives the same point, to the bit:
  // the particle tests of the resampling use it in its place. Points inside the grid, on its
  // samples, beyond its sides (clamped) and batches shorter than kLanes (lanes past the count
  // repeat lane 0), on every location.
  const GridGeometry g = smallGrid();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> value(-3.0f, 3.0f), coord(-0.4f, 1.1f);
  for (Location loc :
       {Location::CellCenter, Location::FaceX, Location::FaceY, Location::FaceZ, Location::Node}) {
    Field3<float> f(g, loc);
    for (std::size_t c = 0; c < f.size(); ++c)
      f[c] = value(rng);
    std::vector<Vec3f> points;
    for (int p = 0; p < 200; ++p)
      points.emplace_back(coord(rng), coord(rng), coord(rng));
    points.push_back(f.position(1, 2, 3).cast<float>());
    points.push_back(f.position(0, 0, 0).cast<float>());
    for (std::size_t first = 0; first < points.size(); first += kLanes) {
      const int count = static_cast<int>(std::min<std::size_t>(kLanes, points.size() - first));
      double lanes[kLanes];
      interpolateLanes(f, loadLanes(points.data(), first, count), lanes);
      for (int l = 0; l < count; ++l) {
        const float expected = f.interpolate(points[first + l].cast<double>());
        const float got = static_cast<float>(lanes[l]);
        ASSERT_EQ(std::memcmp(&expected, &got, sizeof(float)), 0)
            << "point " << first + l << ": " << expected << " against " << got;
      }
    }
  }
}

}  // namespace
}  // namespace nbflip
