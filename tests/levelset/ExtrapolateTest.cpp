#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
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

TEST(Extrapolate, AKnownBoundaryValueEntersTheMeanButStartsNoRing) {
  // A wall of known boundary values (x = 0) and one liquid value at (3, 2, 2) in a 6^3 box: the
  // rings grow from the liquid value alone, and a sample they reach next to the wall averages
  // the wall in. Without the distinction the wall's whole plane would start a ring (x = 1).
  CellField f = makeCellField(cubeGrid(6, 1.0), -99.0f);
  CellFlags valid(f.geometry(), Location::CellCenter, 0);
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 6; ++j) {
      f(0, j, k) = 0.0f;
      valid(0, j, k) = kKnownBoundary;
    }
  f(3, 2, 2) = 6.0f;
  valid(3, 2, 2) = 1;
  extrapolate(f, valid, 2);
  EXPECT_EQ(valid(1, 0, 0), 0);  // next to the wall, far from the liquid: not reached
  EXPECT_EQ(f(1, 0, 0), -99.0f);
  EXPECT_EQ(valid(0, 2, 2), kKnownBoundary);  // the wall keeps its mark and value
  EXPECT_EQ(f(0, 2, 2), 0.0f);
  EXPECT_EQ(valid(2, 2, 2), 1);  // ring 1 from the liquid value
  EXPECT_FLOAT_EQ(f(2, 2, 2), 6.0f);
  EXPECT_EQ(valid(1, 2, 2), 1);  // ring 2: the mean of the ring-1 sample and the wall
  EXPECT_FLOAT_EQ(f(1, 2, 2), 3.0f);
  EXPECT_EQ(valid(1, 3, 2), 0);  // three steps from the liquid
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

TEST(Extrapolate, MatchesABruteForceRingByRingReferenceOnScatteredMasks) {
  // The first ring is found only within each row's reach of valid samples; a plain scan of
  // every sample for "invalid with a valid face neighbour", then ring-by-ring means, must give
  // the same values bit for bit. Masks: scattered blobs, whole wall planes (as the pressure
  // solve marks them) and single samples at the grid's corners and edges; 1 and 2 threads.
  GridGeometry g = cubeGrid(1, 1.0);
  std::uint32_t seed = 12345;
  const auto next = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return seed >> 8;
  };
  for (int variant = 0; variant < 24; ++variant) {
    // Rows of 23 samples, and short rows (1 to 4) where the end tests cover the whole row.
    const Vec3i sizes[4] = {Vec3i(23, 17, 11), Vec3i(1, 6, 5), Vec3i(3, 5, 4), Vec3i(4, 7, 3)};
    g.cells = sizes[variant / 6];
    CellField f = makeCellField(g, 0.0f);
    CellFlags valid(g, Location::CellCenter, 0);
    const Vec3i n = g.cells;
    for (int b = 0; b < 3 + variant % 6; ++b) {
      const Vec3i c(next() % n.x(), next() % n.y(), next() % n.z());
      const int r = static_cast<int>(next() % 3);
      for (int k = std::max(0, c.z() - r); k <= std::min(n.z() - 1, c.z() + r); ++k)
        for (int j = std::max(0, c.y() - r); j <= std::min(n.y() - 1, c.y() + r); ++j)
          for (int i = std::max(0, c.x() - r); i <= std::min(n.x() - 1, c.x() + r); ++i)
            valid(i, j, k) = (next() % 4) != 0;
    }
    if (variant % 2 == 1)  // wall planes at both x ends (every row's ends) and the far z side
      for (int k = 0; k < n.z(); ++k)
        for (int j = 0; j < n.y(); ++j) {
          valid(0, j, k) = 1;
          valid(n.x() - 1, j, k) = variant % 6 == 3 ? 0 : 1;
          valid((j * 7) % n.x(), j, n.z() - 1) = 1;
        }
    if (variant % 6 == 4 &&
        n.x() >= 3)  // samples next to the row ends, which sit between the end tests and a span
      for (int k = 0; k < n.z(); k += 2) {
        valid(1, k % n.y(), k) = 1;
        valid(n.x() - 2, (k + 3) % n.y(), k) = 1;
        valid(2, (k + 5) % n.y(), k) = 1;
      }
    valid(n.x() - 1, n.y() - 1, 0) = 1;
    valid(0, n.y() - 1, n.z() - 1) = 1;
    for (std::size_t c = 0; c < f.size(); ++c)
      f[c] = valid[c] ? static_cast<float>(next() % 1000) * 0.01f : -1.0f;

    // The reference: every ring from a full scan, each value the mean of valid neighbours.
    CellField want = f;
    CellFlags wantValid = valid;
    const int layers = 4;
    for (int layer = 0; layer < layers; ++layer) {
      CellField before = want;
      CellFlags validBefore = wantValid;
      for (int k = 0; k < n.z(); ++k)
        for (int j = 0; j < n.y(); ++j)
          for (int i = 0; i < n.x(); ++i) {
            if (validBefore(i, j, k)) continue;
            double sum = 0.0;
            int count = 0;
            const int d[6][3] = {{-1, 0, 0}, {1, 0, 0},  {0, -1, 0},
                                 {0, 1, 0},  {0, 0, -1}, {0, 0, 1}};
            for (const auto& o : d) {
              const int a = i + o[0], b = j + o[1], c = k + o[2];
              if (a < 0 || b < 0 || c < 0 || a >= n.x() || b >= n.y() || c >= n.z()) continue;
              if (!validBefore(a, b, c)) continue;
              sum += before(a, b, c);
              ++count;
            }
            if (count == 0) continue;
            want(i, j, k) = static_cast<float>(sum / count);
            wantValid(i, j, k) = 1;
          }
    }
    for (int threads : {1, 2}) {
      CellField got = f;
      CellFlags gotValid = valid;
      withThreads(threads, [&] { extrapolate(got, gotValid, layers); });
      EXPECT_EQ(got.array().values(), want.array().values()) << variant << ", " << threads;
      EXPECT_EQ(gotValid.array().values(), wantValid.array().values())
          << variant << ", " << threads;
    }
  }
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
