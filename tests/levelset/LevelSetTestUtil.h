#pragma once
// Helpers shared by the level-set tests: small grids and running code on a fixed thread count.
#include <tbb/task_arena.h>

#include "solver/grid/GridGeometry.h"

namespace nbflip::testing {

inline GridGeometry cubeGrid(int cells, double h, const Vec3d& origin = Vec3d::Zero()) {
  GridGeometry g;
  g.cells = Vec3i(cells, cells, cells);
  g.h = h;
  g.origin = origin;
  return g;
}

/// Runs f on an arena of `threads` worker threads and returns its result.
template <class F>
auto withThreads(int threads, const F& f) {
  tbb::task_arena arena(threads);
  return arena.execute(f);
}

}  // namespace nbflip::testing
