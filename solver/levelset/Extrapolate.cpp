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

}  // namespace

void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers,
                 LevelSetWorkspace& workspace) {
  if (layers < 0)
    throw std::runtime_error("extrapolate: layers must be >= 0, got " + std::to_string(layers));
  if (valid.dims() != field.dims())
    throw std::runtime_error("extrapolate: the valid mask and the field have different sizes");
  if (layers == 0) return;
  const Vec3i dims = field.dims();
  LevelSetWorkspace::Buffers& ws = workspace.buffers();

  // Each ring reads only values valid before it, so the result is independent of visiting order.
  // The first ring scans every sample, so its neighbour test works from (i, j, k) directly.
  const std::size_t sy = static_cast<std::size_t>(dims.x()), sz = sy * dims.y();
  std::vector<std::size_t>& front = ws.front;
  gatherSamples(
      dims,
      [&](int i, int j, int k, std::size_t n) {
        if (valid[n]) return false;
        return (i > 0 && valid[n - 1]) || (i + 1 < dims.x() && valid[n + 1]) ||
               (j > 0 && valid[n - sy]) || (j + 1 < dims.y() && valid[n + sy]) ||
               (k > 0 && valid[n - sz]) || (k + 1 < dims.z() && valid[n + sz]);
      },
      ws.rowOffset, front);
  std::vector<float>& value = ws.value;
  std::vector<unsigned char>& queued = ws.queued;
  if (queued.size() < valid.size()) queued.resize(valid.size(), 0);  // the largest grid seen
  for (int layer = 0; layer < layers && !front.empty(); ++layer) {
    resizeWithHeadroom(value, front.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t f = r.begin(); f < r.end(); ++f) {
                          double sum = 0.0;
                          int count = 0;
                          forEachNeighbour(front[f], dims, [&](std::size_t m) {
                            if (!valid[m]) return;
                            sum += field[m];
                            ++count;
                          });
                          value[f] = static_cast<float>(sum / count);
                        }
                      });
    // Writing a ring also clears its claims, so `queued` is all zero again when the call ends.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t f = r.begin(); f < r.end(); ++f) {
                          field[front[f]] = value[f];
                          valid[front[f]] = 1;
                          queued[front[f]] = 0;
                        }
                      });
    if (layer + 1 == layers) break;
    // The next ring: the still-invalid neighbours of this one, each once (claimed through
    // `queued`). The ring's order depends on the threads; its values do not, since every value
    // of a ring reads only samples valid before it.
    for (auto& mine : ws.found)
      mine.clear();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, front.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        auto& mine = ws.found.local();
                        for (std::size_t f = r.begin(); f < r.end(); ++f)
                          forEachNeighbour(front[f], dims, [&](std::size_t m) {
                            if (valid[m]) return;
                            std::atomic_ref<unsigned char> claim(queued[m]);
                            if (claim.exchange(1, std::memory_order_relaxed) == 0)
                              mine.push_back(m);
                          });
                      });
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
}

void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers) {
  LevelSetWorkspace workspace;
  extrapolate(field, valid, layers, workspace);
}

void extrapolate(MacGrid& velocity, FaceMask& valid, int layers, LevelSetWorkspace& workspace) {
  for (int a = 0; a < 3; ++a)
    extrapolate(velocity[a], valid[a], layers, workspace);
}

void extrapolate(MacGrid& velocity, FaceMask& valid, int layers) {
  LevelSetWorkspace workspace;
  extrapolate(velocity, valid, layers, workspace);
}

}  // namespace nbflip
