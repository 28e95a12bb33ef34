#pragma once
// A scalar (or vector) field sampled at one Location of the simulation grid, with trilinear
// interpolation in world space. CellField, the MAC faces and NodeField are all Field3s.
#include <cmath>

#include "solver/grid/Array3.h"
#include "solver/grid/GridGeometry.h"
#include "solver/grid/Location.h"

namespace nbflip {

/// Trilinear interpolation weights of a point given in sample-index space (sample (i,j,k) at
/// integer coordinates). Points outside are clamped onto the array (constant extension).
struct TrilinearStencil {
  int i0, j0, k0;     ///< lower sample of the 2x2x2 stencil, already clamped
  int i1, j1, k1;     ///< upper sample (equal to the lower one at a clamped border)
  double fx, fy, fz;  ///< weights of the upper samples

  static TrilinearStencil at(const Vec3d& q, const Vec3i& dims) {
    TrilinearStencil s{};
    axis(q.x(), dims.x(), s.i0, s.i1, s.fx);
    axis(q.y(), dims.y(), s.j0, s.j1, s.fy);
    axis(q.z(), dims.z(), s.k0, s.k1, s.fz);
    return s;
  }

 private:
  static void axis(double q, int n, int& lo, int& hi, double& f) {
    // !(q > 0) also takes NaN here: a NaN point samples the border, never an index out of range
    // (LiquidSolver::checkFinite then fails the run by name).
    if (n <= 1 || !(q > 0.0)) {
      lo = hi = 0;
      f = 0.0;
      if (n > 1) hi = 1;
      return;
    }
    if (q >= n - 1) {
      lo = hi = n - 1;
      f = 0.0;
      return;
    }
    const double fl = std::floor(q);
    lo = static_cast<int>(fl);
    hi = lo + 1;
    f = q - fl;
  }
};

template <class T>
class Field3 {
 public:
  Field3() = default;
  Field3(const GridGeometry& geometry, Location location, const T& value = T())
      : geometry_(geometry), location_(location) {
    data_.resize(storageDims(location, geometry.cells), value);
  }

  const GridGeometry& geometry() const { return geometry_; }
  Location location() const { return location_; }
  const Vec3i& dims() const { return data_.dims(); }
  std::size_t size() const { return data_.size(); }
  Array3<T>& array() { return data_; }
  const Array3<T>& array() const { return data_; }
  void fill(const T& value) { data_.fill(value); }

  T& operator()(int i, int j, int k) { return data_(i, j, k); }
  const T& operator()(int i, int j, int k) const { return data_(i, j, k); }
  T& operator[](std::size_t n) { return data_[n]; }
  const T& operator[](std::size_t n) const { return data_[n]; }
  std::size_t index(int i, int j, int k) const { return data_.index(i, j, k); }
  bool inBounds(int i, int j, int k) const { return data_.inBounds(i, j, k); }

  /// World position of sample (i,j,k).
  Vec3d position(int i, int j, int k) const {
    return geometry_.origin + geometry_.h * (Vec3d(i, j, k) + sampleOffset(location_));
  }
  /// Sample-index coordinates of a world point (sample (i,j,k) at integer (i,j,k)).
  Vec3d toSampleSpace(const Vec3d& world) const {
    return (world - geometry_.origin) / geometry_.h - sampleOffset(location_);
  }
  TrilinearStencil stencil(const Vec3d& world) const {
    return TrilinearStencil::at(toSampleSpace(world), data_.dims());
  }

  /// Trilinear interpolation; outside the grid the border values extend.
  T interpolate(const Vec3d& world) const { return interpolate(stencil(world)); }
  /// Trilinear interpolation with a stencil computed once for several fields on the same samples.
  T interpolate(const TrilinearStencil& s) const {
    const auto& a = data_;
    const T c00 = lerp(a(s.i0, s.j0, s.k0), a(s.i1, s.j0, s.k0), s.fx);
    const T c10 = lerp(a(s.i0, s.j1, s.k0), a(s.i1, s.j1, s.k0), s.fx);
    const T c01 = lerp(a(s.i0, s.j0, s.k1), a(s.i1, s.j0, s.k1), s.fx);
    const T c11 = lerp(a(s.i0, s.j1, s.k1), a(s.i1, s.j1, s.k1), s.fx);
    return lerp(lerp(c00, c10, s.fy), lerp(c01, c11, s.fy), s.fz);
  }

 private:
  static T lerp(const T& a, const T& b, double f) {
    return static_cast<T>(a + (b - a) * static_cast<decltype(a - b)>(f));
  }

  GridGeometry geometry_;
  Location location_ = Location::CellCenter;
  Array3<T> data_;
};

using CellField = Field3<float>;  ///< cell-centred scalar (phi, pressure, ...)
using NodeField = Field3<float>;  ///< scalar at cell corners (solid phi for face fractions)
using FaceField = Field3<float>;  ///< one velocity component or a per-face weight
using CellFlags = Field3<unsigned char>;

inline CellField makeCellField(const GridGeometry& g, float v = 0.0f) {
  return CellField(g, Location::CellCenter, v);
}
inline NodeField makeNodeField(const GridGeometry& g, float v = 0.0f) {
  return NodeField(g, Location::Node, v);
}

}  // namespace nbflip
