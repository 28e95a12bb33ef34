#include "solver/particles/ParticleBins.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/ParallelLoops.h"

namespace nbflip {

Vec3i cellOf(const GridGeometry& g, const Vec3f& x) {
  Vec3i c;
  for (int a = 0; a < 3; ++a) {
    const double q = (static_cast<double>(x[a]) - g.origin[a]) / g.h;
    c[a] = std::clamp(static_cast<int>(std::floor(q)), 0, g.cells[a] - 1);
  }
  return c;
}

void ParticleBins::occupiedSpan(std::size_t row, int& begin, int& end) const {
  const auto first = start.begin() + static_cast<std::ptrdiff_t>(row * cells.x());
  const auto last = first + cells.x();  // start[] of the next row's first cell
  if (*first == *last) {
    begin = end = 0;
    return;
  }
  // First cell c with start[c + 1] > start[row's first cell]; last c with start[c] < start of
  // the row's end.
  begin = static_cast<int>(std::upper_bound(first + 1, last + 1, *first) - first) - 1;
  end = static_cast<int>(std::lower_bound(first, last + 1, *last) - first);
}

void sortParticlesByCell(Particles& particles, const GridGeometry& g, ParticleBins& bins) {
  const std::size_t n = particles.size();
  const bool withIds = particles.hasIds();
  const std::size_t cellCount = g.cellCount();
  auto& key = bins.scratch.key;
  auto& order = bins.scratch.order;
  auto& cursor = bins.scratch.cursor;
  resizeWithHeadroom(key, n);
  resizeWithHeadroom(order, n);
  bins.cells = g.cells;
  bins.start.assign(cellCount + 1, 0);

  // Counting sort, stable: the keys in parallel, the counts and the scatter in input order on
  // the calling thread, the prefix sum and the permutations in parallel. Counting and
  // scattering with atomic increments on every thread (and then restoring each cell's input
  // order, to stay stable) was slower on 2 threads than this on one: basin_dam 128^3, 0.92
  // against 0.74 s over the first 0.7 s. The serial passes touch 4 + 8 bytes per particle.
  const auto keyOf = [&](std::size_t p) {
    const Vec3i c = cellOf(g, particles.position[p]);
    return static_cast<std::uint32_t>(c.x() + g.cells.x() * (c.y() + g.cells.y() * c.z()));
  };
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    for (std::size_t p = r.begin(); p < r.end(); ++p)
      key[p] = keyOf(p);
  });
  for (std::size_t p = 0; p < n; ++p)
    ++bins.start[key[p] + 1];
  // Counts -> starts: an inclusive prefix sum over every cell, in parallel (exact in integers).
  inclusivePrefixSums<std::uint32_t>(
      cellCount, [&](std::size_t c) { return bins.start[c + 1]; },
      [&](std::size_t c, std::uint32_t sum) { bins.start[c + 1] = sum; });
  cursor.assign(bins.start.begin(), bins.start.end() - 1);
  for (std::size_t p = 0; p < n; ++p)
    order[cursor[key[p]]++] = static_cast<std::uint32_t>(p);

  auto permute = [&](auto& values, auto& sorted) {
    resizeWithHeadroom(sorted, values.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
      for (std::size_t p = r.begin(); p < r.end(); ++p)
        sorted[p] = values[order[p]];
    });
    values.swap(sorted);  // the old storage becomes the next sort's scratch
  };
  permute(particles.position, bins.scratch.vec3);
  permute(particles.velocity, bins.scratch.vec3);
  if (particles.hasAffine()) permute(particles.affine, bins.scratch.mat3);
  if (withIds) permute(particles.id, bins.scratch.ids);
  if (particles.sampledVelocity.size() == n)
    permute(particles.sampledVelocity, bins.scratch.vec3);
  else
    particles.sampledVelocity.clear();
}

ParticleBins sortParticlesByCell(Particles& particles, const GridGeometry& g) {
  ParticleBins bins;
  sortParticlesByCell(particles, g, bins);
  return bins;
}

namespace {
std::uint64_t splitmix(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

double hashUniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  // Chained splitmix64 (Steele et al. 2014): each input passes through the full mixer.
  const std::uint64_t z = splitmix(splitmix(splitmix(seed) ^ stream) ^ index);
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

Vec3d hashJitter(std::uint64_t seed, std::uint64_t stream, std::uint64_t sample) {
  return Vec3d(hashUniform(seed, stream, 3 * sample), hashUniform(seed, stream, 3 * sample + 1),
               hashUniform(seed, stream, 3 * sample + 2));
}

}  // namespace nbflip
