#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "PressureFixture.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip::test {
namespace {

struct Projected {
  PressureResult result;
  CellField pressure;
  FaceMask valid;
  MacGrid before;
};

Projected project(PressureScene& s) {
  Projected out;
  out.before = s.velocity;
  out.result = projectPressure(s.velocity, s.input(), out.pressure, out.valid);
  return out;
}

/// max over unknowns of |divergence after|, and the 2-norm of the divergence before.
struct DivergenceReport {
  double maxAfter = 0.0;
  double normBefore = 0.0;
  std::size_t cells = 0;
};

DivergenceReport divergenceOnUnknowns(const PressureScene& s, const Projected& p) {
  const PoissonSystem sys = assemblePoisson(p.before, s.input());
  DivergenceReport d;
  for (const std::int32_t c : sys.cellOfUnknown) {
    const int i = c % s.g.cells.x();
    const int j = (c / s.g.cells.x()) % s.g.cells.y();
    const int k = c / (s.g.cells.x() * s.g.cells.y());
    d.maxAfter = std::max(d.maxAfter, std::fabs(s.divergence(s.velocity, i, j, k)));
    d.normBefore += std::pow(s.divergence(p.before, i, j, k), 2);
    ++d.cells;
  }
  d.normBefore = std::sqrt(d.normBefore);
  return d;
}

/// The PCG stops at ||r||_2 <= tol ||b||_2 with r = b - A p = -(divergence after) and b =
/// -(divergence before), so max |div after| <= ||div after||_2 <= tol ||div before||_2. On top
/// comes the float storage of the velocity: each of 6 faces rounds to 2^-24 |u|, divided by h.
double divergenceBound(const PressureScene& s, const DivergenceReport& d, double maxSpeed) {
  const double storage = 6.0 * std::numeric_limits<float>::epsilon() * maxSpeed / s.g.h;
  return s.settings.tolerance * d.normBefore + storage;
}

struct HydrostaticErrors {
  double worstRelative = 0.0;  ///< max |p - rho g (d - y)| / (rho g (d - y)) over unknowns
  double maxSpeed = 0.0;       ///< max |u| over the faces the projection made valid
};

/// Compares with p = rho g (depth - y) on every unknown (2% each, as gtest failures) and checks
/// p = 0 on every other cell.
HydrostaticErrors hydrostaticErrors(const PressureScene& s, const Projected& p, double depth) {
  const PoissonSystem sys = assemblePoisson(p.before, s.input());
  HydrostaticErrors e;
  for (int k = 0; k < s.g.cells.z(); ++k)
    for (int j = 0; j < s.g.cells.y(); ++j)
      for (int i = 0; i < s.g.cells.x(); ++i) {
        if (sys.unknownOfCell[s.phi.index(i, j, k)] < 0) {
          EXPECT_EQ(p.pressure(i, j, k), 0.0f);
          continue;
        }
        const double want = s.density * kGravity * (depth - s.g.cellCenter(i, j, k).y());
        EXPECT_NEAR(p.pressure(i, j, k), want, 0.02 * want) << i << " " << j << " " << k;
        e.worstRelative = std::max(e.worstRelative, std::fabs(p.pressure(i, j, k) - want) / want);
      }
  for (int a = 0; a < 3; ++a)
    for (std::size_t n = 0; n < s.velocity[a].size(); ++n)
      if (p.valid[a][n]) e.maxSpeed = std::max(e.maxSpeed, double(std::fabs(s.velocity[a][n])));
  return e;
}

constexpr double kTankDepth = 0.5 + 0.2 / 16;  // surface 0.7 cells above the top liquid centre

/// 8 x 16 x 8 cells of h = 1/16 m, walls but the top, still water kTankDepth deep. Tight
/// tolerance: the gravity step's velocity is g dt ~ 0.1 m/s and the checks are 1e-6 m/s, so the
/// solver error must sit well under 1e-5 of the input; floats carry 6e-9 m/s of it.
PressureScene stillTank() {
  PressureScene s(Vec3i(8, 16, 8), 1.0 / 16, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - kTankDepth; });
  s.settings.tolerance = 1e-10;
  return s;
}

TEST(Projection, HydrostaticTankHasRhoGDepthPressureAndNoVelocity) {
  // After one gravity step; ghost fluid reproduces a linear pressure exactly, so the answer is
  // p = rho g (d - y).
  PressureScene s = stillTank();
  s.applyGravityStep();
  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  EXPECT_EQ(p.result.unknowns, 8u * 8u * 8u);
  const HydrostaticErrors e = hydrostaticErrors(s, p, kTankDepth);
  // Bottom centre: 1000 * 9.81 * (0.5125 - 0.03125) = 4721.0625 Pa.
  EXPECT_NEAR(p.pressure(3, 0, 3), 4721.0625, 0.01);
  EXPECT_LT(e.worstRelative, 1e-5);
  EXPECT_LT(e.maxSpeed, 1e-6);
}

TEST(Projection, StartingFromTheLastPressureNeedsFewerIterationsForTheSameAnswer) {
  // The still tank after a gravity step, solved from zero and then again from that answer (as
  // the solver starts each substep from the last one's pressure): the answer, stored in float,
  // is off by its rounding only, so the second solve needs at most one iteration for the same,
  // hydrostatic, pressure. A guess that is off (half the pressure) still converges to it, in no
  // more iterations than from zero.
  PressureScene s = stillTank();
  s.settings.tolerance = 1e-8;
  s.applyGravityStep();
  const MacGrid gravityStep = s.velocity;
  const Projected cold = project(s);
  ASSERT_TRUE(cold.result.converged);
  ASSERT_GT(cold.result.iterations, 1);

  s.velocity = gravityStep;
  PressureInput warm = s.input();
  warm.initialGuess = &cold.pressure;
  CellField pressure;
  FaceMask valid;
  const PressureResult again = projectPressure(s.velocity, warm, pressure, valid);
  EXPECT_TRUE(again.converged);
  EXPECT_LE(again.iterations, 1);
  EXPECT_LT(again.iterations, cold.result.iterations);
  const Projected warmProjected{again, pressure, valid, gravityStep};
  const HydrostaticErrors e = hydrostaticErrors(s, warmProjected, kTankDepth);
  EXPECT_LT(e.worstRelative, 1e-5);
  EXPECT_LT(e.maxSpeed, 1e-6);

  // Half the answer as the guess, and the guess as the output field itself.
  s.velocity = gravityStep;
  CellField half = cold.pressure;
  for (std::size_t c = 0; c < half.size(); ++c)
    half[c] *= 0.5f;
  warm.initialGuess = &half;
  const PressureResult fromHalf = projectPressure(s.velocity, warm, half, valid);
  EXPECT_TRUE(fromHalf.converged);
  EXPECT_LE(fromHalf.iterations, cold.result.iterations);
  for (std::size_t c = 0; c < half.size(); ++c)
    EXPECT_NEAR(half[c], cold.pressure[c], 1e-3 + 1e-6 * std::fabs(cold.pressure[c])) << c;
}

TEST(Projection, DivergenceSourceIsTheDivergenceLeftOnEveryLiquidCell) {
  // The volume correction's term (PressureInput::divergenceSource): the projected velocity has
  // div u = s on every unknown, so the liquid's volume changes at the rate s V. s < 0 shrinks it:
  // the open top then flows inwards (v < 0 on the top faces of the pool).
  PressureScene s = stillTank();
  s.applyGravityStep();
  const double source = -0.05;  // 1/s
  Projected p;
  p.before = s.velocity;
  PressureInput in = s.input();
  in.divergenceSource = source;
  p.result = projectPressure(s.velocity, in, p.pressure, p.valid);
  ASSERT_TRUE(p.result.converged);
  const PoissonSystem sys = assemblePoisson(p.before, s.input());
  double worst = 0.0;
  for (const std::int32_t c : sys.cellOfUnknown) {
    const int i = c % s.g.cells.x();
    const int j = (c / s.g.cells.x()) % s.g.cells.y();
    const int k = c / (s.g.cells.x() * s.g.cells.y());
    worst = std::max(worst, std::fabs(s.divergence(s.velocity, i, j, k) - source));
  }
  EXPECT_LT(worst, 1e-5 * std::fabs(source) + 1e-6);
  // Zero source: bit for bit the plain projection.
  PressureScene a = stillTank(), b = stillTank();
  a.applyGravityStep();
  b.applyGravityStep();
  PressureInput zero = b.input();
  zero.divergenceSource = 0.0;
  const Projected pa = project(a);
  CellField pb;
  FaceMask vb;
  projectPressure(b.velocity, zero, pb, vb);
  EXPECT_EQ(pa.pressure.array().values(), pb.array().values());
}

TEST(Projection, HydrostaticAroundObstaclesStaysAtRest) {
  // Still water around a submerged sphere and one piercing the surface. With the solid's (zero)
  // velocity on the covered part of each face, the linear pressure is still the exact discrete
  // solution, so fractional faces create no spurious currents. (Putting the liquid's velocity on
  // the whole of a partly covered face instead would leave a divergence there and fail this.)
  PressureScene s = stillTank();
  s.setSolid([](const Vec3d& x) {
    return std::min(sphereSdf(x, Vec3d(0.23, 0.21, 0.27), 0.13),
                    sphereSdf(x, Vec3d(0.31, 0.52, 0.26), 0.11));
  });
  s.applyGravityStep();
  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  EXPECT_LT(p.result.unknowns, 8u * 8u * 8u);
  const HydrostaticErrors e = hydrostaticErrors(s, p, kTankDepth);
  EXPECT_LT(e.worstRelative, 1e-5);
  EXPECT_LT(e.maxSpeed, 1e-6);
}

TEST(Projection, BrimFullTankHasZeroPressureOnItsOpenTop) {
  // Liquid up to the open domain side: p = 0 sits on the boundary face, half a cell above the top
  // centres, so p = rho g (1 m - y) and the boundary face itself comes to rest.
  PressureScene s(Vec3i(4, 8, 4), 0.125, true);
  s.setLiquid([](const Vec3d&) { return -1.0; });
  s.settings.tolerance = 1e-10;
  s.applyGravityStep();
  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  const HydrostaticErrors e = hydrostaticErrors(s, p, 1.0);
  EXPECT_NEAR(p.pressure(1, 7, 2), 1000.0 * kGravity * 0.0625, 1e-3);  // 613.125 Pa
  EXPECT_LT(e.worstRelative, 1e-5);
  EXPECT_LT(e.maxSpeed, 1e-6);
  EXPECT_TRUE(p.valid[1](1, 8, 2));
}

TEST(Projection, RandomFieldAroundStaticSphereBecomesDivergenceFree) {
  PressureScene s(Vec3i(20, 20, 20), 1.0 / 20, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.67; });
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.52, 0.47, 0.49), 0.23); });
  s.randomVelocity(11);
  int fractional = 0;
  for (int a = 0; a < 3; ++a)
    for (std::size_t n = 0; n < s.open[a].size(); ++n)
      fractional += s.open[a][n] > 0.0f && s.open[a][n] < 1.0f ? 1 : 0;
  ASSERT_GT(fractional, 200);

  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  EXPECT_LE(p.result.residual, 1.5 * s.settings.tolerance);
  const DivergenceReport d = divergenceOnUnknowns(s, p);
  EXPECT_GT(d.cells, 4000u);
  EXPECT_GT(d.normBefore, 100.0);
  EXPECT_LT(d.maxAfter, divergenceBound(s, d, 4.0)) << "before: " << d.normBefore;

  // Faces fully inside the sphere carry its (zero) velocity, marked as a known boundary value
  // (no extrapolation ring starts there); faces with liquid on a side and open area are the
  // projection's own (1); faces away from liquid are left to the caller's extrapolation.
  int own = 0;
  for (int a = 0; a < 3; ++a)
    for (std::size_t n = 0; n < s.open[a].size(); ++n)
      if (s.open[a][n] == 0.0f) {
        EXPECT_EQ(p.valid[a][n], kKnownBoundary);
        EXPECT_EQ(s.velocity[a][n], 0.0f);
      } else {
        EXPECT_TRUE(p.valid[a][n] == 0 || p.valid[a][n] == 1) << int(p.valid[a][n]);
        own += p.valid[a][n];
      }
  EXPECT_GT(own, 4000);
  EXPECT_FALSE(p.valid[1](5, 19, 5));                           // air above the surface
  EXPECT_EQ(s.velocity.v()(5, 19, 5), p.before.v()(5, 19, 5));  // untouched
  EXPECT_EQ(p.pressure(5, 18, 5), 0.0f);
}

TEST(Projection, MovingBoxPushesTheLiquid) {
  PressureScene s(Vec3i(20, 20, 20), 1.0 / 20, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.71; });
  const Vec3d lo(0.31, 0.17, 0.33), hi(0.62, 0.48, 0.69);
  s.setSolid([&](const Vec3d& x) { return boxSdf(x, lo, hi); });
  // The box moves at 0.3 m/s along x; the solid velocity is sampled where the box is (any face
  // it touches), the static walls keep 0.
  const Field3<float>& ux = s.solidVelocity.u();
  for (int k = 0; k < ux.dims().z(); ++k)
    for (int j = 0; j < ux.dims().y(); ++j)
      for (int i = 1; i < ux.dims().x() - 1; ++i)
        if (boxSdf(ux.position(i, j, k), lo, hi) < s.g.h) s.solidVelocity.u()(i, j, k) = 0.3f;
  s.randomVelocity(5);

  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  const DivergenceReport d = divergenceOnUnknowns(s, p);
  EXPECT_LT(d.maxAfter, divergenceBound(s, d, 4.0)) << "before: " << d.normBefore;

  // Covered faces next to liquid move with the box.
  int covered = 0;
  for (int a = 0; a < 3; ++a) {
    const Vec3i dims = s.open[a].dims();
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 1; i < dims.x() - 1; ++i) {
          const Vec3d x = s.velocity[a].position(i, j, k);
          if (s.open[a](i, j, k) != 0.0f || boxSdf(x, lo, hi) > -0.5 * s.g.h) continue;
          ++covered;
          EXPECT_TRUE(p.valid[a](i, j, k));
          EXPECT_FLOAT_EQ(s.velocity[a](i, j, k), a == 0 ? 0.3f : 0.0f);
        }
  }
  EXPECT_GT(covered, 100);
}

TEST(Projection, MovingBoxDrivesFlowFromRest) {
  // Liquid at rest, box moving +x: incompressibility forces liquid out of the box's way, so the
  // flux through a plane of faces just ahead of the box is positive (the box feeds it).
  PressureScene s(Vec3i(16, 16, 16), 1.0 / 16, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.8; });
  const Vec3d lo(0.3, 0.3, 0.3), hi(0.55, 0.55, 0.55);
  s.setSolid([&](const Vec3d& x) { return boxSdf(x, lo, hi); });
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 1; i < 16; ++i)
        if (boxSdf(s.solidVelocity.u().position(i, j, k), lo, hi) < s.g.h)
          s.solidVelocity.u()(i, j, k) = 0.3f;
  const Projected p = project(s);
  ASSERT_TRUE(p.result.converged);
  const DivergenceReport d = divergenceOnUnknowns(s, p);
  EXPECT_LT(d.maxAfter, divergenceBound(s, d, 0.3));
  // Liquid in front of the box's leading face (x = 0.55..0.5625, centre of that face) moves +x,
  // liquid behind it fills in, also +x.
  EXPECT_GT(s.velocity.u()(9, 6, 6), 0.05f);
  EXPECT_GT(s.velocity.u()(4, 6, 6), 0.05f);
  EXPECT_GT(p.pressure(9, 6, 6), p.pressure(10, 6, 6));
}

TEST(Projection, SingularClosedFullBoxConverges) {
  // Every side a wall and no air: the Neumann problem is singular. A bottom wall that blows in
  // at 0.2 m/s makes the rhs incompatible; the projection removes everything but the mean.
  PressureScene s(Vec3i(10, 10, 10), 0.1, false);
  s.setLiquid([](const Vec3d&) { return -1.0; });
  for (int k = 0; k < 10; ++k)
    for (int i = 0; i < 10; ++i)
      s.solidVelocity.v()(i, 0, k) = 0.2f;
  s.randomVelocity(3);
  for (const Preconditioner pc :
       {Preconditioner::Mic0, Preconditioner::None, Preconditioner::Multigrid}) {
    PressureScene t = s;
    t.settings.preconditioner = pc;
    const PoissonSystem sys = assemblePoisson(t.velocity, t.input());
    EXPECT_EQ(sys.floatingComponentCount, 1);
    const Projected p = project(t);
    EXPECT_TRUE(p.result.converged) << preconditionerName(pc) << " after " << p.result.iterations;
    EXPECT_LE(p.result.residual, 1.5 * t.settings.tolerance);
    EXPECT_EQ(p.result.unknowns, 1000u);
    // Net inflow 0.2 m/s over the 1 m^2 floor into 1 m^3: every cell keeps a divergence
    // (net outflow) of -0.2 1/s, which no pressure can remove.
    // After the mean is removed, the compatible part obeys the usual PCG bound.
    const double bound = divergenceBound(t, divergenceOnUnknowns(t, p), 1.0);
    double meanP = 0.0;
    for (int k = 0; k < 10; ++k)
      for (int j = 0; j < 10; ++j)
        for (int i = 0; i < 10; ++i) {
          EXPECT_NEAR(t.divergence(t.velocity, i, j, k), -0.2, bound);
          meanP += p.pressure(i, j, k) / 1000.0;
        }
    EXPECT_NEAR(meanP, 0.0, 1e-3);
  }
}

TEST(Projection, FloatingAndAnchoredComponentsSideBySide) {
  // A solid slab splits the tank: the left part is brim-full and sealed (floating), the right
  // part has a free surface (anchored).
  PressureScene s(Vec3i(12, 10, 6), 0.1, false);
  s.setSolid([](const Vec3d& x) { return std::fabs(x.x() - 0.5) - 0.12; });
  s.setLiquid([](const Vec3d& x) { return x.x() < 0.5 ? -1.0 : x.y() - 0.55; });
  s.randomVelocity(9);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  EXPECT_EQ(sys.floatingComponentCount, 1);
  int floating = 0;
  for (std::size_t r = 0; r < sys.size(); ++r) {
    const int i = sys.cellOfUnknown[r] % 12;
    EXPECT_EQ(sys.floatingComponent[r] >= 0, i < 4) << "cell x " << i;
    floating += sys.floatingComponent[r] >= 0 ? 1 : 0;
  }
  EXPECT_EQ(floating, 4 * 10 * 6);  // x cells 0..3 (the slab covers 0.38..0.62)
  // Multigrid's coarse cells straddle the slab and mix the two components.
  for (const Preconditioner pc : {Preconditioner::Mic0, Preconditioner::Multigrid}) {
    PressureScene t = s;
    t.settings.preconditioner = pc;
    const Projected p = project(t);
    EXPECT_TRUE(p.result.converged) << preconditionerName(pc);
    const DivergenceReport d = divergenceOnUnknowns(t, p);
    // The sealed side's flux is all internal, so its rhs was compatible up to float round-off.
    EXPECT_LT(d.maxAfter, divergenceBound(t, d, 1.0) + 1e-5) << preconditionerName(pc);
  }
}

}  // namespace
}  // namespace nbflip::test
