#include "solver/transfer/ParticleToGrid.h"

#include <algorithm>

#include <tbb/parallel_for.h>

namespace nbflip {

namespace {

// Particles are sorted by cell with z slowest, so the particles of a z-slab of cells are one
// contiguous range. A particle in cell layer z touches face layers z-1..z+1, so a slab of two cell
// layers writes four face layers, and slabs of the same parity (processed together, even ones
// first, then odd ones) never write the same face: a race-free, lock-free scatter whose result does
// not depend on the thread count.
constexpr int kSlab = 2;

struct FaceAccumulator {
  MacGrid& sum;
  FaceWeights& weight;
};

void splatParticle(const Particles& particles, std::size_t p, FaceAccumulator& acc) {
  const Vec3d x = particles.position[p].cast<double>();
  const Vec3f& v = particles.velocity[p];
  const bool apic = particles.hasAffine();
  for (int a = 0; a < 3; ++a) {
    auto& sum = acc.sum[a];
    auto& wsum = acc.weight[a];
    const TrilinearStencil s = sum.stencil(x);
    const int is[2] = {s.i0, s.i1};
    const int js[2] = {s.j0, s.j1};
    const int ks[2] = {s.k0, s.k1};
    const double wx[2] = {1.0 - s.fx, s.fx};
    const double wy[2] = {1.0 - s.fy, s.fy};
    const double wz[2] = {1.0 - s.fz, s.fz};
    for (int dk = 0; dk < 2; ++dk)
      for (int dj = 0; dj < 2; ++dj)
        for (int di = 0; di < 2; ++di) {
          const double w = wx[di] * wy[dj] * wz[dk];
          if (w <= 0.0) continue;
          double value = v[a];
          if (apic) {
            const Vec3d dx = sum.position(is[di], js[dj], ks[dk]) - x;
            value += particles.affine[p].row(a).cast<double>().dot(dx);
          }
          const std::size_t f = sum.index(is[di], js[dj], ks[dk]);
          sum[f] += static_cast<float>(w * value);
          wsum[f] += static_cast<float>(w);
        }
  }
}

}  // namespace

void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask) {
  const GridGeometry& g = velocity.geometry();
  velocity.fill(0.0f);
  weight.fill(0.0f);
  mask.fill(0);
  FaceAccumulator acc{velocity, weight};

  const int nz = g.cells.z();
  const int slabs = (nz + kSlab - 1) / kSlab;
  const std::size_t layer = static_cast<std::size_t>(g.cells.x()) * g.cells.y();
  for (int parity = 0; parity < 2; ++parity) {
    const int count = (slabs - parity + 1) / 2;
    tbb::parallel_for(0, count, [&](int n) {
      const int slab = 2 * n + parity;
      const int z0 = slab * kSlab;
      const int z1 = std::min(nz, z0 + kSlab);
      const std::uint32_t pBegin = bins.begin(layer * z0);
      const std::uint32_t pEnd = bins.begin(layer * z1);
      for (std::uint32_t p = pBegin; p < pEnd; ++p)
        splatParticle(particles, p, acc);
    });
  }

  // A face whose weights sum to almost nothing is too far from any particle to trust.
  constexpr float kMinWeight = 1e-4f;
  for (int a = 0; a < 3; ++a) {
    auto& vel = velocity[a];
    auto& w = weight[a];
    auto& m = mask[a];
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, vel.size(), 8192), [&](const auto& r) {
      for (std::size_t f = r.begin(); f < r.end(); ++f) {
        if (w[f] > kMinWeight) {
          vel[f] /= w[f];
          m[f] = 1;
        } else {
          vel[f] = 0.0f;
        }
      }
    });
  }
}

}  // namespace nbflip
