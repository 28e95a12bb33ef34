#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "PressureFixture.h"

namespace nbflip::test {
namespace {

/// Exact open fraction of a face square for a planar phi(s, t) = p0 + gs s + gt t on [0,1]^2:
/// for each s the open length in t is a clamped linear function, integrated by the midpoint rule
/// (the integrand is continuous and piecewise linear, so 4000 points are accurate to ~1e-7).
double planarOpenFraction(double p0, double gs, double gt) {
  const int n = 4000;
  double sum = 0.0;
  for (int m = 0; m < n; ++m) {
    const double s = (m + 0.5) / n;
    const double c = p0 + gs * s;  // phi(s, t) = c + gt t > 0
    double len;
    if (gt == 0.0) {
      len = c > 0.0 ? 1.0 : 0.0;
    } else {
      const double t0 = -c / gt;
      len = gt > 0.0 ? 1.0 - std::clamp(t0, 0.0, 1.0) : std::clamp(t0, 0.0, 1.0);
    }
    sum += len;
  }
  return sum / n;
}

TEST(FaceFractions, HorizontalPlaneGivesExactFractions) {
  PressureScene s(Vec3i(6, 6, 6), 0.1, false);
  s.boundary.fill(Boundary::Open);
  const double y0 = 0.237;
  s.setSolid([&](const Vec3d& x) { return x.y() - y0; });
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i <= 6; ++i) {
        // A vertical face spanning y in [j h, (j+1) h]: open above y0.
        const double want = std::clamp(((j + 1) * 0.1 - y0) / 0.1, 0.0, 1.0);
        EXPECT_NEAR(s.open.face[0](i, j, k), want, 1e-6) << i << " " << j << " " << k;
        EXPECT_NEAR(s.open.face[2](k, j, i), want, 1e-6);
      }
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j <= 6; ++j)
      for (int i = 0; i < 6; ++i)
        EXPECT_EQ(s.open.face[1](i, j, k), j * 0.1 > y0 ? 1.0f : 0.0f);
  // Row j = 2 is 63% open (0.3 - 0.237 = 0.063 of 0.1), row 1 closed.
  EXPECT_NEAR(s.open.face[0](3, 2, 3), 0.63, 1e-6);
  EXPECT_EQ(s.open.face[0](3, 1, 3), 0.0f);
}

TEST(FaceFractions, TiltedPlaneMatchesExactArea) {
  PressureScene s(Vec3i(5, 5, 5), 0.2, false);
  s.boundary.fill(Boundary::Open);
  const Vec3d n = Vec3d(0.3, 0.8, -0.45).normalized();
  const double d = 0.47;
  s.setSolid([&](const Vec3d& x) { return n.dot(x) - d; });
  int partial = 0;
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3;
    const int c = (a + 2) % 3;
    const Vec3i dims = s.open[a].dims();
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          const Vec3d corner = s.g.node(i, j, k);
          const double p0 = n.dot(corner) - d;
          double want = planarOpenFraction(p0, n[b] * s.g.h, n[c] * s.g.h);
          if (want > 0.0 && want < 1.0) ++partial;
          if (want < 0.01) want = 0.0;  // the conditioning clamp
          EXPECT_NEAR(s.open[a](i, j, k), want, 2e-6) << a << ": " << i << " " << j << " " << k;
        }
  }
  EXPECT_GT(partial, 30);  // the plane really cuts many faces
}

TEST(FaceFractions, TinyOpenSliversAreClosed) {
  PressureScene s(Vec3i(4, 4, 4), 1.0, false);
  s.boundary.fill(Boundary::Open);
  // Open only a 0.5% strip at the top of row j = 1 of the vertical faces.
  s.setSolid([](const Vec3d& x) { return x.y() - 1.995; });
  EXPECT_EQ(s.open.face[0](2, 1, 2), 0.0f);
  EXPECT_EQ(s.open.face[0](2, 2, 2), 1.0f);
}

TEST(FaceFractions, FullySolidAndFullyOpenWithWalls) {
  PressureScene s(Vec3i(4, 3, 5), 0.25, true);  // walls but y+
  s.setSolid([](const Vec3d&) { return -1.0; });
  for (int a = 0; a < 3; ++a)
    for (std::size_t n = 0; n < s.open[a].size(); ++n)
      EXPECT_EQ(s.open[a][n], 0.0f);

  s.setSolid([](const Vec3d&) { return 1.0; });
  for (int a = 0; a < 3; ++a) {
    const Vec3i dims = s.open[a].dims();
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          const int idx = Vec3i(i, j, k)[a];
          const bool onWall = idx == 0 || (idx == s.g.cells[a] && !(a == 1));
          EXPECT_EQ(s.open[a](i, j, k), onWall ? 0.0f : 1.0f) << a << ": " << i << j << k;
        }
  }
}

TEST(FaceFractions, RejectsFieldThatIsNotOnNodes) {
  PressureScene s(Vec3i(2, 2, 2), 1.0, false);
  const CellField cells = makeCellField(s.g, 1.0f);
  EXPECT_THROW(computeFaceOpenFractions(cells, s.boundary, s.open), std::runtime_error);
}

}  // namespace
}  // namespace nbflip::test
