#pragma once
// Grid geometries the tests build on.
#include "solver/grid/GridGeometry.h"

namespace nbflip::testing {

/// cells^3 cells of size h from `origin`.
inline GridGeometry cubeGrid(int cells, double h, const Vec3d& origin = Vec3d::Zero()) {
  GridGeometry g;
  g.cells = Vec3i(cells, cells, cells);
  g.h = h;
  g.origin = origin;
  return g;
}

/// n^3 cells of size 1/n on the unit cube.
inline GridGeometry unitCube(int n) {
  return cubeGrid(n, 1.0 / n);
}

}  // namespace nbflip::testing
