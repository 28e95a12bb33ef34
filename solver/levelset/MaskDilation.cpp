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
  // x: each row is one line; y: each z-slab is nx lines; z: each y-row is nx lines.
  tbb::parallel_for(tbb::blocked_range<int>(0, d.y() * d.z()),
                    [&](const tbb::blocked_range<int>& r) {
                      std::vector<std::int32_t> last;
                      std::vector<unsigned char> out;
                      for (int row = r.begin(); row < r.end(); ++row)
                        dilateRows(data + nx * row, 1, 1, d.x(), radius, last, out);
                    });
  tbb::parallel_for(tbb::blocked_range<int>(0, d.z()), [&](const tbb::blocked_range<int>& r) {
    std::vector<std::int32_t> last;
    std::vector<unsigned char> out;
    for (int k = r.begin(); k < r.end(); ++k)
      dilateRows(data + slab * k, nx, nx, d.y(), radius, last, out);
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, d.y()), [&](const tbb::blocked_range<int>& r) {
    std::vector<std::int32_t> last;
    std::vector<unsigned char> out;
    for (int j = r.begin(); j < r.end(); ++j)
      dilateRows(data + nx * j, nx, slab, d.z(), radius, last, out);
  });
}

}  // namespace nbflip
