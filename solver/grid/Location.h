#pragma once
// Where the values of a grid live. This header is the one place that knows the MAC staggering:
// how many samples each location has and where sample (i,j,k) sits inside the grid.
#include "solver/grid/Vec.h"

namespace nbflip {

enum class Location {
  CellCenter,  ///< n.x  * n.y  * n.z samples at (i+1/2, j+1/2, k+1/2) h
  FaceX,       ///< (n.x+1)* n.y * n.z samples at (i, j+1/2, k+1/2) h: u
  FaceY,       ///< n.x *(n.y+1)* n.z samples at (i+1/2, j, k+1/2) h: v
  FaceZ,       ///< n.x * n.y *(n.z+1) samples at (i+1/2, j+1/2, k) h: w
  Node,        ///< (n.x+1)(n.y+1)(n.z+1) samples at cell corners (i, j, k) h
};

/// Sample counts along each axis for values at `loc` on a grid of `cells` cells.
inline Vec3i storageDims(Location loc, const Vec3i& cells) {
  switch (loc) {
    case Location::CellCenter:
      return cells;
    case Location::FaceX:
      return cells + Vec3i(1, 0, 0);
    case Location::FaceY:
      return cells + Vec3i(0, 1, 0);
    case Location::FaceZ:
      return cells + Vec3i(0, 0, 1);
    case Location::Node:
      return cells + Vec3i(1, 1, 1);
  }
  return cells;
}

/// Offset, in cells, of sample (0,0,0) from the grid's minimum corner.
inline Vec3d sampleOffset(Location loc) {
  switch (loc) {
    case Location::CellCenter:
      return Vec3d(0.5, 0.5, 0.5);
    case Location::FaceX:
      return Vec3d(0.0, 0.5, 0.5);
    case Location::FaceY:
      return Vec3d(0.5, 0.0, 0.5);
    case Location::FaceZ:
      return Vec3d(0.5, 0.5, 0.0);
    case Location::Node:
      return Vec3d(0.0, 0.0, 0.0);
  }
  return Vec3d::Zero();
}

/// The face location normal to `axis` (0 = x, 1 = y, 2 = z).
inline Location faceLocation(int axis) {
  return axis == 0 ? Location::FaceX : (axis == 1 ? Location::FaceY : Location::FaceZ);
}

}  // namespace nbflip
