#pragma once
// The memory redistance and extrapolate keep between calls (LevelSetWorkspace::Buffers), shared
// by Redistance.cpp and Extrapolate.cpp only: callers see the opaque LevelSetWorkspace.
#include <cstddef>
#include <cstdint>
#include <vector>

#include <tbb/enumerable_thread_specific.h>

#include "solver/grid/Vec.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {

struct LevelSetWorkspace::Buffers {
  // gatherSamples' per-row offsets; extrapolate's first ring also keeps each row's first and
  // last valid sample.
  std::vector<std::size_t> rowOffset;
  std::vector<int> rowFirst, rowLast;

  // extrapolate: the current ring and its values, the next ring, and the claim flags of samples
  // queued for the next ring (all zero between calls: each ring clears its own).
  std::vector<std::size_t> front, ring;
  std::vector<float> value;
  std::vector<unsigned char> queued;
  tbb::enumerable_thread_specific<std::vector<std::size_t>> found;

  // redistance: interface cells and their closest points, each cell's choice (all "unreached"
  // between calls: the final pass resets what it reads), the fixed flags (likewise all zero),
  // sweep stamps that only grow across calls (so they need no clearing), and the offers.
  struct SurfacePoint {
    Vec3f x;       ///< closest point, cell units
    Vec3f normal;  ///< unit normal there (towards phi > 0), zero if unknown
  };
  struct Offer {
    std::size_t cell;
    std::int32_t point;  ///< the point the cell holds since the last sweep
  };
  std::vector<std::size_t> surface;
  /// Per row of cells: what its values hold (RowSummary bits in Redistance.cpp), and whether a
  /// sweep reached a cell of it (all zero between calls: the final pass clears them).
  std::vector<unsigned char> rowSummary, rowReached;
  std::vector<SurfacePoint> points;
  std::vector<std::uint64_t> choice;
  std::vector<unsigned char> fixed;
  std::vector<std::int32_t> stamp;
  std::int32_t lastStamp = 0;
  std::vector<Offer> offers, changed;
  tbb::enumerable_thread_specific<std::vector<std::size_t>> claimed;
};

}  // namespace nbflip
