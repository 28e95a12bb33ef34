#pragma once
// Particles sorted by the cell that contains them (x fastest, like every grid), so that transfers
// gather each cell's particles from one contiguous range: race-free parallel P2G without locks,
// and cache-friendly traversal (neighbouring cells are neighbouring in memory).
#include <cstdint>
#include <vector>

#include "solver/grid/GridGeometry.h"
#include "solver/particles/Particles.h"

namespace nbflip {

struct ParticleBins {
  Vec3i cells = Vec3i::Zero();
  std::vector<std::uint32_t> start;  ///< particles of cell c are [start[c], start[c+1])

  /// Work arrays of the sort, kept so that re-sorting every substep allocates nothing.
  struct Scratch {
    std::vector<std::uint32_t> key, order, cursor;
    std::vector<Vec3f> vec3;
    std::vector<Mat3f> mat3;
    std::vector<std::uint64_t> ids;
  } scratch;

  std::uint32_t begin(std::size_t cell) const { return start[cell]; }
  std::uint32_t end(std::size_t cell) const { return start[cell + 1]; }
  std::uint32_t count(std::size_t cell) const { return start[cell + 1] - start[cell]; }
  /// The occupied i range [begin, end) of row `row` (j + cells.y() * k) of cells, both 0 when it
  /// holds no particle: a row's particles are one contiguous range, so its first and last
  /// occupied cells are found by binary search in the non-decreasing starts.
  void occupiedSpan(std::size_t row, int& begin, int& end) const;
};

/// Cell containing a world point, clamped into the grid.
Vec3i cellOf(const GridGeometry& g, const Vec3f& x);

/// Reorders `particles` by cell (stable within a cell: the order is the same on any thread count)
/// and fills `bins`, reusing its storage.
void sortParticlesByCell(Particles& particles, const GridGeometry& g, ParticleBins& bins);
/// The same, returning fresh bins.
ParticleBins sortParticlesByCell(Particles& particles, const GridGeometry& g);

/// Deterministic per-sample random numbers in [0,1): a hash of (seed, stream, index), so parallel
/// seeding gives the same particles on any thread count and a checkpoint only needs the counter.
double hashUniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t index);
/// Sample number `sample` of a stream as a point of the unit cube (three hashUniform draws).
Vec3d hashJitter(std::uint64_t seed, std::uint64_t stream, std::uint64_t sample);

}  // namespace nbflip
