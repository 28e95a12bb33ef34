#pragma once
// Rigid pose over time of a shape: the static transform (rotation + translation; scale lives in
// the Shape) and its optional motion (docs/ARCHITECTURE.md section 3: linear with angular velocity,
// keyframes).
#include "solver/grid/Vec.h"
#include "solver/scene/Scene.h"

namespace nbflip {

struct RigidPose {
  Mat3d rotation = Mat3d::Identity();
  Vec3d translation = Vec3d::Zero();
  Vec3d toBody(const Vec3d& world) const { return rotation.transpose() * (world - translation); }
  Vec3d toWorld(const Vec3d& body) const { return rotation * body + translation; }
};

/// The velocity field of a rigid body at one instant: v(x) = A x + c (A = [w]x for a rotation
/// with angular velocity w). Evaluate it once per time and reuse it for every grid face.
struct RigidVelocity {
  Mat3d A = Mat3d::Zero();
  Vec3d c = Vec3d::Zero();
  Vec3d at(const Vec3d& world) const { return A * world + c; }
};

/// R = Rz Ry Rx from degrees about x, y, z.
Mat3d rotationFromDegrees(const Vec3d& deg);

class RigidMotion {
 public:
  RigidMotion() = default;
  RigidMotion(const TransformSettings& transform, const MotionSettings& motion);

  bool isStatic() const { return motion_.type == MotionSettings::Type::None; }
  RigidPose pose(double t) const;
  /// Velocity (m/s) at time t of the body point that is at `world` then, rotation included.
  Vec3d velocityAt(const Vec3d& world, double t) const { return velocity(t).at(world); }
  /// The whole rigid velocity field at time t. Keyframes: the velocity of the segment holding t
  /// (a key starts the segment after it), zero before the first and from the last key on.
  RigidVelocity velocity(double t) const;

 private:
  TransformSettings transform_;
  MotionSettings motion_;
  /// The static rotation, computed once: shapes ask for their pose at every SDF query.
  Mat3d base_ = Mat3d::Identity();
};

}  // namespace nbflip
