// Poses and velocities of the rigid motions: keyframe interpolation, w x r for spin.
#include <gtest/gtest.h>

#include <cmath>

#include "solver/shapes/RigidMotion.h"

namespace nbflip {
namespace {

Keyframe key(double t, const Vec3d& translate, const Vec3d& rotateDeg = Vec3d::Zero()) {
  Keyframe k;
  k.t = t;
  k.translate = translate;
  k.rotateDeg = rotateDeg;
  return k;
}

TEST(RigidMotion, StaticTransformRotatesThenTranslates) {
  TransformSettings tr;
  tr.translate = Vec3d(1, 2, 3);
  tr.rotateDeg = Vec3d(0, 0, 90);
  const RigidMotion m(tr, MotionSettings{});
  EXPECT_TRUE(m.isStatic());
  const RigidPose p = m.pose(5.0);
  // 90 deg about z takes x to y.
  EXPECT_TRUE(p.toWorld(Vec3d(1, 0, 0)).isApprox(Vec3d(1, 3, 3), 1e-12));
  EXPECT_TRUE(p.toBody(Vec3d(1, 3, 3)).isApprox(Vec3d(1, 0, 0), 1e-12));
  EXPECT_EQ(m.velocityAt(Vec3d(4, 4, 4), 1.0), Vec3d::Zero());
}

TEST(RigidMotion, RotationOrderIsZYX) {
  // R = Rz Ry Rx: x then y then z. Rx(90) takes y to z, then Rz(90) takes z to z.
  const Mat3d r = rotationFromDegrees(Vec3d(90, 0, 90));
  EXPECT_TRUE((r * Vec3d::UnitY()).isApprox(Vec3d::UnitZ(), 1e-12));
  // x: Rx leaves it, Rz(90) takes it to y.
  EXPECT_TRUE((r * Vec3d::UnitX()).isApprox(Vec3d::UnitY(), 1e-12));
}

TEST(RigidMotion, KeyframesInterpolateLinearly) {
  MotionSettings mo;
  mo.type = MotionSettings::Type::Keyframes;
  // Given out of order: the motion sorts them.
  mo.keys = {key(2, Vec3d(1, 2, 0), Vec3d(0, 90, 0)), key(0, Vec3d(0, 0, 0)),
             key(1, Vec3d(1, 0, 0))};
  const RigidMotion m(TransformSettings{}, mo);
  EXPECT_FALSE(m.isStatic());
  EXPECT_TRUE(m.pose(-1).translation.isApprox(Vec3d(0, 0, 0)));
  EXPECT_TRUE(m.pose(0.25).translation.isApprox(Vec3d(0.25, 0, 0)));
  EXPECT_TRUE(m.pose(1.5).translation.isApprox(Vec3d(1, 1, 0)));
  EXPECT_TRUE(m.pose(3).translation.isApprox(Vec3d(1, 2, 0)));
  // Half-way through the second segment the rotation is 45 deg about y.
  EXPECT_TRUE(m.pose(1.5).rotation.isApprox(rotationFromDegrees(Vec3d(0, 45, 0)), 1e-12));
  // Velocity of segment 1 (1 m/s along x), segment 2 (2 m/s along y plus the spin); a key
  // belongs to the segment it starts; outside the keys the body is at rest.
  EXPECT_TRUE(m.velocityAt(Vec3d(0.5, 0, 0), 0.5).isApprox(Vec3d(1, 0, 0), 1e-9));
  EXPECT_TRUE(m.velocityAt(Vec3d(0, 0, 0), 0.0).isApprox(Vec3d(1, 0, 0), 1e-9));
  EXPECT_TRUE(m.velocityAt(Vec3d(1, 0, 0), 1.0).isApprox(Vec3d(0, 2, 0), 1e-9));
  EXPECT_EQ(m.velocityAt(Vec3d(1, 2, 0), 2.0), Vec3d::Zero());
  EXPECT_EQ(m.velocityAt(Vec3d(0, 0, 0), -0.5), Vec3d::Zero());
  // In segment 2 the body spins about y at 90 deg/s about its translate point: a point 1 m along
  // +z from it moves with w x r = (0, pi/2, 0) x (0, 0, 1) = (pi/2, 0, 0) on top of (0, 2, 0).
  const RigidPose p = m.pose(1.5);
  const Vec3d x = p.translation + Vec3d(0, 0, 1);
  EXPECT_TRUE(m.velocityAt(x, 1.5).isApprox(Vec3d(M_PI / 2, 2, 0), 1e-6)) << m.velocityAt(x, 1.5);
}

TEST(RigidMotion, LinearSpinGivesOmegaCrossR) {
  TransformSettings tr;
  tr.translate = Vec3d(1, 0, 0);
  MotionSettings mo;
  mo.type = MotionSettings::Type::Linear;
  mo.velocity = Vec3d(0, 1, 0);
  mo.angularVelocityDeg = Vec3d(0, 0, 180);  // pi rad/s about z
  const RigidMotion m(tr, mo);
  // At t = 0.5 the centre is at (1, 0.5, 0) and the body has turned 90 deg about z.
  const RigidPose p = m.pose(0.5);
  EXPECT_TRUE(p.translation.isApprox(Vec3d(1, 0.5, 0)));
  EXPECT_TRUE(p.toWorld(Vec3d(1, 0, 0)).isApprox(Vec3d(1, 1.5, 0), 1e-12));
  // v = v0 + w x (x - c): r = (0, 1, 0) -> w x r = (-pi, 0, 0).
  EXPECT_TRUE(m.velocityAt(Vec3d(1, 1.5, 0), 0.5).isApprox(Vec3d(-M_PI, 1, 0), 1e-12));
  // The field agrees with differentiating the pose of a material point.
  const Vec3d body(0.3, -0.2, 0.7);
  const double dt = 1e-6;
  const Vec3d fd = (m.pose(0.5 + dt).toWorld(body) - m.pose(0.5 - dt).toWorld(body)) / (2 * dt);
  EXPECT_TRUE(m.velocityAt(p.toWorld(body), 0.5).isApprox(fd, 1e-6));
}

}  // namespace
}  // namespace nbflip
