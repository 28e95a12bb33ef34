// The surface smoothing of the particle level set: the [1 2 1]/4 filter along x, y and z.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>

#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

/// The filter written out sample by sample, with the border clamped: the same float
/// operations, in the same order, as smoothSurface promises.
CellField referenceSmoothing(const CellField& phi) {
  const Vec3i n = phi.dims();
  CellField a = phi, b = phi;
  for (int axis = 0; axis < 3; ++axis) {
    for (int k = 0; k < n.z(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          Vec3i lo(i, j, k), hi(i, j, k);
          lo[axis] = std::max(lo[axis] - 1, 0);
          hi[axis] = std::min(hi[axis] + 1, n[axis] - 1);
          b(i, j, k) = 0.25f * a(lo.x(), lo.y(), lo.z()) + 0.5f * a(i, j, k) +
                       0.25f * a(hi.x(), hi.y(), hi.z());
        }
    std::swap(a, b);
  }
  return a;
}

TEST(SurfaceSmoothing, IsTheClampedOneTwoOneFilterAlongEachAxisBitForBit) {
  // Random values on boxes whose rows are 1, 2, 3 and 37 cells long (the vectorised inner part
  // empty or not), against the filter written out per sample; the scratch field may start on
  // another grid.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> value(-2.0f, 2.0f);
  for (const Vec3i& cells : {Vec3i(1, 4, 3), Vec3i(2, 3, 5), Vec3i(3, 1, 2), Vec3i(37, 6, 4)}) {
    GridGeometry g;
    g.cells = cells;
    g.h = 0.1;
    CellField phi = makeCellField(g);
    for (std::size_t c = 0; c < phi.size(); ++c)
      phi[c] = value(rng);
    const CellField expected = referenceSmoothing(phi);
    CellField scratch;
    smoothSurface(phi, scratch);
    ASSERT_EQ(phi.dims(), cells);
    for (std::size_t c = 0; c < phi.size(); ++c)
      ASSERT_EQ(std::memcmp(&phi[c], &expected[c], sizeof(float)), 0)
          << "cell " << c << " of a box of " << cells.transpose() << ": " << phi[c] << " against "
          << expected[c];
  }
}

TEST(SurfaceSmoothing, LeavesAPlaneUnchangedAndFlattensACheckerboard) {
  // A linear field is a fixed point of the filter inside (and at a border the clamped neighbour
  // moves it by a quarter of a step); a checkerboard of +-1 is its highest frequency, which the
  // filter removes in the interior: 1/4 - 1/2 + 1/4 = 0 along each axis.
  GridGeometry g;
  g.cells = Vec3i(8, 8, 8);
  g.h = 1.0;
  CellField plane = makeCellField(g), checker = makeCellField(g), scratch;
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) {
        plane(i, j, k) = static_cast<float>(i + 2 * j - k);
        checker(i, j, k) = (i + j + k) % 2 ? 1.0f : -1.0f;
      }
  smoothSurface(plane, scratch);
  smoothSurface(checker, scratch);
  for (int k = 1; k < 7; ++k)
    for (int j = 1; j < 7; ++j)
      for (int i = 1; i < 7; ++i) {
        EXPECT_FLOAT_EQ(plane(i, j, k), static_cast<float>(i + 2 * j - k));
        EXPECT_FLOAT_EQ(checker(i, j, k), 0.0f);
      }
  EXPECT_FLOAT_EQ(plane(0, 3, 3), 0.25f + 2 * 3 - 3);  // (0 + 0 + 1) / 4 along x at the border
}

}  // namespace
}  // namespace nbflip
