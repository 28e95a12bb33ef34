#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "LevelSetTestUtil.h"
#include "solver/grid/MacStencil.h"
#include "solver/levelset/Advection.h"

namespace nbflip {
namespace {

using testing::cubeGrid;
using testing::withThreads;

template <class F>
void setField(Field3<float>& f, const F& value) {
  for (int k = 0; k < f.dims().z(); ++k)
    for (int j = 0; j < f.dims().y(); ++j)
      for (int i = 0; i < f.dims().x(); ++i)
        f(i, j, k) = static_cast<float>(value(f.position(i, j, k)));
}

MacGrid constantVelocity(const GridGeometry& g, const Vec3d& u) {
  MacGrid vel(g);
  for (int a = 0; a < 3; ++a)
    vel[a].fill(static_cast<float>(u[a]));
  return vel;
}

bool interiorSample(const Field3<float>& f, const Vec3d& world) {
  const Vec3d q = f.toSampleSpace(world);
  for (int a = 0; a < 3; ++a)
    if (q[a] < 0.0 || q[a] > f.dims()[a] - 1) return false;
  return true;
}

double linear(const Vec3d& x) {
  return 1.0 + 2.0 * x.x() - x.y() + 0.5 * x.z();
}

TEST(Advection, LinearScalarByConstantVelocityIsExact) {
  const GridGeometry g = cubeGrid(16, 0.1);
  const Vec3d u(0.3, -0.2, 0.1);
  const double dt = 0.25;
  const MacGrid vel = constantVelocity(g, u);
  CellField src = makeCellField(g), dst = makeCellField(g);
  setField(src, linear);
  advectScalar(src, vel, dt, dst);
  int checked = 0;
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i) {
        const Vec3d from = dst.position(i, j, k) - dt * u;
        if (!interiorSample(src, from)) continue;
        EXPECT_NEAR(dst(i, j, k), linear(from), 2e-6) << i << " " << j << " " << k;
        ++checked;
      }
  EXPECT_GT(checked, 3000);
}

TEST(Advection, ARegionAdvectsInsideAndCopiesOutside) {
  // Region: x < 0.8 (phi = x - 0.8 below maxPhi = 0). Inside, the same values as a full
  // advection; outside, src untouched.
  const GridGeometry g = cubeGrid(16, 0.1);
  const MacGrid vel = constantVelocity(g, Vec3d(0.3, -0.2, 0.1));
  CellField src = makeCellField(g), full = makeCellField(g), part = makeCellField(g);
  CellField regionPhi = makeCellField(g);
  setField(src, linear);
  setField(regionPhi, [](const Vec3d& x) { return x.x() - 0.8; });
  advectScalar(src, vel, 0.25, full);
  const AdvectionRegion region{regionPhi, 0.0f};
  advectScalar(src, vel, 0.25, part, &region);
  int inside = 0, outside = 0;
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i) {
        if (src.position(i, j, k).x() < 0.8) {
          EXPECT_EQ(part(i, j, k), full(i, j, k));
          ++inside;
        } else {
          EXPECT_EQ(part(i, j, k), src(i, j, k));
          ++outside;
        }
      }
  EXPECT_EQ(inside, 8 * 256);
  EXPECT_EQ(outside, 8 * 256);
}

TEST(Advection, AirTilesGiveTheSameAsTheRegionTestAlone) {
  // A drop's level set in a 40^3 grid (tiles of 8^3, the last axis tile cut short on none, the
  // far faces in the last tile) and a swirling velocity: with tiles built from the region's phi,
  // the scalar and every velocity component must match the per-sample region test bit for bit,
  // on 1 and 2 threads, while some tiles really are air.
  const GridGeometry g = cubeGrid(40, 0.025);
  CellField phi = makeCellField(g), src = makeCellField(g);
  setField(phi, [](const Vec3d& x) {
    return std::clamp((x - Vec3d(0.3, 0.35, 0.3)).norm() - 0.2, -0.15, 0.15);
  });
  setField(src, linear);
  MacGrid vel(g);
  for (int a = 0; a < 3; ++a)
    setField(vel[a], [a](const Vec3d& x) { return std::sin(3.0 * x[(a + 1) % 3]) - x[a]; });
  const float maxPhi = 0.125f;
  ActiveTiles tiles;
  tiles.build(phi, maxPhi, -0.15f);
  ASSERT_GT(tiles.count(ActiveTiles::Kind::Air), 0u);
  ASSERT_GT(tiles.nonAir().size(), 0u);
  const AdvectionRegion plain{phi, maxPhi}, tiled{phi, maxPhi, &tiles};
  for (int threads : {1, 2})
    withThreads(threads, [&] {
      CellField a = makeCellField(g), b = makeCellField(g);
      advectScalar(src, vel, 0.02, a, &plain);
      advectScalar(src, vel, 0.02, b, &tiled);
      EXPECT_EQ(a.array().values(), b.array().values()) << threads << " threads";
      MacGrid ua(g), ub(g);
      advectVelocity(vel, vel, 0.02, ua, &plain);
      advectVelocity(vel, vel, 0.02, ub, &tiled);
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(ua[c].array().values(), ub[c].array().values()) << "component " << c;
    });
}

TEST(Advection, AFaceIsInTheRegionByTheMeanOfItsTwoCellsPhi) {
  // Each velocity component's face samples: traced (the full advection's value) exactly where
  // the mean of the region phi of the face's two cells (one at a domain side) is below maxPhi,
  // src elsewhere. phi is a ball's distance off the grid's centre, so a face read from the wrong
  // rows or axis, or the sides read unclamped, changes which faces are traced.
  const GridGeometry g = cubeGrid(20, 0.05);
  CellField phi = makeCellField(g);
  setField(phi, [](const Vec3d& x) { return (x - Vec3d(0.42, 0.37, 0.61)).norm() - 0.45; });
  MacGrid vel(g);
  for (int a = 0; a < 3; ++a)
    setField(vel[a], [a](const Vec3d& x) { return std::sin(3.0 * x[(a + 1) % 3]) - x[a]; });
  const float maxPhi = 0.0f;
  const AdvectionRegion region{phi, maxPhi};
  MacGrid full(g), part(g);
  advectVelocity(vel, vel, 0.03, full);
  advectVelocity(vel, vel, 0.03, part, &region);
  for (int c = 0; c < 3; ++c) {
    const Vec3i n = vel[c].dims();
    int traced = 0, copied = 0, sidesTraced = 0;
    for (int k = 0; k < n.z(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          const bool in = cellFieldAtFace(phi, c, i, j, k) < maxPhi;
          const float want = in ? full[c](i, j, k) : vel[c](i, j, k);
          ASSERT_EQ(part[c](i, j, k), want)
              << "component " << c << " at " << i << " " << j << " " << k;
          (in ? traced : copied) += 1;
          const int along = Vec3i(i, j, k)[c];
          if (in && (along == 0 || along == n[c] - 1)) ++sidesTraced;
        }
    EXPECT_GT(traced, 1000) << "component " << c;
    EXPECT_GT(copied, 1000) << "component " << c;
    EXPECT_GT(sidesTraced, 50) << "component " << c;
  }
}

TEST(Advection, VelocityComponentsAdvectAtTheirOwnFaces) {
  const GridGeometry g = cubeGrid(12, 0.1);
  const Vec3d u(-0.25, 0.15, 0.3);
  const double dt = 0.2;
  const MacGrid vel = constantVelocity(g, u);
  MacGrid src(g), dst;
  for (int a = 0; a < 3; ++a)
    setField(src[a], [a](const Vec3d& x) { return linear(x) + a * x.y(); });
  advectVelocity(src, vel, dt, dst);
  for (int a = 0; a < 3; ++a) {
    ASSERT_EQ(dst[a].location(), faceLocation(a));
    for (int k = 0; k < dst[a].dims().z(); ++k)
      for (int j = 0; j < dst[a].dims().y(); ++j)
        for (int i = 0; i < dst[a].dims().x(); ++i) {
          const Vec3d from = dst[a].position(i, j, k) - dt * u;
          if (!interiorSample(src[a], from)) continue;
          EXPECT_NEAR(dst[a](i, j, k), linear(from) + a * from.y(), 2e-6);
        }
  }
}

// Rigid rotation about the z axis through c: trilinear interpolation of a linear field is exact,
// so what remains is the RK3 truncation error, O(dt^3) globally.
double rotationError(int steps) {
  const GridGeometry g = cubeGrid(20, 0.1);
  const Vec3d c(1.0, 1.0, 1.0);
  const double omega = 1.3;
  MacGrid vel(g);
  setField(vel.u(), [&](const Vec3d& x) { return -omega * (x.y() - c.y()); });
  setField(vel.v(), [&](const Vec3d& x) { return omega * (x.x() - c.x()); });
  const double quarter = 0.5 * std::numbers::pi / omega;
  const Vec3d start = c + Vec3d(0.6, 0.0, 0.05);
  Vec3d x = start;
  for (int s = 0; s < steps; ++s)
    x = backtrace(vel, x, quarter / steps);
  // Tracing back a quarter turn of a counter-clockwise rotation ends a quarter turn clockwise.
  const Vec3d expected = c + Vec3d(0.0, -0.6, 0.05);
  return (x - expected).norm() / g.h;
}

TEST(Advection, RotationBacktraceIsThirdOrder) {
  const double e8 = rotationError(8), e16 = rotationError(16), e32 = rotationError(32);
  EXPECT_LT(e16, 1e-3);
  EXPECT_GT(e8 / e16, 6.0);
  EXPECT_LT(e8 / e16, 10.0);
  EXPECT_GT(e16 / e32, 6.0);
  EXPECT_LT(e16 / e32, 10.0);
  RecordProperty("error_over_h_8_16_32",
                 std::to_string(e8) + " " + std::to_string(e16) + " " + std::to_string(e32));
}

TEST(Advection, SameResultOnOneAndTwoThreads) {
  const GridGeometry g = cubeGrid(20, 0.05);
  MacGrid vel(g);
  setField(vel.u(), [](const Vec3d& x) { return std::sin(4 * x.y()); });
  setField(vel.v(), [](const Vec3d& x) { return std::cos(3 * x.z()) - x.x(); });
  setField(vel.w(), [](const Vec3d& x) { return x.x() * x.y(); });
  CellField src = makeCellField(g);
  setField(src, [](const Vec3d& x) { return std::sin(5 * x.x()) * x.z(); });
  CellField one, two;
  withThreads(1, [&] { advectScalar(src, vel, 0.07, one); });
  withThreads(2, [&] { advectScalar(src, vel, 0.07, two); });
  EXPECT_EQ(one.array().values(), two.array().values());
}

MacGrid swirl(const GridGeometry& g) {
  MacGrid vel(g);
  setField(vel.u(), [](const Vec3d& x) { return 3.0 * std::sin(4 * x.y()); });
  setField(vel.v(), [](const Vec3d& x) { return 2.0 * std::cos(3 * x.z()) - x.x(); });
  setField(vel.w(), [](const Vec3d& x) { return 4.0 * x.x() * x.y() - 1.0; });
  return vel;
}

TEST(Advection, BatchedPointTracesAreThoseOfTheScalarBacktraceBitForBit) {
  // 8 points per batch: counts that fill none, one and several batches, some partly; points
  // inside, on the border and outside the grid (clamped stencils).
  const GridGeometry g = cubeGrid(20, 0.05);
  const MacGrid vel = swirl(g);
  for (const std::size_t n : {std::size_t(1), std::size_t(8), std::size_t(13), std::size_t(101)}) {
    std::vector<Vec3f> points(n);
    for (std::size_t p = 0; p < n; ++p)
      points[p] = Vec3f(-0.1f + 0.013f * p, 0.5f + 0.3f * std::sin(float(p)),
                        p % 5 == 0 ? 1.2f : 0.009f * p);
    std::vector<Vec3f> expected(n);
    for (std::size_t p = 0; p < n; ++p)
      expected[p] = backtrace(vel, points[p].cast<double>(), -0.03).cast<float>();
    withThreads(2, [&] { tracePoints(vel, 0.03, points); });
    for (std::size_t p = 0; p < n; ++p)
      for (int a = 0; a < 3; ++a)
        EXPECT_EQ(points[p][a], expected[p][a]) << "point " << p << " of " << n << " axis " << a;
  }
}

TEST(Advection, APointTraceStartsFromTheVelocitiesGivenForItsFirstPoints) {
  // Particles::sampledVelocity: the velocity at the first m points as MacStencil::sample gives it
  // (what G2P leaves) makes the same trace to the bit; the points past m, and batches that
  // straddle m, sample their own. A given start velocity is really used: a wrong one moves the
  // point.
  const GridGeometry g = cubeGrid(20, 0.05);
  const MacGrid vel = swirl(g);
  const MacLayout layout(g);
  const std::size_t n = 29;
  std::vector<Vec3f> start(n);
  for (std::size_t p = 0; p < n; ++p)
    start[p] = Vec3f(0.03f + 0.031f * p, 0.5f + 0.3f * std::sin(float(p)), 0.02f * p);
  std::vector<Vec3f> sampled(n);
  for (std::size_t p = 0; p < n; ++p)
    sampled[p] = MacStencil(layout, start[p].cast<double>()).sample(layout, vel).cast<float>();
  std::vector<Vec3f> expected = start;
  tracePoints(vel, 0.03, expected);
  for (const std::size_t m : {std::size_t(0), std::size_t(8), std::size_t(13), n}) {
    std::vector<Vec3f> given(sampled.begin(), sampled.begin() + m);
    std::vector<Vec3f> points = start;
    withThreads(2, [&] { tracePoints(vel, 0.03, points, &given); });
    for (std::size_t p = 0; p < n; ++p)
      for (int a = 0; a < 3; ++a)
        EXPECT_EQ(points[p][a], expected[p][a]) << "point " << p << " of " << m << " given";
  }
  std::vector<Vec3f> wrong(n, Vec3f(1.0f, 0.0f, 0.0f));
  std::vector<Vec3f> points = start;
  tracePoints(vel, 0.03, points, &wrong);
  EXPECT_NE(points[3], expected[3]);
  wrong.resize(n + 1);
  EXPECT_THROW(tracePoints(vel, 0.03, points, &wrong), std::runtime_error);
}

TEST(Advection, AGridSampleIsTheMidpointTraceOfTheFieldThroughTheVelocity) {
  // advectScalar against the formula, src(x - dt u(x - dt/2 u(x))), evaluated through the
  // public interpolation (the first velocity sample is taken on the sample's own stencil,
  // equal to the interpolated one up to round-off).
  const GridGeometry g = cubeGrid(20, 0.05);
  const MacGrid vel = swirl(g);
  CellField src = makeCellField(g);
  setField(src, [](const Vec3d& x) { return std::sin(5 * x.x()) * x.z() + x.y(); });
  CellField out;
  const double dt = 0.02;
  advectScalar(src, vel, dt, out);
  double worst = 0.0;
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j)
      for (int i = 0; i < 20; ++i) {
        const Vec3d x = src.position(i, j, k);
        const Vec3d mid = x - 0.5 * dt * vel.velocity(x);
        const double expected = src.interpolate(x - dt * vel.velocity(mid));
        worst = std::max(worst, std::abs(out(i, j, k) - expected));
      }
  EXPECT_LT(worst, 1e-5);
}

TEST(Advection, RejectsBadInput) {
  const GridGeometry g = cubeGrid(4, 0.25);
  const MacGrid vel(g);
  CellField f = makeCellField(g), out;
  EXPECT_THROW(advectScalar(f, vel, std::nan(""), out), std::runtime_error);
  EXPECT_THROW(advectScalar(f, vel, 0.1, f), std::runtime_error);
}

}  // namespace
}  // namespace nbflip
