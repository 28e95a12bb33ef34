// The particle level set phi^p of NB-FLIP (Ferstl et al. 2016): the union of spheres of
// the liquid particles, evaluated at cell centres by a nearest-particle search over a cell binning.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/ParallelLoops.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

// The neighbour cells whose box comes within `reach` (in cells) of a cell centre, as rows along
// x: for each (dj, dk), the cells dj, dk with di in [-reach, reach]. Particles are binned by cell
// in cell order, so a row's particles are one range of the binning, two loads however many of
// its cells are empty; searched cell by cell, a cell in the air visited some 117 cells (mostly
// empty) for 33 particles on basin_dam 64^3.
struct RowSegment {
  int dj = 0, dk = 0;
  int reach = 0;      ///< the largest |di| whose cell comes within the search's reach
  double gap2 = 0.0;  ///< squared distance from a cell centre to the row's nearest box, h=1
  /// Linear index step to cell (0, dj, dk) on the grid of the last search.
  std::ptrdiff_t delta = 0;
};

// The rows nearest first, so that the search can stop once the next row is farther than the best
// particle so far. `extent` is the largest offset along an axis: a cell farther than that from
// every cell holding particles finds none (the box of a cell m cells away along an axis is
// m - 1/2 away), so only cells within it of an occupied one are searched.
std::vector<RowSegment> searchRows(double reach, int& extent) {
  const int scan = static_cast<int>(std::ceil(reach + 0.5));
  const auto gap = [](int d) { return std::max(std::abs(d) - 0.5, 0.0); };
  std::vector<RowSegment> rows;
  extent = 0;
  for (int k = -scan; k <= scan; ++k)
    for (int j = -scan; j <= scan; ++j) {
      RowSegment row{j, k, -1, gap(j) * gap(j) + gap(k) * gap(k)};
      for (int i = 0; i <= scan; ++i)
        if (gap(i) * gap(i) + row.gap2 < reach * reach) row.reach = i;
      if (row.reach < 0) continue;
      rows.push_back(row);
      extent = std::max({extent, row.reach, std::abs(j), std::abs(k)});
    }
  std::stable_sort(rows.begin(), rows.end(),
                   [](const RowSegment& a, const RowSegment& b) { return a.gap2 < b.gap2; });
  return rows;
}

// searchRows for the reach and grid of the last call on this thread (a run keeps one of each),
// with each row's linear index step on that grid, so a substep does not rebuild and sort the
// list. Returned by reference: parallel loops must capture it, since a thread_local named inside
// them would be each worker's own.
const std::vector<RowSegment>& cachedSearchRows(double reach, const Vec3i& dims, int& extent) {
  static thread_local std::vector<RowSegment> rows;
  static thread_local double cachedReach = -1.0;
  static thread_local Vec3i cachedDims = Vec3i::Zero();
  static thread_local int cachedExtent = 0;
  if (reach != cachedReach || dims != cachedDims) {
    rows = searchRows(reach, cachedExtent);
    const std::ptrdiff_t sy = dims.x(), sz = sy * dims.y();
    for (RowSegment& r : rows)
      r.delta = sy * r.dj + sz * r.dk;
    cachedReach = reach;
    cachedDims = dims;
  }
  extent = cachedExtent;
  return rows;
}

// The cells whose search (the rows of searchRows) meets a cell holding particles: a mask over the
// box of the occupied cells widened by `extent` and clamped to the grid, false outside it. Any
// other cell would examine no particle and end at the far value, so the union of spheres
// searches exactly the cells it marks and sets the rest directly, with the same result. Marking
// the cube of `extent` cells around each occupied cell instead (an L-infinity dilation) put twice
// the search's own 165 cells in it: on basin_dam 64^3 a third of the searched cells found no
// particle, and they made 80% of the row visits. Only the box is marked, so a small cloud in a
// large box costs its own box, not the grid's.
class NearOccupied {
 public:
  NearOccupied(const ParticleBins& bins, const std::vector<RowSegment>& rows, int extent);
  /// Row (j, k) of the mask, or nullptr if the row has no cell in the box.
  const std::uint64_t* row(int j, int k) const {
    if (!(j >= lo_.y() && k >= lo_.z() && j < hi_.y() && k < hi_.z())) return nullptr;
    const std::size_t r = static_cast<std::size_t>(j - lo_.y()) +
                          static_cast<std::size_t>(hi_.y() - lo_.y()) * (k - lo_.z());
    return mask_->data() + r * words_;
  }
  /// Whether cell i of a row from row() is marked; i in [firstX, endX).
  bool marked(const std::uint64_t* row, int i) const {
    const int x = i - lo_.x();
    return (row[x >> 6] >> (x & 63)) & 1u;
  }
  /// The box's cells along x: [firstX, endX).
  int firstX() const { return lo_.x(); }
  int endX() const { return hi_.x(); }

 private:
  Vec3i lo_ = Vec3i::Zero(), hi_ = Vec3i::Zero();  ///< the box [lo, hi) in cells
  /// Over the box, a bit per cell: words_ 64-bit words per row along x, rows y then z.
  std::vector<std::uint64_t>* mask_ = nullptr;  ///< each calling thread's own
  std::size_t words_ = 0;
};

NearOccupied::NearOccupied(const ParticleBins& bins, const std::vector<RowSegment>& rows,
                           int extent) {
  // Kept from call to call (capacity reused); inside the parallel loops below the
  // thread_locals' names would be the workers' own.
  static thread_local std::vector<std::uint64_t> mask;
  static thread_local std::vector<std::uint64_t> runs;
  mask_ = &mask;
  const Vec3i n = bins.cells;
  // The occupied cells' box, from each row's occupied span.
  struct Box {
    Vec3i lo, hi;
  };
  const Box none{n, Vec3i::Zero()};
  const Box box = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, n.y() * n.z()), none,
      [&](const tbb::blocked_range<int>& r, Box b) {
        for (int row = r.begin(); row < r.end(); ++row) {
          int begin = 0, end = 0;
          bins.occupiedSpan(static_cast<std::size_t>(row), begin, end);
          if (begin >= end) continue;
          const Vec3i first(begin, row % n.y(), row / n.y());
          const Vec3i last(end, first.y() + 1, first.z() + 1);
          b.lo = b.lo.cwiseMin(first);
          b.hi = b.hi.cwiseMax(last);
        }
        return b;
      },
      [](Box a, const Box& b) {
        a.lo = a.lo.cwiseMin(b.lo);
        a.hi = a.hi.cwiseMax(b.hi);
        return a;
      });
  if ((box.lo.array() >= box.hi.array()).any()) {
    lo_ = hi_ = Vec3i::Zero();
    return;
  }
  lo_ = (box.lo - Vec3i::Constant(extent)).cwiseMax(0);
  hi_ = (box.hi + Vec3i::Constant(extent)).cwiseMin(n);
  const Vec3i d = hi_ - lo_;
  const Vec3i lo = lo_;
  // Bit rows: a row's dilation along x is two shifts per word, and OR-ing the search's 45 rows
  // into a cell row a word operation per 64 cells (a byte per cell took 4 ms per call at 64^3).
  const std::size_t words = (static_cast<std::size_t>(d.x()) + 63) / 64;
  const std::size_t rowCount = static_cast<std::size_t>(d.y()) * d.z();
  const std::size_t level = rowCount * words;
  words_ = words;
  // Level m of runs: the occupied cells of the box widened by m cells along x, m = 0..extent
  // (bits past the box's end may be set; no query reads them).
  std::vector<std::uint64_t>& run = runs;
  run.resize(level * (static_cast<std::size_t>(extent) + 1));
  parallelForRows(d, [&](int j, int k) {
    const std::size_t row = static_cast<std::size_t>(j) + static_cast<std::size_t>(d.y()) * k;
    const std::size_t c =
        static_cast<std::size_t>(lo.x()) +
        static_cast<std::size_t>(n.x()) *
            (static_cast<std::size_t>(lo.y() + j) + static_cast<std::size_t>(n.y()) * (lo.z() + k));
    std::uint64_t* occupied = run.data() + row * words;
    std::fill_n(occupied, words, std::uint64_t{0});
    for (int i = 0; i < d.x(); ++i)
      if (bins.start[c + i + 1] > bins.start[c + i])
        occupied[i >> 6] |= std::uint64_t{1} << (i & 63);
    for (int m = 1; m <= extent; ++m) {
      const std::uint64_t* in = run.data() + level * (m - 1) + row * words;
      std::uint64_t* out = run.data() + level * m + row * words;
      for (std::size_t w = 0; w < words; ++w) {
        const std::uint64_t below = w > 0 ? in[w - 1] >> 63 : 0;
        const std::uint64_t above = w + 1 < words ? in[w + 1] << 63 : 0;
        out[w] = in[w] | (in[w] << 1) | below | (in[w] >> 1) | above;
      }
    }
  });
  // A cell's search meets an occupied cell when one of its rows (dj, dk, reach) does: the row's
  // cell at (dj, dk) widened by its reach along x. Rows off the box hold no occupied cell.
  mask.resize(level);
  std::vector<std::uint64_t>& m = mask;
  parallelForRows(d, [&](int j, int k) {
    std::uint64_t* out =
        m.data() + (static_cast<std::size_t>(j) + static_cast<std::size_t>(d.y()) * k) * words;
    std::fill_n(out, words, std::uint64_t{0});
    for (const RowSegment& r : rows) {
      const int jj = j + r.dj, kk = k + r.dk;
      if (jj < 0 || jj >= d.y() || kk < 0 || kk >= d.z()) continue;
      const std::uint64_t* in =
          run.data() + level * static_cast<std::size_t>(r.reach) +
          (static_cast<std::size_t>(jj) + static_cast<std::size_t>(d.y()) * kk) * words;
      for (std::size_t w = 0; w < words; ++w)
        out[w] |= in[w];
    }
  });
}

// The union of spheres at every cell centre, from particle positions grouped by cell: the
// particles of cell c are binned[start[c] .. start[c+1]) (bins.start).
// With a cap, the result is min(cap + capShift, union) per cell, and the cap prunes the search:
// a cell whose cap is below -radius (no sphere can go deeper) needs none.
struct Cap {
  const CellField* field = nullptr;
  float shift = 0.0f;
};

void unionOfSpheres(const Vec3f* binned, const ParticleBins& bins, double radius, float farValue,
                    const Cap& cap, CellField& phi) {
  const GridGeometry& g = phi.geometry();
  const Vec3i n = phi.dims();
  const double h = g.h;
  // Distances are exact up to `reach` = radius + 2h from the cell centre; that covers the
  // combination band phi^p is used in (phi = min(phi^0 + h, phi^p)), farther cells get farValue.
  const double reach = radius / h + 2.0;
  int extent = 0;
  const std::vector<RowSegment>& rows = cachedSearchRows(reach, n, extent);
  const NearOccupied near(bins, rows, extent);
  const std::uint32_t* start = bins.start.data();
  const double reach2 = reach * reach * h * h;
  const double h2 = h * h, invH2 = 1.0 / h2;

  parallelForRows(n, [&](int j, int k) {
    // First every cell as if no sphere reached it, min(cap, far): one loop over the row that
    // the compiler vectorises (most of a large box's rows hold nothing else). Then the searched
    // cells, only within the box of the occupied cells.
    float* out = &phi(0, j, k);
    const float* capRow = cap.field ? &(*cap.field)(0, j, k) : nullptr;
    if (capRow) {
      for (int i = 0; i < n.x(); ++i)
        out[i] = std::min(capRow[i] + cap.shift, farValue);
    } else {
      std::fill(out, out + n.x(), farValue);
    }
    const std::uint64_t* nearRow = near.row(j, k);
    if (!nearRow) return;
    // Away from the grid's sides every row of the search is in the grid: no bounds test per row.
    const bool interior = j >= extent && j + extent < n.y() && k >= extent && k + extent < n.z();
    for (int i = near.firstX(); i < near.endX(); ++i) {
      const float bound = capRow ? capRow[i] + cap.shift : farValue;
      if (!near.marked(nearRow, i) || bound <= -radius) continue;  // min(cap, far) already
      const std::size_t cell = phi.index(i, j, k);
      const Vec3f x = g.cellCenter(i, j, k).cast<float>();
      // Particles farther than the cap's distance cannot lower the result.
      const double capReach = static_cast<double>(bound) + radius;
      double best2 = std::min(reach2, capReach * capReach);
      bool hit = false;  // a particle nearer than both reach and the cap
      for (const RowSegment& r : rows) {
        if (r.gap2 * h2 >= best2) break;
        if (!interior && (j + r.dj < 0 || j + r.dj >= n.y() || k + r.dk < 0 || k + r.dk >= n.z()))
          continue;
        // The row's cells whose box is nearer than the best so far: |di| - 1/2 within the room
        // the row's own gap leaves.
        const double room = best2 * invH2 - r.gap2;
        int m = r.reach;
        while (m > 0 && (m - 0.5) * (m - 0.5) >= room)
          --m;
        const int lo = std::max(-m, -i), hi = std::min(m, n.x() - 1 - i);
        const std::size_t first =
            static_cast<std::size_t>(static_cast<std::ptrdiff_t>(cell) + r.delta + lo);
        const std::uint32_t end = start[first + static_cast<std::size_t>(hi - lo) + 1];
        for (std::uint32_t p = start[first]; p < end; ++p) {
          const double d2 = (binned[p] - x).squaredNorm();
          if (d2 < best2) {
            best2 = d2;
            hit = true;
          }
        }
      }
      const float value = hit ? static_cast<float>(std::sqrt(best2) - radius) : farValue;
      out[i] = std::min(bound, value);
    }
  });
}

void requireValidInput(const Particles& particles, double radius, const CellField& phi) {
  if (phi.location() != Location::CellCenter)
    throw std::runtime_error("particleLevelSet: phi must be a cell-centred field");
  if (!(radius > 0.0) || !std::isfinite(radius))
    throw std::runtime_error("particleLevelSet: radius must be finite and > 0, got " +
                             std::to_string(radius));
  const std::size_t count = particles.size();
  if (phi.size() >= std::numeric_limits<std::uint32_t>::max() ||
      count >= std::numeric_limits<std::uint32_t>::max())
    throw std::runtime_error("particleLevelSet: more than 2^32 cells or particles");
  // A particle with a non-finite position has no cell; report the first such one.
  const std::size_t firstBad = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, count), count,
      [&](const tbb::blocked_range<std::size_t>& r, std::size_t best) {
        for (std::size_t p = r.begin(); p < r.end() && p < best; ++p)
          if (!particles.position[p].allFinite()) return p;
        return best;
      },
      [](std::size_t a, std::size_t b) { return std::min(a, b); });
  if (firstBad < count)
    throw std::runtime_error("particleLevelSet: particle " + std::to_string(firstBad) +
                             " has a non-finite position");
}

void requireMatchingBins(const Particles& particles, const ParticleBins& bins,
                         const CellField& phi) {
  if (bins.cells != phi.dims() || bins.start.size() != phi.size() + 1 ||
      bins.start.back() != particles.size())
    throw std::runtime_error("particleLevelSet: the bins do not match the grid or the particles");
}

}  // namespace

void particleLevelSet(const Particles& particles, double radius, float farValue, CellField& phi) {
  requireValidInput(particles, radius, phi);
  // Particles outside the grid go to the nearest border cell: a cell centre lies inside the grid,
  // so its distance to such a border cell's box is still a lower bound on its distance to the
  // particle, and the early exit of the search stays exact.
  Particles sorted;
  sorted.position = particles.position;
  sorted.velocity.resize(particles.size());
  const ParticleBins bins = sortParticlesByCell(sorted, phi.geometry());
  unionOfSpheres(sorted.position.data(), bins, radius, farValue, Cap{}, phi);
}

void particleLevelSet(const Particles& particles, const ParticleBins& bins, double radius,
                      float farValue, CellField& phi) {
  requireValidInput(particles, radius, phi);
  requireMatchingBins(particles, bins, phi);
  unionOfSpheres(particles.position.data(), bins, radius, farValue, Cap{}, phi);
}

void particleLevelSetMin(const Particles& particles, const ParticleBins& bins, double radius,
                         float farValue, const CellField& cap, float capShift, CellField& phi) {
  requireValidInput(particles, radius, phi);
  requireMatchingBins(particles, bins, phi);
  if (cap.dims() != phi.dims() || cap.location() != Location::CellCenter)
    throw std::runtime_error("particleLevelSetMin: the cap field does not match phi's grid");
  // Each row of phi is written before its cap is read again.
  if (&cap == &phi) throw std::runtime_error("particleLevelSetMin: the cap must not be phi itself");
  unionOfSpheres(particles.position.data(), bins, radius, farValue, Cap{&cap, capShift}, phi);
}

}  // namespace nbflip
