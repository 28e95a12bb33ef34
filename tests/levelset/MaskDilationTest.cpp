#include "solver/levelset/MaskDilation.h"

#include <gtest/gtest.h>

#include <random>

namespace nbflip {
namespace {

// Brute force: set wherever a set sample lies in the (2r+1)^3 box around.
Array3<unsigned char> boxDilated(const Array3<unsigned char>& m, int r) {
  Array3<unsigned char> out(m.dims(), 0);
  for (int k = 0; k < m.nz(); ++k)
    for (int j = 0; j < m.ny(); ++j)
      for (int i = 0; i < m.nx(); ++i)
        for (int c = -r; c <= r; ++c)
          for (int b = -r; b <= r; ++b)
            for (int a = -r; a <= r; ++a)
              if (m.inBounds(i + a, j + b, k + c) && m(i + a, j + b, k + c)) out(i, j, k) = 1;
  return out;
}

TEST(MaskDilation, MatchesBruteForceOnRandomMasks) {
  std::mt19937 rng(3);  // raw mt19937 output is the same on every platform
  for (int trial = 0; trial < 30; ++trial) {
    const Vec3i n(1 + rng() % 10, 1 + rng() % 10, 1 + rng() % 10);
    const int r = 1 + static_cast<int>(rng() % 3);
    Array3<unsigned char> m(n, 0);
    for (std::size_t s = 0; s < m.size(); ++s)
      m[s] = rng() % 23 == 0;
    const Array3<unsigned char> expected = boxDilated(m, r);
    dilateBox(m, r);
    ASSERT_EQ(m.values(), expected.values()) << "trial " << trial;
  }
}

TEST(MaskDilation, SingleSampleGrowsToABox) {
  Array3<unsigned char> m(Vec3i(9, 9, 9), 0);
  m(4, 4, 4) = 1;
  dilateBox(m, 2);
  int set = 0;
  for (std::size_t s = 0; s < m.size(); ++s)
    set += m[s];
  EXPECT_EQ(set, 5 * 5 * 5);
  EXPECT_EQ(m(2, 6, 2), 1);
  EXPECT_EQ(m(1, 4, 4), 0);
}

}  // namespace
}  // namespace nbflip
