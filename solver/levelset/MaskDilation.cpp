#include "solver/levelset/MaskDilation.h"

#include <cstddef>
#include <cstdint>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nbflip {
namespace {

// A sample becomes set if a set sample lies within `radius` along the line: the nearest set
// sample behind and ahead is tracked in a forward and a backward scan. The scans run over whole
// x-rows at once (`width` contiguous samples `stride` apart along the line), so that the y and z
// passes read memory contiguously like the x pass.
void dilateRows(unsigned char* first, std::size_t width, std::size_t stride, int length, int radius,
                std::vector<std::int32_t>& last, std::vector<unsigned char>& out) {
  last.assign(width, -radius - 1);
  out.assign(width * length, 0);
  for (int t = 0; t < length; ++t) {
    const unsigned char* p = first + stride * t;
    unsigned char* o = out.data() + width * t;
    for (std::size_t x = 0; x < width; ++x) {
      if (p[x]) last[x] = t;
      o[x] = t - last[x] <= radius;
    }
  }
  last.assign(width, length + radius + 1);
  for (int t = length - 1; t >= 0; --t) {
    unsigned char* p = first + stride * t;
    const unsigned char* o = out.data() + width * t;
    for (std::size_t x = 0; x < width; ++x) {
      if (p[x]) last[x] = t;
      p[x] = o[x] | (last[x] - t <= radius);
    }
  }
}

}  // namespace

void dilateBox(Array3<unsigned char>& mask, int radius) {
  if (radius <= 0 || mask.size() == 0) return;
  const Vec3i d = mask.dims();
  const std::size_t nx = d.x(), slab = nx * d.y();
  unsigned char* data = mask.data();
  // Each worker keeps its line buffers for the life of the thread: the level set dilates a mask
  // every substep, and buffers per task were hundreds of allocations per call.
  const auto pass = [&](int lines, auto&& run) {
    tbb::parallel_for(tbb::blocked_range<int>(0, lines), [&](const tbb::blocked_range<int>& r) {
      static thread_local std::vector<std::int32_t> last;
      static thread_local std::vector<unsigned char> out;
      for (int line = r.begin(); line < r.end(); ++line)
        run(line, last, out);
    });
  };
  // x: each row is one line; y: each z-slab is nx lines; z: each y-row is nx lines.
  pass(d.y() * d.z(), [&](int row, auto& last, auto& out) {
    dilateRows(data + nx * row, 1, 1, d.x(), radius, last, out);
  });
  pass(d.z(), [&](int k, auto& last, auto& out) {
    dilateRows(data + slab * k, nx, nx, d.y(), radius, last, out);
  });
  pass(d.y(), [&](int j, auto& last, auto& out) {
    dilateRows(data + nx * j, nx, slab, d.z(), radius, last, out);
  });
}

}  // namespace nbflip
