#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "LevelSetTestUtil.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

using testing::cubeGrid;
using testing::withThreads;

constexpr float kFar = 1.0e3f;

// 8 particles per cell on the h/2 sub-lattice, kept inside a sphere.
Particles sphereOfParticles(const GridGeometry& g, const Vec3d& c, double r) {
  Particles p;
  for (int k = 0; k < 2 * g.cells.z(); ++k)
    for (int j = 0; j < 2 * g.cells.y(); ++j)
      for (int i = 0; i < 2 * g.cells.x(); ++i) {
        const Vec3d x = g.origin + 0.5 * g.h * Vec3d(i + 0.5, j + 0.5, k + 0.5);
        if ((x - c).norm() < r) p.add(x.cast<float>(), Vec3f::Zero());
      }
  return p;
}

// Checks phi against the brute-force union of spheres: within `reach` of the nearest particle
// exactly its distance minus the radius, beyond it kFar (cells within 1e-6 of reach are not
// checked). Counts the cells of each kind into exact and far.
void expectBruteForceUpToReach(const CellField& phi, const Particles& p, double radius,
                               double reach, int& exact, int& far) {
  exact = far = 0;
  const Vec3i n = phi.dims();
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const Vec3d x = phi.geometry().cellCenter(i, j, k);
        double nearest = std::numeric_limits<double>::infinity();
        for (const Vec3f& q : p.position)
          nearest = std::min(nearest, (x - q.cast<double>()).norm());
        if (nearest < reach - 1e-6) {
          ASSERT_NEAR(phi(i, j, k), nearest - radius, 1e-6) << i << " " << j << " " << k;
          ++exact;
        } else if (nearest > reach + 1e-6) {
          ASSERT_EQ(phi(i, j, k), kFar) << i << " " << j << " " << k;
          ++far;
        }
      }
}

TEST(ParticleLevelSet, SingleParticleIsASphereWithinReach) {
  const GridGeometry g = cubeGrid(8, 0.1);
  Particles p;
  p.add(Vec3f(0.43f, 0.41f, 0.47f), Vec3f::Zero());
  CellField phi = makeCellField(g);
  particleLevelSet(p, 0.05, kFar, phi);
  // Cell (4,4,4) is centred at (0.45,0.45,0.45): |(0.02,0.04,-0.02)| = sqrt(0.0024).
  EXPECT_NEAR(phi(4, 4, 4), std::sqrt(0.0024) - 0.05, 1e-6);
  const double reach = 0.05 + 2 * 0.1;
  int exact = 0, far = 0;
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) {
        const double d = (g.cellCenter(i, j, k) - p.position[0].cast<double>()).norm();
        if (d < reach - 1e-6) {
          EXPECT_NEAR(phi(i, j, k), d - 0.05, 1e-6);
          ++exact;
        } else if (d > reach + 1e-6) {
          EXPECT_EQ(phi(i, j, k), kFar);
          ++far;
        }
      }
  EXPECT_GT(exact, 30);
  EXPECT_GT(far, 300);
}

TEST(ParticleLevelSet, DenseSphereMatchesBruteForceAndTheSphere) {
  const GridGeometry g = cubeGrid(16, 1.0 / 16);
  const Vec3d c(0.51, 0.48, 0.5);
  const double R = 0.3, h = g.h, radius = 0.5 * h;
  const Particles p = sphereOfParticles(g, c, R);
  CellField phi = makeCellField(g);
  particleLevelSet(p, radius, kFar, phi);
  const double reach = radius + 2 * h;
  double worstSurface = 0.0;
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i) {
        const Vec3d x = g.cellCenter(i, j, k);
        double nearest = std::numeric_limits<double>::infinity();
        for (const Vec3f& q : p.position)
          nearest = std::min(nearest, (x - q.cast<double>()).norm());
        if (nearest < reach - 1e-6) {
          ASSERT_NEAR(phi(i, j, k), nearest - radius, 1e-6) << i << " " << j << " " << k;
        } else if (nearest > reach + 1e-6) {
          ASSERT_EQ(phi(i, j, k), kFar);
        }
        const double sphere = (x - c).norm() - R;
        if (sphere > -0.5 * h && sphere < 2 * h)
          worstSurface = std::max(worstSurface, std::fabs(phi(i, j, k) - sphere));
      }
  // The outer particles sit 0..h/2 inside the sphere and the union adds radius = h/2.
  EXPECT_LT(worstSurface, 0.5 * h);
}

TEST(ParticleLevelSet, SmallCloudsInALargeBoxMatchBruteForceUpToTheirReach) {
  // The search covers only the box of the occupied cells widened by the search's reach (3 cells
  // here), clamped to the grid: every cell within reach must still get its exact distance, and
  // far beyond. Two clouds: one against the grid's low sides (and a particle outside it), and an
  // interior lump with a lone particle 0.05 h inside the low corner of its cell and one 0.05 h
  // inside the high corner of its cell, at the box's two extremes: the cells 3 beyond them are
  // 2.63 h from them, within the reach of 2.875 h.
  GridGeometry g = cubeGrid(1, 1.0 / 32);
  g.cells = Vec3i(40, 24, 32);
  const double h = g.h, radius = 0.875 * h, reach = radius + 2 * h;
  Particles corner = sphereOfParticles(g, Vec3d(0.05, 0.04, 0.06), 0.09);
  corner.add(Vec3f(-0.02f, 0.1f, 0.05f), Vec3f::Zero());
  Particles interior = sphereOfParticles(g, Vec3d(0.6, 0.4, 0.5), 0.07);
  interior.add((h * Vec3d(8.05, 6.05, 7.05)).cast<float>(), Vec3f::Zero());
  interior.add((h * Vec3d(30.95, 18.95, 25.95)).cast<float>(), Vec3f::Zero());
  for (const Particles* p : {&corner, &interior}) {
    CellField phi = makeCellField(g);
    particleLevelSet(*p, radius, kFar, phi);
    int exact = 0, far = 0;
    expectBruteForceUpToReach(phi, *p, radius, reach, exact, far);
    EXPECT_GT(exact, 200);
    EXPECT_GT(far, 20000);
  }
}

TEST(ParticleLevelSet, LoneParticlesAtTheWordBordersOfLongRowsMatchBruteForce) {
  // The cells a search can reach are marked per row in 64-cell words, a row's reach along x
  // crossing from one word into the next. Lone particles in the last cell of word 0 (cell 63 of
  // the box, which starts at cell 0 since the first particle sits there) and the first of word 2
  // (cell 128), both reaching across a border into word 1, one in the middle of word 1, and
  // at the row's two ends: every cell within reach of one gets its exact distance, every
  // other the far value.
  GridGeometry g = cubeGrid(1, 1.0 / 64);
  g.cells = Vec3i(150, 7, 7);
  const double h = g.h, radius = 0.875 * h, reach = radius + 2 * h;
  Particles p;
  for (double i : {0.5, 63.9, 96.5, 128.1, 149.5})
    p.add((h * Vec3d(i, 3.5, 3.5)).cast<float>(), Vec3f::Zero());
  CellField phi = makeCellField(g);
  particleLevelSet(p, radius, kFar, phi);
  int exact = 0, far = 0;
  expectBruteForceUpToReach(phi, p, radius, reach, exact, far);
  EXPECT_GT(exact, 200);
  EXPECT_GT(far, 5000);
}

TEST(ParticleLevelSet, ParticlesOutsideTheGridStillCount) {
  const GridGeometry g = cubeGrid(6, 0.1);
  Particles p;
  p.add(Vec3f(-0.05f, 0.25f, 0.25f), Vec3f::Zero());
  CellField phi = makeCellField(g);
  particleLevelSet(p, 0.04, kFar, phi);
  // Cell (0,2,2) is centred at (0.05,0.25,0.25), 0.1 from the particle; (1,2,2) 0.2 from it.
  EXPECT_NEAR(phi(0, 2, 2), 0.1 - 0.04, 1e-6);
  EXPECT_NEAR(phi(1, 2, 2), 0.2 - 0.04, 1e-6);
  EXPECT_EQ(phi(5, 2, 2), kFar);
}

TEST(ParticleLevelSet, NoParticlesGivesFarValueEverywhere) {
  CellField phi = makeCellField(cubeGrid(4, 0.25), 7.0f);
  particleLevelSet(Particles(), 0.1, kFar, phi);
  for (std::size_t n = 0; n < phi.size(); ++n)
    ASSERT_EQ(phi[n], kFar);
}

TEST(ParticleLevelSet, SameResultOnOneAndTwoThreads) {
  const GridGeometry g = cubeGrid(20, 0.05);
  const Particles p = sphereOfParticles(g, Vec3d(0.47, 0.52, 0.5), 0.33);
  CellField one = makeCellField(g), two = makeCellField(g);
  withThreads(1, [&] { particleLevelSet(p, 0.03, kFar, one); });
  withThreads(2, [&] { particleLevelSet(p, 0.03, kFar, two); });
  EXPECT_EQ(one.array().values(), two.array().values());
}

TEST(ParticleLevelSet, SortedBinsGiveTheSameAsUnsortedParticles) {
  const GridGeometry g = cubeGrid(16, 0.0625);
  Particles p = sphereOfParticles(g, Vec3d(0.45, 0.55, 0.5), 0.3);
  p.add(Vec3f(-0.02f, 0.5f, 0.5f), Vec3f::Zero());  // outside the grid: binned at the border
  CellField unsorted = makeCellField(g), binned = makeCellField(g);
  particleLevelSet(p, 0.05, kFar, unsorted);
  const ParticleBins bins = sortParticlesByCell(p, g);
  particleLevelSet(p, bins, 0.05, kFar, binned);
  EXPECT_EQ(unsorted.array().values(), binned.array().values());
  const ParticleBins other = sortParticlesByCell(p, cubeGrid(8, 0.125));
  EXPECT_THROW(particleLevelSet(p, other, 0.05, kFar, binned), std::runtime_error);
}

TEST(ParticleLevelSet, MinWithACapEqualsTheMinOfTheUnionAndTheCap) {
  const GridGeometry g = cubeGrid(16, 0.0625);
  Particles p = sphereOfParticles(g, Vec3d(0.45, 0.55, 0.5), 0.3);
  const ParticleBins bins = sortParticlesByCell(p, g);
  const double radius = 0.05;
  CellField cap = makeCellField(g);  // a plane: deep below y = 0.4, far above it
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i)
        cap(i, j, k) = static_cast<float>(cap.position(i, j, k).y() - 0.4);
  CellField unionPhi = makeCellField(g), capped = makeCellField(g);
  particleLevelSet(p, bins, radius, kFar, unionPhi);
  const float shift = 0.03f;
  particleLevelSetMin(p, bins, radius, kFar, cap, shift, capped);
  int pruned = 0;
  for (std::size_t n = 0; n < cap.size(); ++n) {
    ASSERT_EQ(capped[n], std::min(cap[n] + shift, unionPhi[n])) << "cell " << n;
    pruned += cap[n] + shift <= -radius;
  }
  EXPECT_GT(pruned, 500);  // the plane's deep part is where no search was needed
  EXPECT_THROW(
      particleLevelSetMin(p, bins, radius, kFar, makeCellField(cubeGrid(8, 0.125)), shift, capped),
      std::runtime_error);
  // phi is written row by row before the cap is read again: one field cannot be both.
  EXPECT_THROW(particleLevelSetMin(p, bins, radius, kFar, capped, shift, capped),
               std::runtime_error);
}

TEST(ParticleLevelSet, RejectsBadInput) {
  CellField phi = makeCellField(cubeGrid(4, 0.25));
  Particles p;
  p.add(Vec3f(0.5f, 0.5f, 0.5f), Vec3f::Zero());
  EXPECT_THROW(particleLevelSet(p, 0.0, kFar, phi), std::runtime_error);
  EXPECT_THROW(particleLevelSet(p, std::nan(""), kFar, phi), std::runtime_error);
  p.add(Vec3f(std::nanf(""), 0.5f, 0.5f), Vec3f::Zero());
  try {
    particleLevelSet(p, 0.1, kFar, phi);
    FAIL() << "expected a throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("particle 1"), std::string::npos) << e.what();
  }
  CellField faces(cubeGrid(4, 0.25), Location::FaceX);
  EXPECT_THROW(particleLevelSet(Particles(), 0.1, kFar, faces), std::runtime_error);
}

}  // namespace
}  // namespace nbflip
