#include "solver/shapes/PlacedShape.h"

namespace nbflip {

Aabb PlacedShape::worldBounds(double t) const {
  const Aabb b = shape_->bounds();
  Aabb w;
  if (b.empty()) return w;
  const RigidPose p = motion_.pose(t);
  for (int c = 0; c < 8; ++c)
    w.extend(p.toWorld(Vec3d(c & 1 ? b.max.x() : b.min.x(), c & 2 ? b.max.y() : b.min.y(),
                             c & 4 ? b.max.z() : b.min.z())));
  return w;
}

PlacedShape makePlacedShape(const ShapeSettings& s, const MotionSettings& motion,
                            const ShapeBuildOptions& opt) {
  return PlacedShape(makeShape(s, opt), RigidMotion(s.transform, motion));
}

}  // namespace nbflip
