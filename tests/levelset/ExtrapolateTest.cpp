#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <tuple>

#include "LevelSetTestUtil.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

using testing::cubeGrid;
using testing::withThreads;

TEST(Extrapolate, LinearAcrossTheFrontIsReproducedLayerByLayer) {
  GridGeometry g = cubeGrid(1, 0.1);
  g.cells = Vec3i(10, 4, 5);
  CellField f = makeCellField(g, -99.0f);
  CellFlags valid(g, Location::CellCenter, 0);
  auto linear = [](int j, int k) { return 2.0f + 3.0f * j - 0.5f * k; };
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i <= 4; ++i) {
        f(i, j, k) = linear(j, k);
        valid(i, j, k) = 1;
      }
  extrapolate(f, valid, 1);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 4; ++j) {
      EXPECT_FLOAT_EQ(f(5, j, k), linear(j, k));
      EXPECT_EQ(valid(5, j, k), 1);
      EXPECT_EQ(valid(6, j, k), 0);
      EXPECT_EQ(f(6, j, k), -99.0f);
    }
  extrapolate(f, valid, 3);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 4; ++j) {
      for (int i = 6; i <= 8; ++i)
        EXPECT_FLOAT_EQ(f(i, j, k), linear(j, k));
      EXPECT_EQ(valid(9, j, k), 0);
    }
}

TEST(Extrapolate, NewValueIsTheMeanOfValidNeighbours) {
  CellField f = makeCellField(cubeGrid(3, 1.0), 0.0f);
  CellFlags valid(f.geometry(), Location::CellCenter, 0);
  f(0, 0, 0) = 1.0f;
  f(2, 0, 0) = 4.0f;
  valid(0, 0, 0) = valid(2, 0, 0) = 1;
  extrapolate(f, valid, 1);
  EXPECT_FLOAT_EQ(f(1, 0, 0), 2.5f);  // both neighbours valid
  EXPECT_FLOAT_EQ(f(0, 1, 0), 1.0f);
  EXPECT_FLOAT_EQ(f(2, 0, 1), 4.0f);
  EXPECT_EQ(valid(1, 1, 0), 0);  // two steps away
}

TEST(Extrapolate, RingsGrowAsL1Balls) {
  CellField f = makeCellField(cubeGrid(9, 1.0), 0.0f);
  CellFlags valid(f.geometry(), Location::CellCenter, 0);
  f(4, 4, 4) = 5.0f;
  valid(4, 4, 4) = 1;
  extrapolate(f, valid, 2);
  int filled = 0;
  for (std::size_t n = 0; n < f.size(); ++n) {
    filled += valid[n];
    if (valid[n]) {
      EXPECT_EQ(f[n], 5.0f);
    }
  }
  EXPECT_EQ(filled, 1 + 6 + 18);  // |di|+|dj|+|dk| <= 2
}

TEST(Extrapolate, MacComponentsUseTheirOwnMasks) {
  GridGeometry g = cubeGrid(4, 0.5);
  MacGrid vel(g, 0.0f);
  FaceMask valid(g, 0);
  vel.u()(0, 1, 1) = 1.0f;
  valid[0](0, 1, 1) = 1;
  vel.w()(3, 3, 4) = -2.0f;
  valid[2](3, 3, 4) = 1;
  extrapolate(vel, valid, 1);
  EXPECT_EQ(vel.u()(1, 1, 1), 1.0f);
  EXPECT_EQ(valid[0](0, 2, 1), 1);
  EXPECT_EQ(vel.w()(3, 3, 3), -2.0f);
  EXPECT_EQ(valid[1](0, 0, 0), 0);  // nothing valid on y-faces: nothing to extend
  EXPECT_EQ(vel.v()(0, 0, 0), 0.0f);
}

TEST(Extrapolate, SameResultOnOneAndTwoThreads) {
  GridGeometry g = cubeGrid(24, 0.1);
  CellField f = makeCellField(g);
  CellFlags valid(g, Location::CellCenter, 0);
  for (int k = 0; k < 24; ++k)
    for (int j = 0; j < 24; ++j)
      for (int i = 0; i < 24; ++i) {
        f(i, j, k) = static_cast<float>(std::sin(0.7 * i) + 0.3 * j * k);
        valid(i, j, k) = (i - 12) * (i - 12) + (j - 10) * (j - 10) + (k - 13) * (k - 13) < 40;
      }
  CellField f1 = f, f2 = f;
  CellFlags v1 = valid, v2 = valid;
  withThreads(1, [&] { extrapolate(f1, v1, 5); });
  withThreads(2, [&] { extrapolate(f2, v2, 5); });
  EXPECT_EQ(f1.array().values(), f2.array().values());
  EXPECT_EQ(v1.array().values(), v2.array().values());
}

TEST(Extrapolate, AReusedWorkspaceGivesTheSameAsAFreshOne) {
  // One workspace across calls on grids of different sizes and masks (as the solver's MAC
  // components are): every call must match a call with fresh memory, bit for bit, on 1 and 2
  // threads, so nothing of an earlier call leaks into a later one.
  auto scene = [](int n, int seed, CellField& f, CellFlags& valid) {
    GridGeometry g = cubeGrid(n, 0.1);
    f = makeCellField(g);
    valid = CellFlags(g, Location::CellCenter, 0);
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          f(i, j, k) = static_cast<float>(std::sin(0.7 * i + seed) + 0.3 * j * k);
          valid(i, j, k) = (i - n / 2) * (i - n / 2) + (j - seed) * (j - seed) +
                               (k - n / 2 - 1) * (k - n / 2 - 1) <
                           30 + 5 * seed;
        }
  };
  for (int threads : {1, 2})
    withThreads(threads, [&] {
      LevelSetWorkspace workspace;
      for (auto [n, seed, layers] : {std::tuple{20, 3, 4}, {24, 7, 6}, {16, 2, 3}, {24, 9, 5}}) {
        CellField f, fresh;
        CellFlags valid, freshValid;
        scene(n, seed, f, valid);
        fresh = f;
        freshValid = valid;
        extrapolate(f, valid, layers, workspace);
        extrapolate(fresh, freshValid, layers);
        EXPECT_EQ(f.array().values(), fresh.array().values()) << n << " cells, " << threads;
        EXPECT_EQ(valid.array().values(), freshValid.array().values());
      }
    });
}

TEST(Extrapolate, RejectsBadInput) {
  CellField f = makeCellField(cubeGrid(4, 1.0));
  CellFlags small(cubeGrid(3, 1.0), Location::CellCenter, 0);
  EXPECT_THROW(extrapolate(f, small, 1), std::runtime_error);
  CellFlags valid(f.geometry(), Location::CellCenter, 0);
  EXPECT_THROW(extrapolate(f, valid, -1), std::runtime_error);
}

}  // namespace
}  // namespace nbflip
