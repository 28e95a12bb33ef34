#pragma once
// Trilinear stencils of the three MAC velocity components at one point, computed together: along
// axis a, component a sits on the faces (offset 0) and the other two components at the cell
// centres (offset 1/2), so six per-axis stencils serve all three components where separate
// Field3::stencil calls would compute nine. Particle advection, P2G and G2P evaluate these per
// particle (the inner loops of the step). Clamping follows Field3::interpolate: past the border the
// border values extend.
#include <algorithm>
#include <cstddef>

#include "solver/grid/MacGrid.h"

namespace nbflip {

/// One axis of a trilinear stencil: samples lo and hi (equal at a clamped border), weight w of hi.
struct AxisStencil {
  int lo, hi;
  double w;
};

inline AxisStencil axisStencil(double q, int n) {
  // Not std::clamp, which passes NaN through to the int conversion (undefined: an index far out
  // of the array). NaN samples index 0; LiquidSolver::checkFinite then fails the run by name.
  q = q > 0.0 ? std::min(q, double(n - 1)) : 0.0;
  const int lo = std::min(static_cast<int>(q), n - 1);
  return {lo, std::min(lo + 1, n - 1), q - lo};
}

/// Offsets of a trilinear stencil's corners along each axis in an array with row stride sy and
/// slab stride sz, and the blend weights in float.
struct TrilinearCorners {
  std::size_t x0, x1, y0, y1, z0, z1;
  float wx, wy, wz;
  TrilinearCorners(std::size_t sy, std::size_t sz, const AxisStencil& x, const AxisStencil& y,
                   const AxisStencil& z)
      : x0(x.lo),
        x1(x.hi),
        y0(sy * y.lo),
        y1(sy * y.hi),
        z0(sz * z.lo),
        z1(sz * z.hi),
        wx(static_cast<float>(x.w)),
        wy(static_cast<float>(y.w)),
        wz(static_cast<float>(z.w)) {}
};

/// Trilinear value of a float array with row stride sy and slab stride sz. The blend runs in
/// float, the precision of the data: no conversions in the innermost loop of advection.
inline double trilinear(const float* data, std::size_t sy, std::size_t sz, const AxisStencil& x,
                        const AxisStencil& y, const AxisStencil& z) {
  const TrilinearCorners t(sy, sz, x, y, z);
  const std::size_t x0 = t.x0, x1 = t.x1, y0 = t.y0, y1 = t.y1, z0 = t.z0, z1 = t.z1;
  const float wx = t.wx, wy = t.wy, wz = t.wz;
  auto edge = [&](std::size_t yy, std::size_t zz) {
    const float a = data[x0 + yy + zz], b = data[x1 + yy + zz];
    return a + (b - a) * wx;
  };
  const float c0 = edge(y0, z0) + (edge(y1, z0) - edge(y0, z0)) * wy;
  const float c1 = edge(y0, z1) + (edge(y1, z1) - edge(y0, z1)) * wy;
  return c0 + (c1 - c0) * wz;
}

/// Where the samples of a MAC grid are: cells, 1/h and origin/h, and each face array's strides.
class MacLayout {
 public:
  explicit MacLayout(const GridGeometry& g) : cells_(g.cells), invH_(1.0 / g.h) {
    originH_ = g.origin * invH_;
    for (int a = 0; a < 3; ++a) {
      const Vec3i d = faceDims(g.cells, a);
      sy_[a] = static_cast<std::size_t>(d.x());
      sz_[a] = sy_[a] * d.y();
    }
  }
  const Vec3i& cells() const { return cells_; }
  double invH() const { return invH_; }
  const Vec3d& originH() const { return originH_; }
  std::size_t rowStride(int component) const { return sy_[component]; }
  std::size_t slabStride(int component) const { return sz_[component]; }

 private:
  static Vec3i faceDims(const Vec3i& cells, int a) {
    Vec3i d = cells;
    d[a] += 1;
    return d;
  }
  Vec3i cells_;
  double invH_;
  Vec3d originH_;
  std::size_t sy_[3], sz_[3];
};

/// The stencils of all three components at world point x.
struct MacStencil {
  AxisStencil face[3], cell[3];

  MacStencil(const MacLayout& layout, const Vec3d& x) {
    for (int a = 0; a < 3; ++a) {
      const double q = x[a] * layout.invH() - layout.originH()[a];
      face[a] = axisStencil(q, layout.cells()[a] + 1);
      cell[a] = axisStencil(q - 0.5, layout.cells()[a]);
    }
  }
  MacStencil() = default;
  /// The stencils at sample `idx` of a field at location `loc` on the same grid: every
  /// component then sits on the sample (weight 0) or halfway between two samples (weight 1/2),
  /// so integer logic replaces the world-to-index conversion and its clamping. Equal to
  /// MacStencil(layout, position of the sample) up to round-off.
  static MacStencil atSample(const MacLayout& layout, Location loc, const Vec3i& idx) {
    MacStencil st;
    const Vec3d off = sampleOffset(loc);
    for (int b = 0; b < 3; ++b) {
      const int i = idx[b], n = layout.cells()[b];
      // Component b along b: faces at offset 0. A sample at offset 1/2 (a cell centre along b)
      // lies between faces i and i + 1, which both exist.
      st.face[b] = off[b] == 0.0 ? AxisStencil{i, i, 0.0} : AxisStencil{i, i + 1, 0.5};
      // The other components along b: cell centres. A sample on a b-face lies between cells
      // i - 1 and i, clamped at the domain sides.
      st.cell[b] = off[b] == 0.0 ? AxisStencil{std::max(i - 1, 0), std::min(i, n - 1), 0.5}
                                 : AxisStencil{i, i, 0.0};
    }
    return st;
  }

  /// Component c's stencil along axis b.
  const AxisStencil& along(int c, int b) const { return c == b ? face[b] : cell[b]; }

  /// Component c of the face field `data` (laid out as `layout` says) at the point.
  double sample(const MacLayout& layout, int c, const float* data) const {
    return trilinear(data, layout.rowStride(c), layout.slabStride(c), along(c, 0), along(c, 1),
                     along(c, 2));
  }
  /// The velocity of `v` at the point.
  Vec3d sample(const MacLayout& layout, const MacGrid& v) const {
    return Vec3d(sample(layout, 0, v[0].array().data()), sample(layout, 1, v[1].array().data()),
                 sample(layout, 2, v[2].array().data()));
  }
};

/// The velocity at the samples of one row (fixed j, k; i along x) of a field at `loc` on the
/// velocity's own grid: MacStencil::atSample(layout, loc, (i, j, k)).sample(layout, v), with the
/// blend of every axis on which a component sits on a sample skipped (a third of the loads and
/// blends) and what is constant along the row (the y and z stencils, each component's corner
/// rows, which blends are skipped) found once. Equal to that sample() bit for bit but for the
/// sign of a zero (a + (a - a) w is +0 for a = -0), which no sum or product downstream can tell
/// from -0 once added to a nonzero value. Semi-Lagrangian advection's first velocity sample.
class RowOfSamplesVelocity {
 public:
  RowOfSamplesVelocity(const MacLayout& layout, const MacGrid& v, Location loc, int j, int k)
      : onXFace_(sampleOffset(loc).x() == 0.0), nx_(layout.cells().x()) {
    const MacStencil st = MacStencil::atSample(layout, loc, Vec3i(0, j, k));
    for (int c = 0; c < 3; ++c) {
      const AxisStencil& y = st.along(c, 1);
      const AxisStencil& z = st.along(c, 2);
      const float* data = v[c].array().data();
      const std::size_t sy = layout.rowStride(c), sz = layout.slabStride(c);
      Component& m = component_[c];
      m.corner[0] = data + sy * y.lo + sz * z.lo;
      m.corner[1] = data + sy * y.hi + sz * z.lo;
      m.corner[2] = data + sy * y.lo + sz * z.hi;
      m.corner[3] = data + sy * y.hi + sz * z.hi;
      m.ySplit = y.lo != y.hi;
      m.zSplit = z.lo != z.hi;
      m.wy = static_cast<float>(y.w);
      m.wz = static_cast<float>(z.w);
    }
  }

  /// The velocity at sample i of the row.
  Vec3d operator()(int i) const {
    Vec3d out;
    for (int c = 0; c < 3; ++c) {
      // atSample's x stencils: component 0 on the x faces, the others at the cell centres.
      int x0 = i, x1 = i;
      float wx = 0.0f;
      if ((c == 0) != onXFace_) {  // halfway between two samples (clamped at the sides)
        x0 = c == 0 ? i : std::max(i - 1, 0);
        x1 = c == 0 ? i + 1 : std::min(i, nx_ - 1);
        wx = 0.5f;
      }
      const Component& m = component_[c];
      // trilinear()'s blends in its order, x, then y, then z, each skipped on a sample.
      const auto edge = [&](int corner) {
        const float a = m.corner[corner][x0];
        if (x0 == x1) return a;
        return a + (m.corner[corner][x1] - a) * wx;
      };
      const auto plane = [&](int zSide) {
        const float e0 = edge(2 * zSide);
        if (!m.ySplit) return e0;
        return e0 + (edge(2 * zSide + 1) - e0) * m.wy;
      };
      const float c0 = plane(0);
      out[c] = m.zSplit ? c0 + (plane(1) - c0) * m.wz : c0;
    }
    return out;
  }

 private:
  struct Component {
    const float* corner[4];  ///< rows (y lo, z lo), (y hi, z lo), (y lo, z hi), (y hi, z hi)
    bool ySplit, zSplit;
    float wy, wz;
  };
  bool onXFace_;
  int nx_;
  Component component_[3];
};

}  // namespace nbflip
