#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <tbb/global_control.h>

#include "PressureFixture.h"
#include "solver/pressure/Multigrid.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip::test {
namespace {

/// Still water `depth` deep in an n^3 tank of the unit cube (walls, open top), one gravity step
/// in: the ghost-fluid answer is p = rho g (depth - y) at every liquid centre.
PressureScene hydrostaticTank(int n, double depth) {
  PressureScene s(Vec3i(n, n, n), 1.0 / n, true);
  s.setLiquid([depth](const Vec3d& x) { return x.y() - depth; });
  s.applyGravityStep();
  return s;
}

/// Liquid below y = 0.7 around a sphere inside it and a box resting on the floor, random
/// velocity: fractional solid faces everywhere on the obstacles' surfaces.
PressureScene obstacleTank(int n) {
  PressureScene s(Vec3i(n, n, n), 1.0 / n, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.7; });
  s.setSolid([](const Vec3d& x) {
    return std::min(sphereSdf(x, Vec3d(0.45, 0.4, 0.52), 0.19),
                    boxSdf(x, Vec3d(0.1, -0.1, 0.15), Vec3d(0.33, 0.21, 0.4)));
  });
  s.randomVelocity(3);
  return s;
}

struct Solved {
  PcgResult result;
  std::vector<double> x;
};

Solved solve(const PoissonSystem& sys, Preconditioner pc, double tolerance) {
  PressureSettings settings;
  settings.tolerance = tolerance;
  settings.maxIterations = 5000;
  settings.preconditioner = pc;
  Solved s;
  s.x.assign(sys.size(), 0.0);
  s.result = solvePcg(sys, s.x, settings);
  return s;
}

/// max |a - b| / max |b|
double relativeMaxDifference(const std::vector<double>& a, const std::vector<double>& b) {
  double diff = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    diff = std::max(diff, std::fabs(a[i] - b[i]));
    scale = std::max(scale, std::fabs(b[i]));
  }
  return diff / scale;
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i)
    s += a[i] * b[i];
  return s;
}

std::vector<double> randomVector(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v)
    x = uni(rng);
  return v;
}

/// Multigrid-PCG and MIC(0)-PCG on one system at a tight tolerance: the same pressures (both are
/// within ~cond * 1e-10 of the exact solution), multigrid in fewer iterations.
void expectSameSolutionInFewerIterations(const PressureScene& s, const char* name) {
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  ASSERT_GT(sys.size(), 1000u) << name;
  const Solved mic = solve(sys, Preconditioner::Mic0, 1e-10);
  const Solved mg = solve(sys, Preconditioner::Multigrid, 1e-10);
  ASSERT_TRUE(mic.result.converged) << name;
  ASSERT_TRUE(mg.result.converged) << name;
  EXPECT_LE(mg.result.residual, 2e-10) << name;
  EXPECT_LT(relativeMaxDifference(mg.x, mic.x), 1e-6) << name;
  EXPECT_LT(mg.result.iterations, mic.result.iterations)
      << name << ": multigrid " << mg.result.iterations << ", mic0 " << mic.result.iterations;
}

TEST(Multigrid, SameSolutionAsMic0InFewerIterations) {
  expectSameSolutionInFewerIterations(hydrostaticTank(32, 0.6 + 0.3 / 32), "hydrostatic tank");
  expectSameSolutionInFewerIterations(damBreakScene(32, false), "dam break, gravity step");
  expectSameSolutionInFewerIterations(damBreakScene(32, true), "dam break, random velocity");
  expectSameSolutionInFewerIterations(obstacleTank(32), "obstacles");
}

TEST(Multigrid, PreconditionerIsSymmetricPositiveDefinite) {
  // Odd sizes on purpose: coarse cells at the high side have a single child layer.
  PressureScene s = obstacleTank(27);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  MultigridPreconditioner mg(sys);
  EXPECT_EQ(mg.levels(), 4);  // 27 -> 14 -> 7 -> 4
  std::vector<double> mx, my;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const std::vector<double> x = randomVector(sys.size(), 2 * seed);
    const std::vector<double> y = randomVector(sys.size(), 2 * seed + 1);
    mg.apply(x, mx);
    mg.apply(y, my);
    const double xMx = dot(x, mx), yMy = dot(y, my);
    EXPECT_GT(xMx, 0.0);
    EXPECT_GT(yMy, 0.0);
    // |y.Mx| <= sqrt(x.Mx y.My) for an SPD M, so this scale bounds both products. The cycle runs
    // in float: symmetric to its round-off (6e-8 per operation; the products measured 5e-10 to
    // 3e-9 of the scale), while a restriction that is not the prolongation's transpose is off by
    // percent.
    EXPECT_LT(std::fabs(dot(y, mx) - dot(x, my)), 1e-7 * std::sqrt(xMx * yMy)) << seed;
  }
}

/// What a hierarchy of one level computes, written out on the system's rows in the plain cell
/// order: r scaled by the power of two that brings max |r| into [0.5, 1), 16 red-black
/// Gauss-Seidel sweeps in float (red then black) from x = 0, 16 in the reverse colour order,
/// scaled back. Each update takes its terms in the order -x, +x, -y, +y, -z, +z neighbour.
std::vector<double> symmetricRedBlackGaussSeidel(const PoissonSystem& sys,
                                                 const std::vector<double>& r) {
  double largest = 0.0;
  for (double v : r)
    largest = std::max(largest, std::fabs(v));
  int exponent = 0;
  std::frexp(largest, &exponent);
  const Vec3i n = sys.cells;
  std::vector<float> x(sys.size(), 0.0f), b(sys.size());
  for (std::size_t row = 0; row < sys.size(); ++row)
    b[row] = static_cast<float>(r[row] * std::ldexp(1.0, -exponent));
  const auto update = [&](int colour) {
    for (std::size_t row = 0; row < sys.size(); ++row) {
      const int c = sys.cellOfUnknown[row];
      const Vec3i at(c % n.x(), (c / n.x()) % n.y(), c / (n.x() * n.y()));
      if (((at.x() + at.y() + at.z()) & 1) != colour) continue;
      float s = b[row];
      for (int a = 0; a < 3; ++a) {
        const int step = static_cast<int>(sys.stride(a));
        if (at[a] > 0)
          if (const std::int32_t lo = sys.unknownOfCell[c - step]; lo >= 0)
            s -= static_cast<float>(sys.off(a)[lo]) * x[lo];
        if (at[a] + 1 < n[a])
          if (const std::int32_t hi = sys.unknownOfCell[c + step]; hi >= 0)
            s -= static_cast<float>(sys.off(a)[row]) * x[hi];
      }
      x[row] = s / static_cast<float>(sys.diag[row]);
    }
  };
  for (int sweep = 0; sweep < 16; ++sweep) {
    update(0);
    update(1);
  }
  for (int sweep = 0; sweep < 16; ++sweep) {
    update(1);
    update(0);
  }
  std::vector<double> z(sys.size());
  for (std::size_t row = 0; row < sys.size(); ++row)
    z[row] = x[row] * std::ldexp(1.0, exponent);
  return z;
}

TEST(Multigrid, OnOneLevelItIsSymmetricRedBlackGaussSeidelToTheLastBit) {
  // The cycle's storage splits the cells by colour with the x axis halved; this pins its
  // neighbour indexing (both parities of row start, odd and even sizes, gaps between unknowns
  // where the sphere covers cells) to the plain-layout smoother.
  for (const Vec3i& cells : {Vec3i(4, 4, 4), Vec3i(3, 4, 2), Vec3i(4, 3, 3)}) {
    PressureScene s(cells, 1.0 / 4, true);
    s.setLiquid([](const Vec3d& x) { return x.y() - 0.8; });
    s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.5, 0.35, 0.45), 0.2); });
    s.randomVelocity(5);
    const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
    ASSERT_GT(sys.size(), 10u);
    ASSERT_EQ(sys.floatingComponentCount, 0);
    MultigridPreconditioner mg(sys);
    ASSERT_EQ(mg.levels(), 1);
    std::vector<double> z;
    mg.apply(sys.rhs, z);
    EXPECT_EQ(z, symmetricRedBlackGaussSeidel(sys, sys.rhs)) << cells.transpose();
  }
}

TEST(Multigrid, AppliesExactlyAtEveryScaleOfTheResidual) {
  // The float cycle must not overflow or flush to zero for residuals beyond float's range
  // (3e38 .. 1e-38): M^-1 (2^e r) is 2^e M^-1 r to the last bit, for e far outside it.
  PressureScene s = obstacleTank(16);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  MultigridPreconditioner mg(sys);
  const std::vector<double> r = randomVector(sys.size(), 7);
  std::vector<double> z, zScaled;
  mg.apply(r, z);
  for (int e : {-200, -140, 140, 200}) {
    std::vector<double> scaled = r;
    for (double& v : scaled)
      v = std::ldexp(v, e);
    mg.apply(scaled, zScaled);
    ASSERT_EQ(zScaled.size(), z.size());
    std::size_t differing = 0;
    for (std::size_t i = 0; i < z.size(); ++i)
      differing += zScaled[i] != std::ldexp(z[i], e);
    EXPECT_EQ(differing, 0u) << "scale 2^" << e;
  }
  std::vector<double> zero(sys.size(), 0.0);
  mg.apply(zero, zScaled);
  for (double v : zScaled)
    ASSERT_EQ(v, 0.0);
}

TEST(Multigrid, IterationsStayFlatUnderRefinement) {
  // Doubling the resolution multiplies the unknowns by 8; MIC(0) needs about sqrt(2) times more
  // iterations per doubling, multigrid at most 1.5 times (the bound for 64^3 -> 128^3).
  const auto iterations = [](const PressureScene& s) {
    const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
    const Solved r = solve(sys, Preconditioner::Multigrid, 1e-6);
    EXPECT_TRUE(r.result.converged);
    return r.result.iterations;
  };
  const int dam32 = iterations(damBreakScene(32, false));
  const int dam64 = iterations(damBreakScene(64, false));
  EXPECT_LE(dam64, 1.5 * dam32) << dam32 << " -> " << dam64;
  const int obstacles32 = iterations(obstacleTank(32));
  const int obstacles64 = iterations(obstacleTank(64));
  EXPECT_LE(obstacles64, 1.5 * obstacles32) << obstacles32 << " -> " << obstacles64;
  EXPECT_LE(dam64, 12);
  EXPECT_LE(obstacles64, 12);
}

TEST(Multigrid, SealedTankConvergesToTheZeroMeanSolution) {
  // Completely full and closed: A is singular (constant null vector); the assembly made b
  // compatible and the answer is the zero-mean solution, which MIC(0) finds too.
  PressureScene s(Vec3i(20, 20, 20), 1.0 / 20, false);
  s.setLiquid([](const Vec3d&) { return -1.0; });
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.5, 0.45, 0.5), 0.2); });
  s.randomVelocity(11);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  ASSERT_EQ(sys.floatingComponentCount, 1);
  const Solved mic = solve(sys, Preconditioner::Mic0, 1e-10);
  const Solved mg = solve(sys, Preconditioner::Multigrid, 1e-10);
  ASSERT_TRUE(mg.result.converged);
  EXPECT_LE(mg.result.residual, 2e-10);
  double sum = 0.0, largest = 0.0;
  for (const double v : mg.x) {
    sum += v;
    largest = std::max(largest, std::fabs(v));
  }
  EXPECT_LT(std::fabs(sum) / static_cast<double>(mg.x.size()), 1e-12 * largest);
  EXPECT_LT(relativeMaxDifference(mg.x, mic.x), 1e-6);
  EXPECT_LT(mg.result.iterations, mic.result.iterations);
}

TEST(Multigrid, HydrostaticTankHasRhoGDepthPressure) {
  // Ghost fluid makes the linear pressure exact, so p = rho g (depth - y) at every liquid centre
  // up to the solver tolerance; the surface sits 0.7 cells above the top liquid centres.
  const int n = 32;
  const double depth = 0.5 + 0.7 / n;
  PressureScene s = hydrostaticTank(n, depth);
  s.settings.tolerance = 1e-10;
  s.settings.preconditioner = Preconditioner::Multigrid;
  CellField pressure;
  FaceMask valid;
  const PressureResult r = projectPressure(s.velocity, s.input(), pressure, valid);
  ASSERT_TRUE(r.converged);
  EXPECT_EQ(r.unknowns, static_cast<std::size_t>(n * n * n / 2 + n * n));
  double worst = 0.0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double y = s.g.cellCenter(i, j, k).y();
        if (y > depth) continue;
        const double want = s.density * kGravity * (depth - y);
        worst = std::max(worst, std::fabs(pressure(i, j, k) - want) / want);
      }
  EXPECT_LT(worst, 1e-5);
  // Bottom centre: 1000 * 9.81 * (0.521875 - 1/64) = 4966.3125 Pa.
  EXPECT_NEAR(pressure(5, 0, 9), 4966.3125, 0.01);
}

TEST(Multigrid, ResultDoesNotDependOnThreadCount) {
  const PressureScene s = obstacleTank(24);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  const auto solveWith = [&](int threads) {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    return solve(sys, Preconditioner::Multigrid, 1e-9);
  };
  const Solved one = solveWith(1);
  const Solved two = solveWith(2);
  EXPECT_EQ(one.result.iterations, two.result.iterations);
  EXPECT_EQ(one.x, two.x);  // bit for bit: every parallel step is a per-cell update
}

TEST(Multigrid, RebuildForAnotherSystemInTheSameMemory) {
  // solvePcg reuses one hierarchy per thread; a smaller system after a larger one must not see
  // the old coefficients.
  const PressureScene big = damBreakScene(32, true);
  const PressureScene small = obstacleTank(16);
  const PoissonSystem bigSys = assemblePoisson(big.velocity, big.input());
  const PoissonSystem smallSys = assemblePoisson(small.velocity, small.input());
  MultigridPreconditioner reused(bigSys);
  reused.build(smallSys);
  MultigridPreconditioner fresh(smallSys);
  EXPECT_EQ(reused.levels(), fresh.levels());
  std::vector<double> a, b;
  reused.apply(smallSys.rhs, a);
  fresh.apply(smallSys.rhs, b);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace nbflip::test
