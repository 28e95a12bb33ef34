// Extrapolation of sampled values into the samples where they are unknown, one ring of face
// neighbours at a time (the breadth-first extension of Bridson 2015, ch. 4, used for the
// velocity outside the liquid before advection).
#include <algorithm>
#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/ParallelLoops.h"
#include "solver/levelset/LevelSet.h"
#include "solver/levelset/LevelSetWorkspace.h"

namespace nbflip {
namespace {

// Calls visit(m) for the linear index m of every in-grid face neighbour of sample n, in a fixed
// order (-x, +x, -y, +y, -z, +z) so that sums over them are reproducible.
template <class Visit>
void forEachNeighbour(std::size_t n, const Vec3i& dims, const Visit& visit) {
  const Vec3i q = unflatten(n, dims);
  const std::size_t stride[3] = {1, static_cast<std::size_t>(dims.x()),
                                 static_cast<std::size_t>(dims.x()) * dims.y()};
  for (int a = 0; a < 3; ++a) {
    if (q[a] > 0) visit(n - stride[a]);
    if (q[a] + 1 < dims[a]) visit(n + stride[a]);
  }
}

// The first ring: the invalid samples with a face neighbour marked 1 (a ring source; a
// kKnownBoundary value starts no ring), in increasing index order (as gatherSamples would give
// them). Per row, the first and last source among the row's inner samples (all but the two at
// each end) bound where the ring can be: x-neighbours reach one beyond them, and the four
// neighbouring rows' inner spans hold every inner sample whose y or z neighbour is a source. The
// two samples at each end of a row are always tested. So a row far from the liquid costs a scan
// for a byte equal to 1.
void firstRing(const Field3<unsigned char>& valid, const ActiveTiles* tiles,
               LevelSetWorkspace::Buffers& ws, std::vector<std::size_t>& front) {
  const Vec3i dims = valid.dims();
  const int nx = dims.x(), ny = dims.y(), nz = dims.z(), rows = ny * nz;
  const std::size_t sy = static_cast<std::size_t>(nx), sz = sy * ny;
  const unsigned char* v = valid.array().data();
  std::vector<int>& first = ws.rowFirst;
  std::vector<int>& last = ws.rowLast;
  resizeWithHeadroom(first, static_cast<std::size_t>(rows));
  resizeWithHeadroom(last, static_cast<std::size_t>(rows));
  // With tiles, only rows that cross a tile that is not air are scanned. A source (marked 1)
  // lies within two cells of a cell below the air threshold (the caller's guarantee), and a ring
  // sample next to it within three: with tiles of 8 cells both lie in that cell's tile or a
  // neighbour of it, and no neighbour of such a tile is air.
  const auto searched = [&](int j, int k) { return !tiles || tiles->rowCrossesNonAir(j, k); };
  parallelForRows(dims, [&](int j, int k) {
    const std::size_t row = static_cast<std::size_t>(j + ny * k);
    first[row] = nx;  // no inner valid sample: first > last
    last[row] = -1;
    if (nx < 3 || !searched(j, k)) return;
    const unsigned char* begin = v + row * sy + 1;
    const unsigned char* end = v + row * sy + (nx - 1);
    const unsigned char* hit = std::find(begin, end, static_cast<unsigned char>(1));
    if (hit == end) return;
    const unsigned char* back = end - 1;
    while (*back != 1)
      --back;
    first[row] = static_cast<int>(hit - begin) + 1;
    last[row] = static_cast<int>(back - begin) + 1;
  });
  // Calls test(i) for the samples of row (j, k) that can be in the ring, in increasing order.
  const auto forCandidates = [&](int j, int k, const auto& test) {
    if (!searched(j, k)) return;
    const std::size_t row = static_cast<std::size_t>(j + ny * k);
    int lo = first[row] - 1, hi = last[row] + 1;
    const auto widen = [&](int jj, int kk) {
      if (jj < 0 || jj >= ny || kk < 0 || kk >= nz) return;
      const std::size_t r = static_cast<std::size_t>(jj + ny * kk);
      lo = std::min(lo, first[r]);
      hi = std::max(hi, last[r]);
    };
    widen(j - 1, k);
    widen(j + 1, k);
    widen(j, k - 1);
    widen(j, k + 1);
    for (int i = 0; i < std::min(2, nx); ++i)
      test(i);
    for (int i = std::max(lo, 2); i <= std::min(hi, nx - 3); ++i)
      test(i);
    for (int i = std::max(2, nx - 2); i < nx; ++i)
      test(i);
  };
  const auto pick = [&](int i, int j, int k, std::size_t n) {
    if (v[n]) return false;
    return (i > 0 && v[n - 1] == 1) || (i + 1 < nx && v[n + 1] == 1) || (j > 0 && v[n - sy] == 1) ||
           (j + 1 < ny && v[n + sy] == 1) || (k > 0 && v[n - sz] == 1) ||
           (k + 1 < nz && v[n + sz] == 1);
  };
  gatherSamplesAmong(dims, forCandidates, pick, ws.rowOffset, front);
}

}  // namespace

void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers,
                 LevelSetWorkspace& workspace, const ActiveTiles* tiles) {
  if (layers < 0)
    throw std::runtime_error("extrapolate: layers must be >= 0, got " + std::to_string(layers));
  if (valid.dims() != field.dims())
    throw std::runtime_error("extrapolate: the valid mask and the field have different sizes");
  if (tiles) {
    const Vec3i extra = field.dims() - tiles->cells();
    if ((extra.array() < 0).any() || (extra.array() > 1).any())
      throw std::runtime_error("extrapolate: the tiles were built on another grid");
  }
  if (layers == 0) return;
  const Vec3i dims = field.dims();
  LevelSetWorkspace::Buffers& ws = workspace.buffers();

  // Each ring reads only values valid before it, so the result is independent of visiting order.
  std::vector<std::size_t>& front = ws.front;
  firstRing(valid, tiles, ws, front);
  std::vector<float>& value = ws.value;
  std::vector<unsigned char>& queued = ws.queued;
  if (queued.size() < valid.size()) queued.resize(valid.size(), 0);  // the largest grid seen
  // A ring's samples are marked queued until they are written; the first ring's here, the
  // others' when they are claimed. Writing a ring also clears its marks, so `queued` is all zero
  // again when the call ends.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t f = r.begin(); f < r.end(); ++f)
                        queued[front[f]] = 1;
                    });
  for (int layer = 0; layer < layers && !front.empty(); ++layer) {
    resizeWithHeadroom(value, front.size());
    const bool claimNext = layer + 1 < layers;
    for (auto& mine : ws.found)
      mine.clear();
    // One visit of each sample's neighbours: the mean of the valid ones, and the claims of the
    // next ring, the still-invalid neighbours not queued (not of this ring, not yet claimed).
    // Before, the claims were a second pass over the ring after it was written, which found the
    // neighbours (and the sample's coordinates) again. The claim is a relaxed load and store,
    // not an exchange (a locked instruction per neighbour): two threads may then both list a
    // sample, which computes and writes the same value twice. The ring's order depends on the
    // threads; its values do not, since every value of a ring reads only samples valid before
    // it.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        auto& mine = ws.found.local();
                        for (std::size_t f = r.begin(); f < r.end(); ++f) {
                          double sum = 0.0;
                          int count = 0;
                          forEachNeighbour(front[f], dims, [&](std::size_t m) {
                            if (valid[m]) {
                              sum += field[m];
                              ++count;
                              return;
                            }
                            if (!claimNext) return;
                            std::atomic_ref<unsigned char> claim(queued[m]);
                            if (claim.load(std::memory_order_relaxed) != 0) return;
                            claim.store(1, std::memory_order_relaxed);
                            mine.push_back(m);
                          });
                          value[f] = static_cast<float>(sum / count);
                        }
                      });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t f = r.begin(); f < r.end(); ++f) {
                          field[front[f]] = value[f];
                          valid[front[f]] = 1;
                          queued[front[f]] = 0;
                        }
                      });
    if (!claimNext) break;
    std::vector<std::size_t>& ring = ws.ring;
    std::size_t found = 0;
    for (const auto& mine : ws.found)
      found += mine.size();
    ring.clear();
    reserveWithHeadroom(ring, found);
    for (const auto& mine : ws.found)
      ring.insert(ring.end(), mine.begin(), mine.end());
    front.swap(ring);
  }
  // Rings cut short by `layers` leave no claim behind: the last ring claims nothing.
}

void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers) {
  LevelSetWorkspace workspace;
  extrapolate(field, valid, layers, workspace);
}

void extrapolate(MacGrid& velocity, FaceMask& valid, int layers, LevelSetWorkspace& workspace,
                 const ActiveTiles* tiles) {
  for (int a = 0; a < 3; ++a)
    extrapolate(velocity[a], valid[a], layers, workspace, tiles);
}

void extrapolate(MacGrid& velocity, FaceMask& valid, int layers) {
  LevelSetWorkspace workspace;
  extrapolate(velocity, valid, layers, workspace);
}

}  // namespace nbflip
