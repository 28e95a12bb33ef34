#include "solver/grid/ActiveTiles.h"

#include <algorithm>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nbflip {

void ActiveTiles::build(const Field3<float>& phi, float airFrom, float deepTo) {
  if (phi.location() != Location::CellCenter)
    throw std::invalid_argument("ActiveTiles::build: phi must be a cell-centred field");
  cells_ = phi.dims();
  for (int a = 0; a < 3; ++a)
    tiles_[a] = (cells_[a] + kTile - 1) / kTile;
  const std::size_t count = static_cast<std::size_t>(tiles_.x()) * tiles_.y() * tiles_.z();
  raw_.assign(count, 0);  // storage reused from the last build of this size
  kind_.assign(count, Kind::Active);

  // Each tile on its own: all air, all deep, or neither.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count), [&](const auto& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      Vec3i lo, hi;
      cellRange(static_cast<std::uint32_t>(t), lo, hi);
      bool air = true, deep = true;
      for (int k = lo.z(); k < hi.z() && (air || deep); ++k)
        for (int j = lo.y(); j < hi.y(); ++j) {
          // Integer flags combined bitwise over a row pointer: the tile's rows are tested
          // without a branch per cell.
          const float* row = &phi(0, j, k);
          unsigned rowAir = 1, rowDeep = 1;
          for (int i = lo.x(); i < hi.x(); ++i) {
            rowAir &= static_cast<unsigned>(row[i] >= airFrom);
            rowDeep &= static_cast<unsigned>(row[i] <= deepTo);
          }
          air = air && rowAir;
          deep = deep && rowDeep;
        }
      raw_[t] = static_cast<std::uint8_t>((air ? 1 : 0) | (deep ? 2 : 0));
    }
  });
  // A tile is air (deep) only if its 26 neighbours are too.
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_.z()), [&](const auto& r) {
    for (int tk = r.begin(); tk < r.end(); ++tk)
      for (int tj = 0; tj < tiles_.y(); ++tj)
        for (int ti = 0; ti < tiles_.x(); ++ti) {
          std::uint8_t all = 3;
          for (int dk = std::max(0, tk - 1); dk <= std::min(tiles_.z() - 1, tk + 1); ++dk)
            for (int dj = std::max(0, tj - 1); dj <= std::min(tiles_.y() - 1, tj + 1); ++dj)
              for (int di = std::max(0, ti - 1); di <= std::min(tiles_.x() - 1, ti + 1); ++di)
                all &= raw_[static_cast<std::size_t>(di) +
                            static_cast<std::size_t>(tiles_.x()) *
                                (static_cast<std::size_t>(dj) +
                                 static_cast<std::size_t>(tiles_.y()) * dk)];
          const std::size_t t =
              static_cast<std::size_t>(ti) +
              static_cast<std::size_t>(tiles_.x()) *
                  (static_cast<std::size_t>(tj) + static_cast<std::size_t>(tiles_.y()) * tk);
          kind_[t] = (all & 1) ? Kind::Air : (all & 2) ? Kind::Deep : Kind::Active;
        }
  });
  nonAir_.clear();
  nonAirCells_ = 0;
  rowNonAir_.assign(static_cast<std::size_t>(tiles_.y()) * tiles_.z(), 0);
  for (std::size_t t = 0; t < count; ++t) {
    if (kind_[t] == Kind::Air) continue;
    nonAir_.push_back(static_cast<std::uint32_t>(t));
    rowNonAir_[t / static_cast<std::size_t>(tiles_.x())] = 1;
    Vec3i lo, hi;
    cellRange(static_cast<std::uint32_t>(t), lo, hi);
    const Vec3i span = hi - lo;
    nonAirCells_ += static_cast<std::size_t>(span.x()) * span.y() * span.z();
  }
}

std::size_t ActiveTiles::count(Kind k) const {
  return static_cast<std::size_t>(std::count(kind_.begin(), kind_.end(), k));
}

void ActiveTiles::cellRange(std::uint32_t t, Vec3i& lo, Vec3i& hi) const {
  const int ti = static_cast<int>(t % static_cast<std::uint32_t>(tiles_.x()));
  const std::uint32_t rest = t / static_cast<std::uint32_t>(tiles_.x());
  const int tj = static_cast<int>(rest % static_cast<std::uint32_t>(tiles_.y()));
  const int tk = static_cast<int>(rest / static_cast<std::uint32_t>(tiles_.y()));
  lo = Vec3i(ti, tj, tk) * kTile;
  hi = (lo + Vec3i::Constant(kTile)).cwiseMin(cells_);
}

}  // namespace nbflip
