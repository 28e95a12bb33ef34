#pragma once
// Staggered (MAC) face quantities: u on x-faces, v on y-faces, w on z-faces. Used for velocity
// and for per-face weights (open area fractions, validity masks).
#include <algorithm>
#include <array>

#include "solver/grid/Field3.h"

namespace nbflip {

template <class T>
struct MacField {
  std::array<Field3<T>, 3> face;  ///< face[a] lives at faceLocation(a)

  MacField() = default;
  explicit MacField(const GridGeometry& g, const T& value = T()) { reset(g, value); }

  void reset(const GridGeometry& g, const T& value = T()) {
    for (int a = 0; a < 3; ++a)
      face[a] = Field3<T>(g, faceLocation(a), value);
  }
  void fill(const T& value) {
    for (auto& f : face)
      f.fill(value);
  }
  const GridGeometry& geometry() const { return face[0].geometry(); }
  Field3<T>& operator[](int axis) { return face[axis]; }
  const Field3<T>& operator[](int axis) const { return face[axis]; }
};

/// Face-centred velocity (u, v, w) in m/s.
struct MacGrid : MacField<float> {
  using MacField<float>::MacField;

  Field3<float>& u() { return face[0]; }
  Field3<float>& v() { return face[1]; }
  Field3<float>& w() { return face[2]; }
  const Field3<float>& u() const { return face[0]; }
  const Field3<float>& v() const { return face[1]; }
  const Field3<float>& w() const { return face[2]; }

  /// Velocity at a world point, each component trilinear on its own faces.
  Vec3d velocity(const Vec3d& world) const {
    return Vec3d(face[0].interpolate(world), face[1].interpolate(world),
                 face[2].interpolate(world));
  }
  /// Discrete divergence of cell (i,j,k) in 1/s.
  double divergence(int i, int j, int k) const {
    const double h = geometry().h;
    return ((face[0](i + 1, j, k) - face[0](i, j, k)) + (face[1](i, j + 1, k) - face[1](i, j, k)) +
            (face[2](i, j, k + 1) - face[2](i, j, k))) /
           h;
  }
  /// Largest |component| over all faces, air and solid included (a bound for tests; the CFL
  /// step reads only faces near liquid: LiquidSolver::cflTimeStep).
  double maxAbsComponent() const;
};

/// A cell-centred field at the centre of face (i, j, k) of `axis`: the mean of the two cells the
/// face separates (the border cell alone on the domain sides). That is exactly what trilinear
/// interpolation gives at a face centre, at a fraction of its cost: loops over all faces use this.
inline float cellFieldAtFace(const Field3<float>& cells, int axis, int i, int j, int k) {
  const int n = cells.dims()[axis];
  int lo[3] = {i, j, k}, hi[3] = {i, j, k};
  lo[axis] = std::max(0, lo[axis] - 1);
  hi[axis] = std::min(n - 1, hi[axis]);
  return 0.5f * (cells(lo[0], lo[1], lo[2]) + cells(hi[0], hi[1], hi[2]));
}

/// cellFieldAtFace along one row of faces of `axis` (fixed j, k; i along x), with the one or two
/// rows of cells it reads found once: along x two entries of one cell row, along y or z the same
/// entry of two rows. Loops over the faces of a row read it without per-face index arithmetic.
class CellFieldAlongFaceRow {
 public:
  CellFieldAlongFaceRow(const Field3<float>& cells, int axis, int j, int k)
      : axis_(axis), nx_(cells.dims().x()) {
    const Vec3i n = cells.dims();
    low_ = &cells(0, axis == 1 ? std::max(0, j - 1) : j, axis == 2 ? std::max(0, k - 1) : k);
    high_ =
        &cells(0, axis == 1 ? std::min(n.y() - 1, j) : j, axis == 2 ? std::min(n.z() - 1, k) : k);
  }
  /// cellFieldAtFace(cells, axis, i, j, k), bit for bit.
  float operator()(int i) const { return 0.5f * (*lowCell(i) + *highCell(i)); }
  /// The cells whose mean that is: below and above face i along the axis (the end cell for
  /// both at the domain's x sides).
  const float* lowCell(int i) const { return low_ + (axis_ == 0 ? std::max(0, i - 1) : i); }
  const float* highCell(int i) const { return high_ + (axis_ == 0 ? std::min(nx_ - 1, i) : i); }
  /// The faces [strideBegin(), strideEnd(faces)) of a row of `faces` whose two cells advance one
  /// cell per face: a loop over them can read lowCell(b)[t] and highCell(b)[t] for face b + t.
  /// Every face but the two at the domain's x sides.
  int strideBegin() const { return axis_ == 0 ? 1 : 0; }
  int strideEnd(int faces) const { return axis_ == 0 ? nx_ : faces; }

 private:
  int axis_, nx_;
  const float* low_;
  const float* high_;
};

using FaceWeights = MacField<float>;       ///< e.g. open area fraction of each face in [0,1]
using FaceMask = MacField<unsigned char>;  ///< e.g. 1 where a face velocity is known

/// A valid mask's mark for a known value that no ring of extrapolate() starts from: a solid's
/// velocity on a closed face is known, and enters the mean of a sample the rings reach, but the
/// liquid's velocity is what is extended, not the walls' (the walls' faces started rings along
/// every side of the box, whose cost grew with the box, not the liquid).
constexpr unsigned char kKnownBoundary = 2;

}  // namespace nbflip
