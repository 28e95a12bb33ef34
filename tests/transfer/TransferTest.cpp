#include <gtest/gtest.h>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "solver/particles/ParticleBins.h"
#include "solver/transfer/GridToParticle.h"
#include "solver/transfer/ParticleToGrid.h"

namespace nbflip {
namespace {

GridGeometry grid8() {
  return {Vec3i(8, 8, 8), 0.125, Vec3d::Zero()};
}

Particles lattice(const GridGeometry& g, int perAxis) {
  Particles p;
  const int n = g.cells.x() * perAxis;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const Vec3d x = g.origin + g.h / perAxis * Vec3d(i + 0.5, j + 0.5, k + 0.5);
        p.add(x.cast<float>(), Vec3f::Zero());
      }
  return p;
}

TEST(ParticleBins, SortGroupsParticlesByCell) {
  const GridGeometry g = grid8();
  Particles p = lattice(g, 2);
  std::reverse(p.position.begin(), p.position.end());
  const ParticleBins bins = sortParticlesByCell(p, g);
  ASSERT_EQ(bins.start.back(), p.size());
  for (std::size_t c = 0; c < g.cellCount(); ++c) {
    EXPECT_EQ(bins.count(c), 8u);
    for (std::uint32_t q = bins.begin(c); q < bins.end(c); ++q) {
      const Vec3i cell = cellOf(g, p.position[q]);
      EXPECT_EQ(static_cast<std::size_t>(cell.x() + 8 * (cell.y() + 8 * cell.z())), c);
    }
  }
}

TEST(ParticleBins, SortIsStableAndTheSameOnAnyThreadCount) {
  const GridGeometry g = grid8();
  Particles p;
  for (int n = 0; n < 5000; ++n)  // many particles per cell, in no order
    p.add(((hashJitter(7, n, 0) * 0.8) + Vec3d::Constant(-0.05)).cast<float>(),
          Vec3f(static_cast<float>(n), 0.0f, 0.0f));  // velocity.x records the input index
  Particles one = p, two = p;
  ParticleBins binsOne, binsTwo;
  tbb::task_arena(1).execute([&] { sortParticlesByCell(one, g, binsOne); });
  tbb::task_arena(2).execute([&] { sortParticlesByCell(two, g, binsTwo); });
  EXPECT_EQ(binsOne.start, binsTwo.start);
  EXPECT_EQ(one.position, two.position);
  for (std::size_t c = 0; c < g.cellCount(); ++c)
    for (std::uint32_t q = binsOne.begin(c) + 1; q < binsOne.end(c); ++q)
      ASSERT_LT(one.velocity[q - 1].x(), one.velocity[q].x()) << "cell " << c;  // stable
  // Reusing the bins (the solver's path) gives the same as fresh ones.
  sortParticlesByCell(one, g, binsOne);
  EXPECT_EQ(binsOne.start, binsTwo.start);
  EXPECT_EQ(one.position, two.position);
}

TEST(ParticleBins, HashUniformIsDeterministicAndSpread) {
  EXPECT_EQ(hashUniform(1, 2, 3), hashUniform(1, 2, 3));
  EXPECT_NE(hashUniform(1, 2, 3), hashUniform(1, 3, 2));
  double mean = 0.0;
  for (int n = 0; n < 10000; ++n) {
    const double u = hashUniform(7, 0, n);
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    mean += u / 10000;
  }
  EXPECT_NEAR(mean, 0.5, 0.01);  // standard error 0.003
}

TEST(ParticleToGrid, UniformVelocityIsReproducedOnEveryCoveredFace) {
  const GridGeometry g = grid8();
  Particles p = lattice(g, 2);
  for (auto& v : p.velocity)
    v = Vec3f(1.0f, -2.0f, 0.5f);
  const ParticleBins bins = sortParticlesByCell(p, g);
  MacGrid vel(g);
  FaceWeights w(g);
  FaceMask m(g);
  particlesToGrid(p, bins, vel, w, m);
  for (int a = 0; a < 3; ++a)
    for (std::size_t f = 0; f < vel[a].size(); ++f) {
      ASSERT_TRUE(m[a][f]);
      EXPECT_NEAR(vel[a][f], p.velocity[0][a], 1e-5);
    }
  // Interior face: 2 particles per cell width along each axis, weights sum to 8 * (1/2)^3 * ... =
  // the particle count per cell volume (8).
  EXPECT_NEAR(w.face[0](4, 4, 4), 8.0, 1e-4);
}

TEST(ParticleToGrid, ApicCarriesAnAffineFieldExactly) {
  // APIC reproduces linear velocity fields: particles sampling u = A x with C = A give A x on
  // every interior face, and G2P gives back C = A (Jiang et al. 2015, section 5.3).
  const GridGeometry g = grid8();
  Particles p = lattice(g, 2);
  p.withAffine = true;
  Mat3f A;
  A << 0.1f, 0.2f, -0.3f, 0.0f, 0.5f, 0.1f, -0.2f, 0.0f, 0.3f;
  p.affine.assign(p.size(), A);
  for (std::size_t q = 0; q < p.size(); ++q)
    p.velocity[q] = A * p.position[q];
  const ParticleBins bins = sortParticlesByCell(p, g);
  MacGrid vel(g);
  FaceWeights w(g);
  FaceMask m(g);
  particlesToGrid(p, bins, vel, w, m);
  const Vec3d x = vel.u().position(4, 3, 5);
  EXPECT_NEAR(vel.u()(4, 3, 5), (A.cast<double>() * x).x(), 1e-5);

  Particles probe;
  probe.withAffine = true;
  probe.add(Vec3f(0.51f, 0.43f, 0.47f), Vec3f::Zero());
  gridToParticlesApic(vel, probe);
  EXPECT_TRUE(probe.velocity[0].isApprox(A * probe.position[0], 1e-4f));
  EXPECT_TRUE(probe.affine[0].isApprox(A, 1e-3f));
}

TEST(GridToParticle, FlipAddsTheGridChangePicTakesTheGridVelocity) {
  const GridGeometry g = grid8();
  MacGrid oldV(g, 1.0f), newV(g, 3.0f);
  Particles p;
  p.add(Vec3f(0.5f, 0.5f, 0.5f), Vec3f(10.0f, 10.0f, 10.0f));
  Particles q = p;
  gridToParticlesFlip(newV, oldV, 1.0, p);
  EXPECT_NEAR(p.velocity[0].x(), 12.0f, 1e-5);  // 10 + (3 - 1)
  gridToParticlesFlip(newV, oldV, 0.0, q);
  EXPECT_NEAR(q.velocity[0].x(), 3.0f, 1e-5);
}

TEST(ParticleToGrid, ResultDoesNotDependOnThreadCount) {
  const GridGeometry g = grid8();
  Particles p;
  for (int n = 0; n < 5000; ++n)
    p.add(Vec3f(hashUniform(1, 0, n), hashUniform(1, 1, n), hashUniform(1, 2, n)),
          Vec3f(hashUniform(2, 0, n), hashUniform(2, 1, n), hashUniform(2, 2, n)));
  auto run = [&](int threads) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    Particles copy = p;
    const ParticleBins bins = sortParticlesByCell(copy, g);
    MacGrid vel(g);
    FaceWeights w(g);
    FaceMask m(g);
    particlesToGrid(copy, bins, vel, w, m);
    return vel;
  };
  const MacGrid a = run(1), b = run(2);
  for (int c = 0; c < 3; ++c)
    for (std::size_t f = 0; f < a[c].size(); ++f)
      ASSERT_EQ(a[c][f], b[c][f]);
}

}  // namespace
}  // namespace nbflip
