#include "solver/scene/Scene.h"

#include <algorithm>

namespace nbflip {

GridGeometry DomainSettings::geometry() const {
  GridGeometry g;
  g.h = cellSize();
  g.origin = min;
  const Vec3d extent = max - min;
  for (int a = 0; a < 3; ++a) {
    // Round, not ceil, so a side that is an exact multiple of h never gains a sliver cell.
    g.cells[a] = std::max(1, static_cast<int>(std::lround(extent[a] / g.h)));
  }
  return g;
}

const char* toString(Method m) {
  switch (m) {
    case Method::Pic:
      return "pic";
    case Method::Flip:
      return "flip";
    case Method::Apic:
      return "apic";
    case Method::NbFlip:
      return "nbflip";
  }
  return "?";
}

const char* toString(Preconditioner p) {
  switch (p) {
    case Preconditioner::Mic0:
      return "mic0";
    case Preconditioner::Multigrid:
      return "multigrid";
    case Preconditioner::None:
      return "none";
  }
  return "?";
}

const char* toString(Boundary b) {
  return b == Boundary::Wall ? "wall" : "open";
}

}  // namespace nbflip
