#pragma once
// Scene shapes the tests place: ShapeSettings as the scene parser would produce them.
#include <string>

#include "solver/scene/Scene.h"

namespace nbflip::testing {

inline ShapeSettings shapeOf(ShapeKind kind, const Vec3d& scale = Vec3d::Ones()) {
  ShapeSettings s;
  s.kind = kind;
  s.transform.scale = scale;
  return s;
}

inline ShapeSettings box(const Vec3d& lo, const Vec3d& hi, const Vec3d& scale = Vec3d::Ones()) {
  ShapeSettings s = shapeOf(ShapeKind::Box, scale);
  s.min = lo;
  s.max = hi;
  return s;
}

inline ShapeSettings sphere(const Vec3d& c, double r, const Vec3d& scale = Vec3d::Ones()) {
  ShapeSettings s = shapeOf(ShapeKind::Sphere, scale);
  s.center = c;
  s.radius = r;
  return s;
}

/// A mesh shape naming `mesh` ("builtin:bunny", a path or an upload's name).
inline ShapeSettings meshShape(const std::string& mesh) {
  ShapeSettings s = shapeOf(ShapeKind::Mesh);
  s.mesh = mesh;
  return s;
}

}  // namespace nbflip::testing
