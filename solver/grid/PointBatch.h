#pragma once
// Trilinear sampling at a batch of points at once: the arithmetic of MacStencil.h (axisStencil,
// trilinear, MacStencil::sample), lane by lane in the same order, so each lane gives the scalar
// path's value bit for bit. The stencils are loops over the lanes of fixed length, which the
// compiler turns into vector instructions: the scalar path spent most of a sample's time in that
// index arithmetic and its conversions. The loads and blends stay per lane (see trilinearLanes).
// Semi-Lagrangian advection traces hundreds of thousands of samples per substep through these.
#include <algorithm>
#include <cstddef>

#include "solver/grid/Field3.h"
#include "solver/grid/MacStencil.h"

namespace nbflip {

/// Marks a batch kernel to be built twice, for AVX2 and for the baseline, the loader picking by
/// the CPU (GCC's and clang's function multiversioning, x86-64 only; elsewhere one build). Neither
/// build contracts to FMA, so both give the same values.
#if defined(__x86_64__)
#define NBFLIP_BATCH_KERNEL __attribute__((target_clones("avx2", "default")))
#else
#define NBFLIP_BATCH_KERNEL
#endif

/// Points per batch. Lanes past a batch's count hold copies of lane 0 (valid points) so that no
/// loop needs a bound other than this.
constexpr int kLanes = 8;

/// Coordinates of up to kLanes points, one array per axis.
struct PointLanes {
  double x[3][kLanes];
};

/// Points[first + l] for lanes l < count (count <= kLanes), the rest copies of points[first].
inline PointLanes loadLanes(const Vec3f* points, std::size_t first, int count) {
  PointLanes x;
  for (int l = 0; l < kLanes; ++l) {
    const Vec3f& p = points[first + static_cast<std::size_t>(l < count ? l : 0)];
    for (int a = 0; a < 3; ++a)
      x.x[a][l] = static_cast<double>(p[a]);
  }
  return x;
}

/// One axis of the trilinear stencils of a batch (AxisStencil per lane).
struct AxisLanes {
  int lo[kLanes], hi[kLanes];
  double w[kLanes];
};

/// axisStencil(q[l], n) for every lane.
inline void axisLanes(const double* q, int n, AxisLanes& s) {
  const double last = double(n - 1);
  for (int l = 0; l < kLanes; ++l) {
    const double v = q[l] > 0.0 ? std::min(q[l], last) : 0.0;
    const int lo = std::min(static_cast<int>(v), n - 1);
    s.lo[l] = lo;
    s.hi[l] = std::min(lo + 1, n - 1);
    s.w[l] = v - lo;
  }
}

/// trilinear(data, sy, sz, x[l], y[l], z[l]) for every lane, into out. Each lane's blend follows
/// its own loads directly: staging the loads in a lane array for a vector blend made every vector
/// read of it wait for eight scalar stores to drain (no store-to-load forwarding across them),
/// which cost more than the blend.
inline void trilinearLanes(const float* data, std::size_t sy, std::size_t sz, const AxisLanes& x,
                           const AxisLanes& y, const AxisLanes& z, double* out) {
  for (int l = 0; l < kLanes; ++l)
    out[l] =
        trilinear(data, sy, sz, AxisStencil{x.lo[l], x.hi[l], x.w[l]},
                  AxisStencil{y.lo[l], y.hi[l], y.w[l]}, AxisStencil{z.lo[l], z.hi[l], z.w[l]});
}

/// field.interpolate(p[l]) for every lane, into out: Field3::interpolate's arithmetic (the
/// sample-space coordinate (x - origin) / h - offset, then the float blends of trilinear()),
/// so each lane is the scalar call's value bit for bit.
inline void interpolateLanes(const Field3<float>& field, const PointLanes& p, double* out) {
  const GridGeometry& g = field.geometry();
  const Vec3d offset = sampleOffset(field.location());
  const Vec3i& n = field.dims();
  AxisLanes s[3];
  for (int a = 0; a < 3; ++a) {
    double q[kLanes];
    for (int l = 0; l < kLanes; ++l)
      q[l] = (p.x[a][l] - g.origin[a]) / g.h - offset[a];
    axisLanes(q, n[a], s[a]);
  }
  const std::size_t sy = static_cast<std::size_t>(n.x()), sz = sy * n.y();
  trilinearLanes(field.array().data(), sy, sz, s[0], s[1], s[2], out);
}

/// MacStencil(layout, p) per lane: the face and cell-centre stencils along each axis.
struct MacLanes {
  AxisLanes face[3], cell[3];

  MacLanes(const MacLayout& layout, const PointLanes& p) {
    for (int a = 0; a < 3; ++a) {
      double q[kLanes], qc[kLanes];
      for (int l = 0; l < kLanes; ++l) {
        q[l] = p.x[a][l] * layout.invH() - layout.originH()[a];
        qc[l] = q[l] - 0.5;
      }
      axisLanes(q, layout.cells()[a] + 1, face[a]);
      axisLanes(qc, layout.cells()[a], cell[a]);
    }
  }

  /// MacStencil::sample(layout, v) per lane, into out.
  void sample(const MacLayout& layout, const MacGrid& v, PointLanes& out) const {
    for (int c = 0; c < 3; ++c)
      trilinearLanes(v[c].array().data(), layout.rowStride(c), layout.slabStride(c),
                     c == 0 ? face[0] : cell[0], c == 1 ? face[1] : cell[1],
                     c == 2 ? face[2] : cell[2], out.x[c]);
  }
};

/// The velocity of `v` at every lane's point: MacStencil(layout, p).sample(layout, v) per lane.
inline void sampleMacLanes(const MacLayout& layout, const MacGrid& v, const PointLanes& p,
                           PointLanes& out) {
  MacLanes(layout, p).sample(layout, v, out);
}

}  // namespace nbflip
