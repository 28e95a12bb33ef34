#include "solver/levelset/MaskDilation.h"

#include <cstddef>
#include <limits>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nbflip {
namespace {

// One axis: a sample is set if a set sample lies within `radius` along the line. The nearest
// set sample behind and ahead is tracked in two linear scans.
void dilateLines(Array3<unsigned char>& mask, int axis, int radius) {
  const Vec3i d = mask.dims();
  const std::size_t stride[3] = {1, static_cast<std::size_t>(d.x()),
                                 static_cast<std::size_t>(d.x()) * d.y()};
  const int length = d[axis];
  const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
  const int lines = d[a1] * d[a2];
  unsigned char* data = mask.data();
  tbb::parallel_for(tbb::blocked_range<int>(0, lines), [&](const tbb::blocked_range<int>& r) {
    std::vector<unsigned char> out(length);
    for (int line = r.begin(); line < r.end(); ++line) {
      const std::size_t base = stride[a1] * (line % d[a1]) + stride[a2] * (line / d[a1]);
      unsigned char* p = data + base;
      const std::size_t s = stride[axis];
      long last = std::numeric_limits<int>::min() / 2;
      for (int t = 0; t < length; ++t) {
        if (p[s * t]) last = t;
        out[t] = (t - last <= radius) ? 1 : 0;
      }
      long next = std::numeric_limits<int>::max() / 2;
      for (int t = length - 1; t >= 0; --t) {
        if (p[s * t]) next = t;
        if (next - t <= radius) out[t] = 1;
      }
      for (int t = 0; t < length; ++t)
        p[s * t] = out[t];
    }
  });
}

}  // namespace

void dilateBox(Array3<unsigned char>& mask, int radius) {
  if (radius <= 0 || mask.size() == 0) return;
  for (int axis = 0; axis < 3; ++axis)
    dilateLines(mask, axis, radius);
}

}  // namespace nbflip
