#pragma once
// The axis convention of the output files (output.up_axis). The solver is y-up; "z" turns every
// position, vector and grid written by (x, y, z) -> (x, -z, y): +90 degrees about x, a proper
// (right-handed) rotation, the one Blender's OBJ importer applies to y-up files. Every writer
// takes its coordinates through this header, so all files of one frame line up.
#include "solver/grid/Field3.h"
#include "solver/scene/Scene.h"

namespace nbflip {

/// A solver-frame (y-up) point or vector in the output frame.
template <class V>
V toOutputFrame(const V& v, UpAxis up) {
  if (up == UpAxis::Y) return v;
  return V(v.x(), -v.z(), v.y());
}

/// Where a grid sample location goes: y and z faces swap, the rest keep their kind.
inline Location toOutputFrame(Location loc, UpAxis up) {
  if (up == UpAxis::Y) return loc;
  if (loc == Location::FaceY) return Location::FaceZ;
  if (loc == Location::FaceZ) return Location::FaceY;
  return loc;
}

/// The grid box turned into the output frame: cells (nx, nz, ny), its minimum corner the image
/// of the old corner that becomes minimal (x, -z_max, y).
inline GridGeometry toOutputFrame(const GridGeometry& g, UpAxis up) {
  if (up == UpAxis::Y) return g;
  GridGeometry out = g;
  out.cells = Vec3i(g.cells.x(), g.cells.z(), g.cells.y());
  out.origin = Vec3d(g.origin.x(), -g.maxCorner().z(), g.origin.y());
  return out;
}

/// A field resampled onto the output frame's grid, values multiplied by `sign` (-1 for the
/// velocity component that the rotation negates). Sample (I, J, K) of the result is sample
/// (I, K, dims.z - 1 - J) of the input (new y runs along old -z, new z along old y): the same
/// world point's value, moved, not interpolated.
template <class T>
Field3<T> toOutputFrame(const Field3<T>& f, UpAxis up, T sign = T(1)) {
  if (up == UpAxis::Y && sign == T(1)) return f;
  if (up == UpAxis::Y) {
    Field3<T> out = f;
    for (std::size_t n = 0; n < out.size(); ++n)
      out[n] = sign * out[n];
    return out;
  }
  Field3<T> out(toOutputFrame(f.geometry(), up), toOutputFrame(f.location(), up));
  const Vec3i d = f.dims();
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i)
        out(i, d.z() - 1 - k, j) = sign * f(i, j, k);
  return out;
}

}  // namespace nbflip
