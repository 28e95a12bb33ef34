#pragma once
// Helpers shared by the level-set tests: fields sampled from a function and running code on a
// fixed thread count (grids come from tests/support/Grids.h).
#include <functional>

#include <tbb/task_arena.h>

#include "solver/grid/Field3.h"
#include "solver/grid/GridGeometry.h"
#include "tests/support/Grids.h"

namespace nbflip::testing {

/// A cell-centred field of f at the cell centres of g.
inline CellField sampleCells(const GridGeometry& g, const std::function<double(const Vec3d&)>& f) {
  CellField phi = makeCellField(g);
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i)
        phi(i, j, k) = static_cast<float>(f(g.cellCenter(i, j, k)));
  return phi;
}

/// Runs f on an arena of `threads` worker threads and returns its result.
template <class F>
auto withThreads(int threads, const F& f) {
  tbb::task_arena arena(threads);
  return arena.execute(f);
}

}  // namespace nbflip::testing
