// Sloshing: a tank's standing waves against linear wave theory. The free surface starts tilted,
// eta(x) = a (2x/L - 1) in a tank of length L and depth H; in linear theory that is the sum of
// the odd modes -8a/(n pi)^2 cos(n pi x/L), each oscillating at its own frequency
// w_n = sqrt(g k_n tanh(k_n H)), k_n = n pi / L. The first mode dominates (81%) and sets the
// period T = 2 pi / w_1; the others move the times at which the wall crosses the mean level
// (0.229 T, 0.763 T and 1.245 T here, not T/4, 3T/4, 5T/4).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/LiquidSolver.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip {
namespace {

constexpr double kLength = 1.0, kDepth = 0.4, kAmplitude = 0.04;  // m (amplitude at the walls)
constexpr double kPi = 3.14159265358979323846;

double frequency(int n) {
  const double k = n * kPi / kLength;
  return std::sqrt(9.81 * k * std::tanh(k * kDepth));
}

double theoreticalPeriod() {
  return 2.0 * kPi / frequency(1);
}

/// Linear theory's surface height at x and time t: the mean level plus the odd modes up to 199
/// (the series converges as 1/n^2; the rest changes the wall height by under 0.1 mm).
double theoreticalHeight(double x, double t) {
  double eta = 0.0;
  for (int n = 1; n < 200; n += 2)
    eta -= 8.0 * kAmplitude / (n * n * kPi * kPi) * std::cos(n * kPi * x / kLength) *
           std::cos(frequency(n) * t);
  return kDepth + eta;
}

Scene sloshingTank(Method m, int resolution, bool correction) {
  Scene s = testing::tank(Vec3d(kLength, 0.8, 0.125), resolution, m);
  s.solver.volumeCorrection = correction;
  // A slab whose top face passes through the mean level at the centre, tilted so the left wall
  // starts a below it and the right wall a above.
  ShapeSettings slab = testing::box(Vec3d(-2, -2, -1), Vec3d(2, 0, 1));
  slab.transform.translate = Vec3d(0.5 * kLength, kDepth, 0.0625);
  slab.transform.rotateDeg = Vec3d(0, 0, std::atan(2.0 * kAmplitude / kLength) * 180.0 / kPi);
  s.fluids.push_back({slab, Vec3d::Zero()});
  return s;
}

/// Surface height in the first column of cells (the left wall), mid depth in z: where the level
/// set crosses zero going up.
double wallHeight(const LiquidSolver& solver) {
  const CellField& phi = solver.liquidPhi();
  const GridGeometry& g = solver.geometry();
  const int k = g.cells.z() / 2;
  for (int j = 0; j + 1 < g.cells.y(); ++j) {
    const double a = phi(0, j, k), b = phi(0, j + 1, k);
    if (a < 0.0 && b >= 0.0) return g.cellCenter(0, j, k).y() + g.h * a / (a - b);
  }
  return 0.0;
}

/// What the wall height did: the times it crossed the mean level (kDepth) and its highest point
/// in the second swing up (after one full period).
struct Swing {
  std::vector<double> upCrossings, downCrossings;
  double secondHigh = 0.0;
};

/// The crossings and second high of a height history height(t), sampled 200 times over 1.6 T.
template <class HeightAt>
Swing swingOf(HeightAt&& height) {
  const double T = theoreticalPeriod();
  const int samples = 200;
  const double dt = 1.6 * T / samples;
  Swing s;
  double tPrev = 0.0, yPrev = height(0.0);
  for (int n = 1; n <= samples; ++n) {
    const double t = n * dt, y = height(t);
    if ((yPrev - kDepth) * (y - kDepth) < 0.0) {
      const double at = tPrev + (t - tPrev) * (kDepth - yPrev) / (y - yPrev);
      (y > yPrev ? s.upCrossings : s.downCrossings).push_back(at);
    }
    if (t > 1.2 * T) s.secondHigh = std::max(s.secondHigh, y);
    tPrev = t;
    yPrev = y;
  }
  return s;
}

Swing slosh(Method m, int resolution, bool correction) {
  LiquidSolver solver(sloshingTank(m, resolution, correction), {});
  solver.initialize();
  return swingOf([&](double t) {
    if (t > 0.0) solver.advanceTo(t);
    return wallHeight(solver);
  });
}

/// Theory's swing, seen where wallHeight looks (the first cell centre, x = h/2).
Swing theory(int resolution) {
  const double x = 0.5 * kLength / resolution;
  return swingOf([&](double t) { return theoreticalHeight(x, t); });
}

TEST(Sloshing, TheWallFollowsLinearTheory) {
  // L = 1 m, H = 0.4 m, a = 4 cm: T = 1.2275 s. At 32 cells (h = 3.1 cm, 32 x 26 x 4 cells) the
  // three crossings came 0.9%, 0.3% and 3.6% of T from theory's for NB-FLIP and 1.0%, 0.3%, 3.5%
  // for FLIP (and 0.6%, 0.5%, 2.5% at 64 cells): the period is a little long and converges with
  // h. One period on, the wall rises 1.09 times theory's 3.26 cm (theory has no damping; the
  // bound fails a wave that loses a fifth of its height, or gains one).
  const double T = theoreticalPeriod();
  EXPECT_NEAR(T, 1.2275, 1e-3);
  const Swing want = theory(32);
  ASSERT_EQ(want.upCrossings.size(), 2u);
  ASSERT_EQ(want.downCrossings.size(), 1u);
  EXPECT_NEAR(want.upCrossings[0], 0.229 * T, 0.002 * T);
  for (Method m : {Method::NbFlip, Method::Flip}) {
    SCOPED_TRACE(m == Method::NbFlip ? "nbflip" : "flip");
    const Swing s = slosh(m, 32, true);
    ASSERT_EQ(s.upCrossings.size(), 2u);
    ASSERT_EQ(s.downCrossings.size(), 1u);
    EXPECT_NEAR(s.upCrossings[0], want.upCrossings[0], 0.05 * T);
    EXPECT_NEAR(s.downCrossings[0], want.downCrossings[0], 0.05 * T);
    EXPECT_NEAR(s.upCrossings[1], want.upCrossings[1], 0.05 * T);
    const double rise = s.secondHigh - kDepth, theoryRise = want.secondHigh - kDepth;
    EXPECT_GT(rise, 0.8 * theoryRise);
    EXPECT_LT(rise, 1.2 * theoryRise);
  }
}

TEST(Sloshing, TheVolumeCorrectionLeavesTheWaveAlone) {
  // The tank keeps its volume without help, so the correction must not change the wave: the
  // same crossings within a hundredth of a period.
  const double T = theoreticalPeriod();
  const Swing on = slosh(Method::NbFlip, 32, true), off = slosh(Method::NbFlip, 32, false);
  ASSERT_EQ(on.upCrossings.size(), off.upCrossings.size());
  for (std::size_t i = 0; i < on.upCrossings.size(); ++i)
    EXPECT_NEAR(on.upCrossings[i], off.upCrossings[i], 0.01 * T);
  EXPECT_NEAR(on.secondHigh, off.secondHigh, 0.1 * kAmplitude);
}

}  // namespace
}  // namespace nbflip
