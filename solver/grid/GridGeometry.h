#pragma once
// Where the simulation grid sits in the world: cell counts, cell size h and the world position of
// the grid's minimum corner. Cell (i,j,k) spans origin + h*[i,i+1] x h*[j,j+1] x h*[k,k+1].
#include <cstddef>

#include "solver/grid/Vec.h"

namespace nbflip {

/// The distance a level set holds where no surface is near (no obstacle; no liquid yet): farther
/// than any domain the scene's bounds allow, and small enough that a few of them added stay finite
/// in float. Level sets clamped to their band use the band's width instead (levelset/).
inline constexpr float kFarDistance = 1e6f;

struct GridGeometry {
  Vec3i cells = Vec3i(1, 1, 1);
  double h = 1.0;
  Vec3d origin = Vec3d::Zero();

  std::size_t cellCount() const {
    return static_cast<std::size_t>(cells.x()) * cells.y() * cells.z();
  }
  Vec3d extent() const { return cells.cast<double>() * h; }
  Vec3d maxCorner() const { return origin + extent(); }
  Vec3d cellCenter(int i, int j, int k) const {
    return origin + h * Vec3d(i + 0.5, j + 0.5, k + 0.5);
  }
  Vec3d node(int i, int j, int k) const { return origin + h * Vec3d(i, j, k); }
  /// Continuous index coordinates: cell (i,j,k) covers [i,i+1) on each axis.
  Vec3d toIndexSpace(const Vec3d& world) const { return (world - origin) / h; }
  /// The same grid: equal cell counts, cell size and origin (exact comparison).
  bool operator==(const GridGeometry& o) const {
    return cells == o.cells && h == o.h && origin == o.origin;
  }
  bool contains(const Vec3d& world) const {
    const Vec3d q = toIndexSpace(world);
    return q.x() >= 0 && q.y() >= 0 && q.z() >= 0 && q.x() <= cells.x() && q.y() <= cells.y() &&
           q.z() <= cells.z();
  }
};

}  // namespace nbflip
