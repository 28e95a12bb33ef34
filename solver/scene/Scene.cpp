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

std::vector<MeshReference> meshReferences(const Scene& scene) {
  std::vector<MeshReference> refs;
  auto add = [&](const ShapeSettings& shape, const char* list, std::size_t i) {
    if (shape.kind == ShapeKind::Mesh)
      refs.push_back({std::string("/") + list + "/" + std::to_string(i) + "/mesh", shape.mesh});
  };
  for (std::size_t i = 0; i < scene.fluids.size(); ++i)
    add(scene.fluids[i].shape, "fluids", i);
  for (std::size_t i = 0; i < scene.emitters.size(); ++i)
    add(scene.emitters[i].shape, "emitters", i);
  for (std::size_t i = 0; i < scene.obstacles.size(); ++i)
    add(scene.obstacles[i].shape, "obstacles", i);
  return refs;
}

const char* toString(UpAxis a) {
  return a == UpAxis::Z ? "z" : "y";
}

}  // namespace nbflip
