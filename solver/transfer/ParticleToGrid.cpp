#include "solver/transfer/ParticleToGrid.h"

#include <algorithm>

#include <tbb/blocked_range.h>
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

// Reach of a particle's stencil from its cell, in cells, along every axis and component: the
// trilinear stencils reach one cell (cell-centred axes: i - 1 .. i + 1; face axes: faces i and
// i + 1), and one more covers a particle on a cell boundary whose stencil rounds the other way.
constexpr int kReach = 2;

// The occupied i range [cellBegin, cellEnd) of every (j, k) row of cells, from the bins.
void occupiedRows(const ParticleBins& bins, P2gFootprint& fp) {
  const Vec3i n = bins.cells;
  const std::size_t rows = static_cast<std::size_t>(n.y()) * n.z();
  fp.cellBegin.resize(rows);
  fp.cellEnd.resize(rows);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 256), [&](const auto& r) {
    for (std::size_t row = r.begin(); row < r.end(); ++row)
      bins.occupiedSpan(row, fp.cellBegin[row], fp.cellEnd[row]);
  });
}

// The faces of component a within kReach cells of an occupied cell, per face row.
void faceRows(const Vec3i& cells, int a, P2gFootprint& fp) {
  Vec3i d = cells;
  d[a] += 1;
  const std::size_t rows = static_cast<std::size_t>(d.y()) * d.z();
  fp.begin[a].resize(rows);
  fp.end[a].resize(rows);
  tbb::parallel_for(0, d.z(), [&](int k) {
    for (int j = 0; j < d.y(); ++j) {
      int lo = d.x(), hi = 0;
      for (int ck = std::max(0, k - kReach); ck <= std::min(cells.z() - 1, k + kReach); ++ck)
        for (int cj = std::max(0, j - kReach); cj <= std::min(cells.y() - 1, j + kReach); ++cj) {
          const std::size_t row = static_cast<std::size_t>(cj + cells.y() * ck);
          if (fp.cellBegin[row] >= fp.cellEnd[row]) continue;
          lo = std::min(lo, fp.cellBegin[row] - kReach);
          hi = std::max(hi, fp.cellEnd[row] + kReach);
        }
      const std::size_t row = static_cast<std::size_t>(j + d.y() * k);
      fp.begin[a][row] = std::max(0, lo);
      fp.end[a][row] = std::max(std::max(0, lo), std::min(d.x(), hi));
    }
  });
}

// Calls f(a, first face index, count) for every row span of the footprint, in parallel over
// face slabs.
template <class F>
void forEachSpan(const MacGrid& grid, const P2gFootprint& fp, const F& f) {
  for (int a = 0; a < 3; ++a) {
    const Vec3i d = grid[a].dims();
    tbb::parallel_for(0, d.z(), [&](int k) {
      for (int j = 0; j < d.y(); ++j) {
        const std::size_t row = static_cast<std::size_t>(j + d.y() * k);
        const int b = fp.begin[a][row], e = fp.end[a][row];
        if (b < e) f(a, grid[a].index(b, j, k), static_cast<std::size_t>(e - b));
      }
    });
  }
}

}  // namespace

std::size_t footprintFaces(const P2gFootprint& footprint) {
  std::size_t faces = 0;
  for (int a = 0; a < 3; ++a)
    for (std::size_t r = 0; r < footprint.begin[a].size(); ++r)
      faces += static_cast<std::size_t>(footprint.end[a][r] - footprint.begin[a][r]);
  return faces;
}

void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask) {
  P2gFootprint fresh;
  particlesToGrid(particles, bins, velocity, weight, mask, fresh);
}

void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask, P2gFootprint& footprint) {
  const GridGeometry& g = velocity.geometry();
  // Clear what the last call wrote: all three fields are zero from here on.
  if (footprint.cells == g.cells) {
    forEachSpan(velocity, footprint, [&](int a, std::size_t f, std::size_t count) {
      std::fill_n(velocity[a].array().data() + f, count, 0.0f);
      std::fill_n(weight[a].array().data() + f, count, 0.0f);
      std::fill_n(mask[a].array().data() + f, count, static_cast<unsigned char>(0));
    });
  } else {
    velocity.fill(0.0f);
    weight.fill(0.0f);
    mask.fill(0);
  }
  footprint.cells = Vec3i::Zero();  // until it describes this call's writes
  occupiedRows(bins, footprint);
  for (int a = 0; a < 3; ++a)
    faceRows(g.cells, a, footprint);
  footprint.cells = g.cells;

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

  // A face whose weights sum to almost nothing is too far from any particle to trust. Faces off
  // the footprint hold no weight and stay 0.
  constexpr float kMinWeight = 1e-4f;
  forEachSpan(velocity, footprint, [&](int a, std::size_t first, std::size_t count) {
    float* vel = velocity[a].array().data();
    const float* w = weight[a].array().data();
    unsigned char* m = mask[a].array().data();
    for (std::size_t f = first; f < first + count; ++f) {
      if (w[f] > kMinWeight) {
        vel[f] /= w[f];
        m[f] = 1;
      } else {
        vel[f] = 0.0f;
      }
    }
  });
}

}  // namespace nbflip
