// The active set: which 8^3 tiles hold the liquid's neighbourhood, checked against the level set.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/grid/ActiveTiles.h"

namespace nbflip {
namespace {

GridGeometry box(int cells, double h) {
  GridGeometry g;
  g.cells = Vec3i::Constant(cells);
  g.h = h;
  return g;
}

/// Signed distance to a sphere, clamped to +-limit like the solver's redistanced phi.
CellField sphere(const GridGeometry& g, const Vec3d& centre, double r, double limit) {
  CellField phi = makeCellField(g);
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i)
        phi(i, j, k) = static_cast<float>(
            std::clamp((g.cellCenter(i, j, k) - centre).norm() - r, -limit, limit));
  return phi;
}

TEST(ActiveTiles, LiquidInOneCornerOfALargeBoxKeepsTheSetSmallAndCoversTheRegion) {
  // A 0.1 m drop centred 0.1 m from the corner of a 1 m box at h = 1/128 (tiles of 0.0625 m):
  // the cells within 5 h of it (what grid advection reads) reach 0.1 + 0.1 + 5 h = 0.24 m from
  // the walls, tiles 0..3 along each axis, and one tile around them makes at most 5^3 = 125 of
  // the 4096 tiles (3%) non-air. Every cell below the air threshold must be in a non-air tile.
  const double h = 1.0 / 128;
  const GridGeometry g = box(128, h);
  const CellField phi = sphere(g, Vec3d(0.1, 0.1, 0.1), 0.1, 6 * h);
  ActiveTiles tiles;
  tiles.build(phi, static_cast<float>(5 * h), static_cast<float>(-6 * h));
  EXPECT_EQ(tiles.tileCount(), 16u * 16u * 16u);
  EXPECT_LE(tiles.nonAir().size(), 125u);
  EXPECT_EQ(tiles.nonAirCells(), tiles.nonAir().size() * 512);
  std::size_t near = 0;
  for (int k = 0; k < 128; ++k)
    for (int j = 0; j < 128; ++j)
      for (int i = 0; i < 128; ++i) {
        if (!(phi(i, j, k) < 5 * h)) continue;
        ++near;
        ASSERT_NE(tiles.kind(i / 8, j / 8, k / 8), ActiveTiles::Kind::Air)
            << i << " " << j << " " << k;
      }
  EXPECT_GT(tiles.nonAirCells(), near);
}

TEST(ActiveTiles, TheSetFollowsTheLiquidNotTheBox) {
  // The same drop at the same h in boxes of 64^3 and 128^3 cells: the same active cells.
  const double h = 1.0 / 128;
  ActiveTiles small, large;
  small.build(sphere(box(64, h), Vec3d(0.1, 0.1, 0.1), 0.1, 6 * h), static_cast<float>(5 * h),
              static_cast<float>(-6 * h));
  large.build(sphere(box(128, h), Vec3d(0.1, 0.1, 0.1), 0.1, 6 * h), static_cast<float>(5 * h),
              static_cast<float>(-6 * h));
  EXPECT_EQ(small.nonAirCells(), large.nonAirCells());
  EXPECT_EQ(large.tileCount(), 8 * small.tileCount());
}

TEST(ActiveTiles, DeepInteriorAndAirNeedTheirNeighboursToo) {
  // A ball of radius 27 cells centred at (28, 28, 28) in 64^3 unit cells: tile (3, 3, 3) and
  // its neighbours (cells 16..39) lie within 11.5 sqrt(3) = 19.9 of the centre, deeper than 6,
  // so it is deep; the far corner tile and its neighbours (cells 48..63) are at least
  // 20.5 sqrt(3) - 27 = 8.5 outside, so air; a tile on the surface is active.
  const GridGeometry g = box(64, 1.0);
  const CellField phi = sphere(g, Vec3d(28, 28, 28), 27, 6);
  ActiveTiles tiles;
  tiles.build(phi, 5.0f, -6.0f);
  EXPECT_EQ(tiles.kind(3, 3, 3), ActiveTiles::Kind::Deep);
  EXPECT_EQ(tiles.kind(7, 7, 7), ActiveTiles::Kind::Air);
  EXPECT_EQ(tiles.kind(0, 3, 3), ActiveTiles::Kind::Active);
  EXPECT_GT(tiles.count(ActiveTiles::Kind::Deep), 0u);
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) {
        if (tiles.kind(i, j, k) == ActiveTiles::Kind::Active) continue;
        for (int d = 0; d < 27; ++d) {
          const int a = i + d % 3 - 1, b = j + (d / 3) % 3 - 1, c = k + d / 9 - 1;
          if (a < 0 || b < 0 || c < 0 || a > 7 || b > 7 || c > 7) continue;
          EXPECT_FALSE(tiles.kind(a, b, c) != tiles.kind(i, j, k) &&
                       tiles.kind(a, b, c) != ActiveTiles::Kind::Active)
              << "air next to deep at " << i << j << k;
        }
      }
}

TEST(ActiveTiles, ARowWalkVisitsEverySampleOnceAndHandsOverExactlyTheAirTilesStretches) {
  // 20^3 cells (tiles of 8, 8 and 4 along each axis, so a short last tile) with the liquid in
  // the low corner; walked on the cells and on the x faces, whose last face belongs to the last
  // tile: every sample is visited once, by the air callback exactly when its tile is air.
  const GridGeometry g = box(20, 1.0);
  const CellField phi = sphere(g, Vec3d(0, 0, 0), 5, 6);
  ActiveTiles tiles;
  tiles.build(phi, 3.0f, -6.0f);
  ASSERT_GT(tiles.count(ActiveTiles::Kind::Air), 0u);
  ASSERT_GT(tiles.nonAir().size(), 0u);
  for (const Vec3i& dims : {Vec3i(20, 20, 20), Vec3i(21, 20, 20)}) {
    Array3<int> visits(dims, 0), byAir(dims, 0);
    forEachSampleByTile(
        dims, &tiles,
        [&](int i0, int i1, int j, int k) {
          ASSERT_LT(i0, i1);
          for (int i = i0; i < i1; ++i) {
            ++visits(i, j, k);
            ++byAir(i, j, k);
          }
        },
        [&](int i, int j, int k) { ++visits(i, j, k); });
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          ASSERT_EQ(visits(i, j, k), 1) << i << " " << j << " " << k;
          const bool air = tiles.kind(tiles.tileOf(i, 0), tiles.tileOf(j, 1), tiles.tileOf(k, 2)) ==
                           ActiveTiles::Kind::Air;
          ASSERT_EQ(byAir(i, j, k), air ? 1 : 0) << i << " " << j << " " << k;
        }
    // Without tiles (the dense path) every sample goes to the per-sample callback.
    Array3<int> dense(dims, 0);
    forEachSampleByTile(
        dims, nullptr, [&](int, int, int, int) { FAIL() << "no air stretch without tiles"; },
        [&](int i, int j, int k) { ++dense(i, j, k); });
    EXPECT_EQ(*std::min_element(dense.values().begin(), dense.values().end()), 1);
    EXPECT_EQ(*std::max_element(dense.values().begin(), dense.values().end()), 1);
  }
}

TEST(ActiveTiles, ARowComesInAlternatingStretchesThatMergeNeighbouringTilesOfOneKind) {
  // The same 20^3 box: each row is cut into stretches that cover it in order, alternate between
  // air and the rest (two air tiles side by side come in one call), and start or end at a tile
  // border only where the kind changes. A row of only air tiles is one call.
  const GridGeometry g = box(20, 1.0);
  const CellField phi = sphere(g, Vec3d(0, 0, 0), 5, 6);
  ActiveTiles tiles;
  tiles.build(phi, 3.0f, -6.0f);
  int wholeAirRows = 0, mixedRows = 0;
  for (const int nx : {20, 21})
    for (int k = 0; k < 20; ++k)
      for (int j = 0; j < 20; ++j) {
        struct Stretch {
          int i0, i1;
          bool air;
        };
        std::vector<Stretch> calls;
        forEachStretchOfRow(
            &tiles, nx, j, k,
            [&](int i0, int i1) {
              calls.push_back({i0, i1, true});
            },
            [&](int i0, int i1) {
              calls.push_back({i0, i1, false});
            });
        ASSERT_FALSE(calls.empty());
        EXPECT_EQ(calls.front().i0, 0);
        EXPECT_EQ(calls.back().i1, nx);
        for (std::size_t c = 0; c < calls.size(); ++c) {
          ASSERT_LT(calls[c].i0, calls[c].i1);
          if (c > 0) {
            EXPECT_EQ(calls[c].i0, calls[c - 1].i1);
            EXPECT_NE(calls[c].air, calls[c - 1].air) << "row " << j << " " << k;
          }
          for (int i = calls[c].i0; i < calls[c].i1; ++i)
            ASSERT_EQ(tiles.kind(tiles.tileOf(i, 0), tiles.tileOf(j, 1), tiles.tileOf(k, 2)) ==
                          ActiveTiles::Kind::Air,
                      calls[c].air)
                << i << " " << j << " " << k;
        }
        bool anyAir = false, allAir = true;
        for (int ti = 0; ti < tiles.tiles().x(); ++ti) {
          const bool air =
              tiles.kind(ti, tiles.tileOf(j, 1), tiles.tileOf(k, 2)) == ActiveTiles::Kind::Air;
          anyAir = anyAir || air;
          allAir = allAir && air;
        }
        EXPECT_EQ(tiles.rowCrossesNonAir(j, k), !allAir);
        if (allAir) {
          EXPECT_EQ(calls.size(), 1u);
          ++wholeAirRows;
        } else if (anyAir) {
          ++mixedRows;
        }
      }
  EXPECT_GT(wholeAirRows, 0);
  EXPECT_GT(mixedRows, 0);
}

TEST(ActiveTiles, RejectsAFieldThatIsNotCellCentred) {
  ActiveTiles tiles;
  const Field3<float> nodes(box(8, 1.0), Location::Node, 0.0f);
  EXPECT_THROW(tiles.build(nodes, 1.0f, -1.0f), std::invalid_argument);
}

}  // namespace
}  // namespace nbflip
