#pragma once
// A shape placed in the world and moving through time: what the scene's fluids, emitters and
// obstacles all are (a body-frame Shape with its RigidMotion).
#include <memory>

#include "solver/shapes/RigidMotion.h"
#include "solver/shapes/Shape.h"

namespace nbflip {

class PlacedShape {
 public:
  PlacedShape(std::shared_ptr<const Shape> shape, RigidMotion motion)
      : shape_(std::move(shape)), motion_(std::move(motion)) {}
  double signedDistance(const Vec3d& world, double t) const {
    return shape_->signedDistance(motion_.pose(t).toBody(world));
  }
  Vec3d velocityAt(const Vec3d& world, double t) const { return motion_.velocityAt(world, t); }
  bool isStatic() const { return motion_.isStatic(); }
  /// World-space bounds at time t (the rotated body box).
  Aabb worldBounds(double t) const;
  const Shape& shape() const { return *shape_; }
  const RigidMotion& motion() const { return motion_; }

 private:
  std::shared_ptr<const Shape> shape_;
  RigidMotion motion_;
};

PlacedShape makePlacedShape(const ShapeSettings& s, const MotionSettings& motion,
                            const ShapeBuildOptions& opt);

}  // namespace nbflip
