#include <gtest/gtest.h>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "solver/grid/MacStencil.h"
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

TEST(GridToParticle, FlipLeavesTheNewGridVelocityAtEachParticleForTheNextTrace) {
  // Exactly MacStencil's sample of the new grid (tracePoints' first stage); APIC, whose value
  // loop is another arithmetic, leaves none.
  const GridGeometry g = grid8();
  MacGrid oldV(g, 1.0f), newV(g);
  for (int a = 0; a < 3; ++a)
    for (std::size_t f = 0; f < newV[a].size(); ++f)
      newV[a][f] = 0.1f * static_cast<float>(f % 17) - 0.3f * a;
  Particles p = lattice(g, 2);
  gridToParticlesFlip(newV, oldV, 0.97, p);
  ASSERT_EQ(p.sampledVelocity.size(), p.size());
  const MacLayout layout(g);
  for (std::size_t n = 0; n < p.size(); ++n) {
    const Vec3f expected =
        MacStencil(layout, p.position[n].cast<double>()).sample(layout, newV).cast<float>();
    ASSERT_EQ(p.sampledVelocity[n], expected) << "particle " << n;
  }
  p.withAffine = true;
  p.affine.assign(p.size(), Mat3f::Zero());
  gridToParticlesApic(newV, p);
  EXPECT_TRUE(p.sampledVelocity.empty());
}

TEST(Particles, SampledVelocitiesFollowTheirParticlesThroughCompactionSortAndAdditions) {
  // The trace reads sampledVelocity[p] as particle p's: whatever reorders the particles carries
  // it along, or drops it.
  const GridGeometry g = grid8();
  Particles p;
  for (int n = 0; n < 40; ++n)
    p.add(Vec3f(0.99f - 0.024f * n, 0.5f, 0.1f + 0.02f * n), Vec3f(float(n), 0.0f, 0.0f));
  for (int n = 0; n < 40; ++n)
    p.sampledVelocity.push_back(Vec3f(float(n), 1.0f, 2.0f));  // tagged with the particle
  const auto tagged = [&] {
    for (std::size_t n = 0; n < p.sampledVelocity.size(); ++n)
      if (p.sampledVelocity[n].x() != p.velocity[n].x()) return false;
    return true;
  };
  std::vector<unsigned char> keep(40, 1);
  for (int n = 0; n < 40; n += 3)
    keep[static_cast<std::size_t>(n)] = 0;
  p.compact(keep);
  EXPECT_EQ(p.sampledVelocity.size(), p.size());
  EXPECT_TRUE(tagged());
  sortParticlesByCell(p, g);  // the positions run backwards in x: the sort reorders
  EXPECT_EQ(p.sampledVelocity.size(), p.size());
  EXPECT_TRUE(tagged());
  p.add(Vec3f(0.5f, 0.5f, 0.5f), Vec3f(99.0f, 0.0f, 0.0f));  // a new particle has none
  EXPECT_EQ(p.sampledVelocity.size(), p.size() - 1);
  std::vector<unsigned char> dropFirst(p.size(), 1);
  dropFirst[0] = 0;
  p.compact(dropFirst);
  EXPECT_EQ(p.sampledVelocity.size(), p.size() - 1);
  EXPECT_TRUE(tagged());
  sortParticlesByCell(p, g);  // not every particle has one: dropped rather than misassigned
  EXPECT_TRUE(p.sampledVelocity.empty());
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

TEST(ParticleToGrid, AFootprintClearsWhatTheLastCallWroteAndGivesTheFreshResult) {
  // The solver's path: the same fields and footprint substep after substep, each call clearing
  // only the faces the last one could have written. Every call must equal a P2G into fresh
  // fields, bit for bit, in all three outputs, whatever moved where.
  const GridGeometry g{Vec3i(24, 20, 28), 0.05, Vec3d(-0.3, 0.1, 0.0)};
  const Vec3d lo = g.origin, size = g.cells.cast<double>() * g.h;
  const auto blob = [&](Vec3d centre, double radius, int count, unsigned seed, Particles& p) {
    for (int n = 0; n < count; ++n) {
      const Vec3d u(hashUniform(seed, 0, n), hashUniform(seed, 1, n), hashUniform(seed, 2, n));
      p.add((lo + (centre + radius * (2.0 * u.array() - 1.0).matrix()).cwiseProduct(size))
                .cast<float>(),
            Vec3f(float(u.x()), float(-u.y()), 1.0f + float(u.z())));
    }
  };
  std::vector<Particles> clouds(5);
  blob(Vec3d(0.15, 0.15, 0.15), 0.1, 3000, 1, clouds[0]);  // one corner
  blob(Vec3d(0.8, 0.75, 0.85), 0.1, 3000, 2, clouds[1]);   // the opposite one
  for (int n = 0; n < 200; ++n) {
    // On cell boundaries and faces exactly, and outside the grid on every side.
    const float t = static_cast<float>(n % 24);
    clouds[1].add((lo + g.h * Vec3d(t, 7.0, 11.0)).cast<float>(), Vec3f(2.0f, 0.0f, 0.0f));
    clouds[1].add((lo + Vec3d(-0.2, size.y() + 0.1, 0.5 * size.z())).cast<float>(),
                  Vec3f(0.0f, 3.0f, 0.0f));
    clouds[1].add((lo + Vec3d(size.x() + 0.01 * n, -0.05, size.z())).cast<float>(),
                  Vec3f(0.0f, 0.0f, -1.0f));
  }
  // clouds[2] stays empty: everything written before must go.
  blob(Vec3d(0.5, 0.5, 0.5), 0.45, 6000, 3, clouds[3]);  // most of the box
  blob(Vec3d(0.5, 0.1, 0.5), 0.04, 500, 4, clouds[4]);   // a small lump again
  MacGrid vel(g);
  FaceWeights w(g);
  FaceMask m(g);
  P2gFootprint footprint;
  for (std::size_t c = 0; c < clouds.size(); ++c) {
    Particles p = clouds[c];
    ParticleBins bins;
    sortParticlesByCell(p, g, bins);
    particlesToGrid(p, bins, vel, w, m, footprint);
    MacGrid freshVel(g);
    FaceWeights freshW(g);
    FaceMask freshM(g);
    particlesToGrid(p, bins, freshVel, freshW, freshM);
    std::size_t faces = 0;
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(vel[a].array().values(), freshVel[a].array().values()) << "cloud " << c;
      ASSERT_EQ(w[a].array().values(), freshW[a].array().values()) << "cloud " << c;
      ASSERT_EQ(m[a].array().values(), freshM[a].array().values()) << "cloud " << c;
      faces += vel[a].size();
    }
    const std::size_t spanned = footprintFaces(footprint);
    // The corner blob (a fifth of the box per axis, plus the stencil reach) spans a few percent
    // of the faces, not the box.
    if (c == 0) {
      EXPECT_LT(spanned, faces / 10) << spanned << " of " << faces;
    }
    if (c == 2) {
      EXPECT_EQ(spanned, 0u);
    }
  }
}

}  // namespace
}  // namespace nbflip
