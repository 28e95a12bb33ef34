#pragma once
// The one home of the solver's parallel loops: over the samples of a dense grid (by rows or by
// z-slabs), over particles, and order-preserving gathers of sample indices. Every loop here hands
// each sample or particle to exactly one call, so a body that writes only its own sample gives the
// same result on any number of threads. The inner loop always runs along x, the fastest storage
// axis.
#include <algorithm>
#include <cstddef>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_scan.h>
#include <tbb/task_arena.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/Vec.h"

namespace nbflip {

/// The threads a parallel loop started here can use: the arena's (nbflip runs each job in its
/// own), capped by a tbb::global_control (the benchmarks' --threads). Kernels whose only
/// concurrency cost is atomics take a plain path when this is 1.
inline int availableThreads() {
  return static_cast<int>(std::min<std::size_t>(
      static_cast<std::size_t>(tbb::this_task_arena::max_concurrency()),
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)));
}

/// Inclusive prefix sums in parallel: write(i, value(0) + ... + value(i)) for i in [0, n), in
/// increasing i within each chunk; returns the total. Exact (and so independent of the thread
/// count) for integer T.
template <class T, class Value, class Write>
T inclusivePrefixSums(std::size_t n, const Value& value, const Write& write) {
  return tbb::parallel_scan(
      tbb::blocked_range<std::size_t>(0, n, 16384), T{0},
      [&](const tbb::blocked_range<std::size_t>& r, T sum, bool isFinal) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          sum += value(i);
          if (isFinal) write(i, sum);
        }
        return sum;
      },
      [](T a, T b) { return a + b; });
}

/// Calls f(i, j, k) for every sample of a grid of `dims` samples, z-slabs in parallel.
template <class F>
void forEachSample(const Vec3i& dims, const F& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, dims.z()), [&](const tbb::blocked_range<int>& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i)
          f(i, j, k);
  });
}

/// Calls f(p) for p in [0, n) in parallel, in chunks of `grain` (particles: a few thousand, so
/// that a chunk's work outweighs the scheduling; flat grid arrays: 8192).
template <class F>
void forEachIndex(std::size_t n, const F& f, std::size_t grain = 2048) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain), [&](const auto& r) {
    for (std::size_t p = r.begin(); p < r.end(); ++p)
      f(p);
  });
}

/// Calls body(j, k) for every row of a grid of `dims` samples, rows in parallel.
template <class Body>
void parallelForRows(const Vec3i& dims, const Body& body) {
  const int ny = dims.y();
  tbb::parallel_for(tbb::blocked_range<int>(0, ny * dims.z()),
                    [&](const tbb::blocked_range<int>& r) {
                      for (int row = r.begin(); row < r.end(); ++row)
                        body(row % ny, row / ny);
                    });
}

/// The linear indices n (x fastest) for which pick(i, j, k, n) is true, among the samples that
/// candidates(j, k, test) offers of each row (it calls test(i) for them, i increasing; samples
/// it skips count as not picked), in increasing order whatever the thread count, written to
/// `out` (resized; its capacity is reused, so a caller that keeps `out` and `rowOffset`
/// allocates nothing once they have grown). Two parallel passes over the rows (count, then
/// write at the row's offset): pick and candidates run twice per row (they must be pure), which
/// is cheaper than a vector per row (tens of thousands of small allocations).
template <class Candidates, class Pick>
void gatherSamplesAmong(const Vec3i& dims, const Candidates& candidates, const Pick& pick,
                        std::vector<std::size_t>& rowOffset, std::vector<std::size_t>& out) {
  const int ny = dims.y(), rows = dims.y() * dims.z();
  const std::size_t nx = static_cast<std::size_t>(dims.x());
  rowOffset.assign(static_cast<std::size_t>(rows) + 1, 0);
  parallelForRows(dims, [&](int j, int k) {
    const std::size_t base = nx * static_cast<std::size_t>(j + ny * k);
    std::size_t count = 0;
    candidates(j, k, [&](int i) { count += pick(i, j, k, base + i) ? 1 : 0; });
    rowOffset[static_cast<std::size_t>(j + ny * k) + 1] = count;
  });
  for (int r = 0; r < rows; ++r)
    rowOffset[r + 1] += rowOffset[r];
  resizeWithHeadroom(out, rowOffset[rows]);
  parallelForRows(dims, [&](int j, int k) {
    const std::size_t base = nx * static_cast<std::size_t>(j + ny * k);
    std::size_t at = rowOffset[static_cast<std::size_t>(j + ny * k)];
    if (at == rowOffset[static_cast<std::size_t>(j + ny * k) + 1]) return;
    candidates(j, k, [&](int i) {
      if (pick(i, j, k, base + i)) out[at++] = base + i;
    });
  });
}

/// The same over every sample of every row.
template <class Pick>
void gatherSamples(const Vec3i& dims, const Pick& pick, std::vector<std::size_t>& rowOffset,
                   std::vector<std::size_t>& out) {
  const int nx = dims.x();
  gatherSamplesAmong(
      dims,
      [nx](int, int, const auto& test) {
        for (int i = 0; i < nx; ++i)
          test(i);
      },
      pick, rowOffset, out);
}

/// The same, returned in a new vector.
template <class Pick>
std::vector<std::size_t> gatherSamples(const Vec3i& dims, const Pick& pick) {
  std::vector<std::size_t> rowOffset, all;
  gatherSamples(dims, pick, rowOffset, all);
  return all;
}

/// (i, j, k) of linear index n on a grid of `dims` samples.
inline Vec3i unflatten(std::size_t n, const Vec3i& dims) {
  const std::size_t nx = static_cast<std::size_t>(dims.x());
  const std::size_t row = n / nx;
  return Vec3i(static_cast<int>(n - row * nx), static_cast<int>(row % dims.y()),
               static_cast<int>(row / dims.y()));
}

}  // namespace nbflip
