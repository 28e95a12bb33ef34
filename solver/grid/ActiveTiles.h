#pragma once
// The active set of a narrow-band step: the grid cut into tiles of 8^3 cells, each marked from a
// cell-centred level set as air (nothing below a threshold in it or any neighbouring tile), deep
// interior (every cell below a depth, likewise with its neighbours) or active (the rest: the
// surface, its band, and everything one tile around them). A phase whose work outside a region of
// phi is a copy or a no-op visits the active and deep tiles only; the neighbour rule keeps every
// sample whose stencil reads a cell of another tile (a face's two cells, a trilinear sample within
// a cell) inside the set, so the result is the dense path's bit for bit.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/grid/Field3.h"
#include "solver/grid/ParallelLoops.h"

namespace nbflip {

class ActiveTiles {
 public:
  static constexpr int kTile = 8;
  enum class Kind : std::uint8_t { Air, Deep, Active };

  /// Marks the tiles of phi's grid: air where every cell of the tile and its 26 neighbours has
  /// phi >= airFrom, deep where every such cell has phi <= deepTo, active otherwise.
  void build(const Field3<float>& phi, float airFrom, float deepTo);

  const Vec3i& tiles() const { return tiles_; }
  const Vec3i& cells() const { return cells_; }
  std::size_t tileCount() const { return kind_.size(); }
  /// Tile of a sample index along an axis (samples past the last cell, such as the far faces,
  /// belong to the last tile).
  int tileOf(int index, int axis) const {
    const int t = index / kTile;
    return t < tiles_[axis] ? t : tiles_[axis] - 1;
  }
  Kind kind(int ti, int tj, int tk) const {
    return kind_[static_cast<std::size_t>(ti) +
                 static_cast<std::size_t>(tiles_.x()) *
                     (static_cast<std::size_t>(tj) + static_cast<std::size_t>(tiles_.y()) * tk)];
  }
  /// Whether row (j, k) of samples along x (cells or faces of these tiles' grid) crosses a tile
  /// that is not air.
  bool rowCrossesNonAir(int j, int k) const {
    return rowNonAir_[static_cast<std::size_t>(tileOf(j, 1)) +
                      static_cast<std::size_t>(tiles_.y()) * tileOf(k, 2)] != 0;
  }
  /// Tiles that are not air (linear tile indices, increasing), and their cell count.
  const std::vector<std::uint32_t>& nonAir() const { return nonAir_; }
  std::size_t nonAirCells() const { return nonAirCells_; }
  std::size_t count(Kind k) const;
  /// Cell range [lo, hi) of linear tile t.
  void cellRange(std::uint32_t t, Vec3i& lo, Vec3i& hi) const;

 private:
  Vec3i cells_ = Vec3i::Zero();
  Vec3i tiles_ = Vec3i::Zero();
  std::vector<Kind> kind_;
  std::vector<std::uint8_t> raw_;  ///< per tile before the neighbour rule: bit 0 air, bit 1 deep
  std::vector<std::uint32_t> nonAir_;
  std::vector<std::uint8_t> rowNonAir_;  ///< per row of tiles (tj, tk): 1 if one is not air
  std::size_t nonAirCells_ = 0;
};

/// Cuts row (j, k) of a field `nx` samples long (cells or faces of the tiles' grid) at tile
/// borders: a stretch [i0, i1) that lies in air tiles goes to air(i0, i1), every other tile's
/// stretch to other(i0, i1), in increasing i; neighbouring stretches of one kind come in one
/// call (one per tile cost a call, and a loop too short to vectorise, per 8 samples: most of
/// what a large box's air rows took). A stretch is air only where row (j2, k2) crosses air tiles
/// too: for faces on a tile's lowest plane, whose other cell lies in the tile below. Without
/// tiles (the dense path) the row is one `other` stretch.
template <class Air, class Other>
void forEachStretchOfRows(const ActiveTiles* tiles, int nx, int j, int k, int j2, int k2,
                          const Air& air, const Other& other) {
  if (!tiles) {
    other(0, nx);
    return;
  }
  const int tj = tiles->tileOf(j, 1), tk = tiles->tileOf(k, 2);
  const int tj2 = tiles->tileOf(j2, 1), tk2 = tiles->tileOf(k2, 2);
  int open = 0;  // start of the stretch not yet handed over
  bool openIsAir = false;
  const auto handOver = [&](int end) {
    if (open >= end) return;
    if (openIsAir) {
      air(open, end);
    } else {
      other(open, end);
    }
    open = end;
  };
  for (int i = 0; i < nx;) {
    const int ti = tiles->tileOf(i, 0);
    const int end = ti + 1 == tiles->tiles().x() ? nx : (ti + 1) * ActiveTiles::kTile;
    const bool isAir = tiles->kind(ti, tj, tk) == ActiveTiles::Kind::Air &&
                       tiles->kind(ti, tj2, tk2) == ActiveTiles::Kind::Air;
    if (isAir != openIsAir) handOver(i);
    openIsAir = isAir;
    i = end;
  }
  handOver(nx);
}

/// forEachStretchOfRows of one row: its stretches of air tiles and of the others.
template <class Air, class Other>
void forEachStretchOfRow(const ActiveTiles* tiles, int nx, int j, int k, const Air& air,
                         const Other& other) {
  forEachStretchOfRows(tiles, nx, j, k, j, k, air, other);
}

/// forEachStretchOfRow over every row of a field with `dims`, as air(i0, i1, j, k) and
/// other(i0, i1, j, k), in parallel over rows.
template <class Air, class Other>
void forEachStretchByTile(const Vec3i& dims, const ActiveTiles* tiles, const Air& air,
                          const Other& other) {
  parallelForRows(dims, [&](int j, int k) {
    forEachStretchOfRow(
        tiles, dims.x(), j, k, [&](int i0, int i1) { air(i0, i1, j, k); },
        [&](int i0, int i1) { other(i0, i1, j, k); });
  });
}

/// forEachStretchByTile with every sample of a non-air stretch going to each(i, j, k).
template <class Air, class Each>
void forEachSampleByTile(const Vec3i& dims, const ActiveTiles* tiles, const Air& air,
                         const Each& each) {
  forEachStretchByTile(dims, tiles, air, [&](int i0, int i1, int j, int k) {
    for (int i = i0; i < i1; ++i)
      each(i, j, k);
  });
}

}  // namespace nbflip
