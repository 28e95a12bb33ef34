#pragma once
// Several passes over the z-planes of a grid, each reading the previous pass's result on the
// plane itself and its two neighbours (red-black Gauss-Seidel half-sweeps, then a residual),
// run as one pass over memory: a wavefront where pass h works on plane f - h while pass 0 works
// on plane f, so the planes one pass leaves are still in cache when the next reads them. Run
// one after another over the whole grid, the passes read every level several times from main
// memory; at 128^3 that was half the multigrid V-cycle's time.
//
// In parallel, the planes are cut into one chunk per thread, of at least minimumChunk(stages)
// planes (each chunk boundary costs a fill, whose planes are read by every pass in turn; with
// too few planes per thread the passes run one after another, each parallel over planes). First
// every chunk runs the wavefront on what it can compute alone: pass h on its planes but the h
// nearest each neighbouring chunk (a trapezoid). Then, around every boundary between two chunks,
// the missing triangle of (pass, plane) pairs is filled, again as a wavefront. Every pair runs
// exactly once and sees exactly the inputs it sees when the passes run one after another, so
// the result is that of the plain sequence on any number of threads.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

#include <tbb/parallel_for.h>

#include "solver/grid/ParallelLoops.h"

namespace nbflip {

/// Contract of `stage(h, k)`, for h in [0, stages) and k in [0, planes): it writes only on plane
/// k, and reads on planes k - 1, k and k + 1 what stage h - 1 left there (for h = 0, what was
/// there before). The pipeline runs it after stage(h - 1, k') and before stage(h + 1, k') for
/// every |k' - k| <= 1. Calls of one stage on different planes must commute, reading nothing
/// that another call of the same stage writes (a red-black half-sweep writes one colour and
/// reads the other): neighbouring chunks run them concurrently, and in another order than the
/// plain sequence.
class PlanePipeline {
 public:
  /// Planes per chunk below which the fill regions of two neighbouring boundaries would meet.
  static int minimumChunk(int stages) { return std::max(1, 2 * stages); }

  /// Runs stage(h, k) for every pass h and plane k as described above, in up to `maxChunks`
  /// chunks (as many as threads by default); with one chunk, in one wavefront on the calling
  /// thread. With `planeCost` (planes entries: the work of a stage on each plane) the chunks
  /// hold about equal cost rather than equal plane counts. The result depends on neither.
  template <class Stage>
  static void run(int planes, int stages, const Stage& stage,
                  const std::uint32_t* planeCost = nullptr, int maxChunks = availableThreads()) {
    if (planes <= 0 || stages <= 0) return;
    if (maxChunks > 1 && planes < maxChunks * kPlanesPerThreadAndStage * stages) {
      // Too few planes per thread for the fill to be a small share (a coarse multigrid level,
      // which fits in cache anyway): the passes one after another, each parallel over planes.
      for (int h = 0; h < stages; ++h)
        tbb::parallel_for(0, planes, [&](int k) { stage(h, k); });
      return;
    }
    std::array<int, kMaxChunks + 1> start{};
    const int chunks =
        cutChunks(planes, minimumChunk(stages), std::min(maxChunks, kMaxChunks), planeCost, start);
    if (chunks < 2) {
      wavefront(
          0, planes - 1, stages, [&](int) { return 0; }, [&](int) { return planes - 1; }, stage);
      return;
    }
    const auto begin = [&](int c) { return start[c]; };
    const auto end = [&](int c) { return start[c + 1]; };
    // Pass h on a chunk's planes, less h planes at each side where another chunk lies.
    tbb::parallel_for(0, chunks, [&](int c) {
      const int k0 = begin(c), k1 = end(c) - 1;
      const int lowMargin = c > 0 ? 1 : 0, highMargin = c + 1 < chunks ? 1 : 0;
      wavefront(
          k0, k1, stages, [&](int h) { return k0 + lowMargin * h; },
          [&](int h) { return k1 - highMargin * h; }, stage);
    });
    // Around the boundary b between two chunks, pass h on planes [b - h, b + h - 1]: those the
    // trapezoids left out.
    tbb::parallel_for(1, chunks, [&](int c) {
      const int b = begin(c);
      wavefront(
          b - stages, b + stages - 1, stages, [&](int h) { return b - h; },
          [&](int h) { return b + h - 1; }, stage);
    });
  }

 private:
  static constexpr int kMaxChunks = 64;

  /// Chunk c is planes [start[c], start[c + 1]); returns the chunk count, at most maxChunks,
  /// each chunk at least minChunk planes. Cuts where the running cost passes the next equal
  /// share (equal plane counts without costs).
  static int cutChunks(int planes, int minChunk, int maxChunks, const std::uint32_t* cost,
                       std::array<int, kMaxChunks + 1>& start) {
    const int chunks = std::max(1, std::min(maxChunks, planes / minChunk));
    int cut = 1;
    if (!cost) {
      for (; cut < chunks; ++cut)
        start[cut] = cut * (planes / chunks);  // the last chunk takes the remainder
    } else {
      std::uint64_t total = 0, sum = 0;
      for (int k = 0; k < planes; ++k)
        total += cost[k];
      for (int k = 0; k + 1 < planes && cut < chunks; ++k) {
        sum += cost[k];
        const int next = k + 1;  // plane that would start chunk `cut`
        if (sum * static_cast<std::uint64_t>(chunks) >= total * static_cast<std::uint64_t>(cut) &&
            next - start[cut - 1] >= minChunk && planes - next >= minChunk * (chunks - cut))
          start[cut++] = next;
      }
    }
    start[cut] = planes;
    return cut;
  }

  /// Planes per thread and stage below which run() does not pipeline on several threads: each
  /// fill runs about stages^2 (pass, plane) pairs on one thread, a large share of a short chunk,
  /// and levels this small (coarse multigrid levels) mostly stay in cache without the pipeline.
  static constexpr int kPlanesPerThreadAndStage = 4;

  /// stage(h, k) for k in [lo(h), hi(h)] (within [first, last]), fronts f = first .. last +
  /// stages - 1 in order, at each front pass h on plane f - h for h = 0, 1, ...
  template <class Lo, class Hi, class Stage>
  static void wavefront(int first, int last, int stages, const Lo& lo, const Hi& hi,
                        const Stage& stage) {
    for (int f = first; f <= last + stages - 1; ++f)
      for (int h = 0; h < stages; ++h) {
        const int k = f - h;
        if (k >= std::max(first, lo(h)) && k <= std::min(last, hi(h))) stage(h, k);
      }
  }
};

}  // namespace nbflip
