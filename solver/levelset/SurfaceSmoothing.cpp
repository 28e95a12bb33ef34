// The particle level set's surface smoothing (LevelSet.h: smoothSurface).
#include <algorithm>
#include <cstddef>
#include <utility>

#include "solver/grid/ParallelLoops.h"
#include "solver/levelset/LevelSet.h"

namespace nbflip {
namespace {

/// The pass along x over one row of nx cells, the border cells repeating themselves.
/// The inner cells in a loop of their own over restrict pointers, so that it vectorises (with
/// the border clamps inside it did not).
[[gnu::noinline]] void smoothRowAlongX(const float* __restrict mid, float* __restrict o, int nx) {
  const auto at = [&](int i) { return mid[std::clamp(i, 0, nx - 1)]; };
  o[0] = 0.25f * at(-1) + 0.5f * mid[0] + 0.25f * at(1);
  for (int i = 1; i < nx - 1; ++i)
    o[i] = 0.25f * mid[i - 1] + 0.5f * mid[i] + 0.25f * mid[i + 1];
  if (nx > 1) o[nx - 1] = 0.25f * mid[nx - 2] + 0.5f * mid[nx - 1] + 0.25f * at(nx);
}

}  // namespace

void smoothSurface(CellField& phi, CellField& scratch) {
  // The passes alternate between the two fields instead of copying phi before each one, and
  // work on whole rows through pointers: along y and z a row's three inputs are three rows.
  if (scratch.dims() != phi.dims() || scratch.geometry() != phi.geometry() ||
      scratch.location() != phi.location())
    scratch = phi;  // the right grid; its values are overwritten
  const Vec3i n = phi.dims();
  const std::ptrdiff_t stride[3] = {1, n.x(), static_cast<std::ptrdiff_t>(n.x()) * n.y()};
  const CellField* src = &phi;
  CellField* dst = &scratch;
  for (int axis = 0; axis < 3; ++axis) {
    const float* in = src->array().data();
    float* out = dst->array().data();
    parallelForRows(n, [&](int j, int k) {
      const std::ptrdiff_t row = stride[1] * j + stride[2] * k;
      const float* mid = in + row;
      float* o = out + row;
      const int nx = n.x();
      if (axis == 0) {
        smoothRowAlongX(mid, o, nx);
        return;
      }
      const int at = axis == 1 ? j : k;
      const float* lo = at > 0 ? mid - stride[axis] : mid;
      const float* hi = at + 1 < n[axis] ? mid + stride[axis] : mid;
      for (int i = 0; i < nx; ++i)
        o[i] = 0.25f * lo[i] + 0.5f * mid[i] + 0.25f * hi[i];
    });
    src = dst;
    dst = dst == &scratch ? &phi : &scratch;
  }
  std::swap(phi, scratch);  // three passes leave the result in scratch; same grid, so swap
}

}  // namespace nbflip
