#include "solver/transfer/ParticleToGrid.h"

#include <algorithm>

#include <tbb/parallel_for.h>

#include "solver/grid/MacStencil.h"
#include "solver/grid/PointBatch.h"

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
  MacLayout layout;
};

// Adds one particle's weighted velocity to the 2x2x2 faces around it, per component, given its
// stencils (lane `l` of `st`). With APIC the value at each face is the particle's affine field
// v + C (x_face - x_p).
template <bool kApic>
void splatParticle(const Particles& particles, std::size_t p, const MacLanes& st, int l,
                   FaceAccumulator& acc) {
  const Vec3d x = particles.position[p].cast<double>();
  const Vec3f& v = particles.velocity[p];
  const double h = acc.sum.geometry().h;
  for (int a = 0; a < 3; ++a) {
    float* sum = acc.sum[a].array().data();
    float* wsum = acc.weight[a].array().data();
    const std::size_t sy = acc.layout.rowStride(a), sz = acc.layout.slabStride(a);
    const AxisLanes& sx = a == 0 ? st.face[0] : st.cell[0];
    const AxisLanes& sy0 = a == 1 ? st.face[1] : st.cell[1];
    const AxisLanes& sz0 = a == 2 ? st.face[2] : st.cell[2];
    const int is[2] = {sx.lo[l], sx.hi[l]}, js[2] = {sy0.lo[l], sy0.hi[l]};
    const int ks[2] = {sz0.lo[l], sz0.hi[l]};
    const double wx[2] = {1.0 - sx.w[l], sx.w[l]};
    const double wy[2] = {1.0 - sy0.w[l], sy0.w[l]};
    const double wz[2] = {1.0 - sz0.w[l], sz0.w[l]};
    Vec3d row = Vec3d::Zero(), base = Vec3d::Zero();
    if constexpr (kApic) {
      row = particles.affine[p].row(a).cast<double>().transpose();
      // Face (i, j, k) of component a sits at origin + h ((i, j, k) + offset); dx = that - x.
      base = acc.sum.geometry().origin + h * sampleOffset(faceLocation(a)) - x;
    }
    for (int dk = 0; dk < 2; ++dk)
      for (int dj = 0; dj < 2; ++dj) {
        const double wjk = wy[dj] * wz[dk];
        const std::size_t rowIndex = sy * js[dj] + sz * ks[dk];
        for (int di = 0; di < 2; ++di) {
          // Zero weights (the far corner at a clamped border) add nothing but must not add NaN
          // either, so they are skipped like the rest of an empty stencil.
          const double w = wx[di] * wjk;
          if (w <= 0.0) continue;
          double value = v[a];
          if constexpr (kApic) value += row.dot(base + h * Vec3d(is[di], js[dj], ks[dk]));
          const std::size_t f = rowIndex + is[di];
          sum[f] += static_cast<float>(w * value);
          wsum[f] += static_cast<float>(w);
        }
      }
  }
}

// Particles [begin, end) in order, their stencils computed kLanes at a time (PointBatch.h: the
// same stencils as MacStencil's, a fraction of the instructions).
template <bool kApic>
void splatParticles(const Particles& particles, std::size_t begin, std::size_t end,
                    FaceAccumulator& acc) {
  for (std::size_t first = begin; first < end; first += kLanes) {
    const int count = static_cast<int>(std::min<std::size_t>(kLanes, end - first));
    const MacLanes st(acc.layout, loadLanes(particles.position.data(), first, count));
    for (int l = 0; l < count; ++l)
      splatParticle<kApic>(particles, first + static_cast<std::size_t>(l), st, l, acc);
  }
}

}  // namespace

void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask) {
  const GridGeometry& g = velocity.geometry();
  velocity.fill(0.0f);
  weight.fill(0.0f);
  mask.fill(0);
  FaceAccumulator acc{velocity, weight, MacLayout(g)};
  const bool apic = particles.hasAffine();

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
      if (apic)
        splatParticles<true>(particles, pBegin, pEnd, acc);
      else
        splatParticles<false>(particles, pBegin, pEnd, acc);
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
