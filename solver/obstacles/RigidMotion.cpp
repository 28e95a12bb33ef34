#include "solver/obstacles/RigidMotion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

namespace nbflip {

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
}

Mat3d rotationFromDegrees(const Vec3d& deg) {
  const Vec3d r = deg * kDegToRad;
  return (Eigen::AngleAxisd(r.z(), Vec3d::UnitZ()) * Eigen::AngleAxisd(r.y(), Vec3d::UnitY()) *
          Eigen::AngleAxisd(r.x(), Vec3d::UnitX()))
      .toRotationMatrix();
}

RigidMotion::RigidMotion(const TransformSettings& transform, const MotionSettings& motion)
    : transform_(transform), motion_(motion) {
  std::sort(motion_.keys.begin(), motion_.keys.end(),
            [](const Keyframe& a, const Keyframe& b) { return a.t < b.t; });
  if (motion_.type == MotionSettings::Type::Keyframes && motion_.keys.empty())
    motion_.type = MotionSettings::Type::None;
}

RigidPose RigidMotion::pose(double t) const {
  RigidPose p;
  const Mat3d base = rotationFromDegrees(transform_.rotateDeg);
  switch (motion_.type) {
    case MotionSettings::Type::None:
      p.rotation = base;
      p.translation = transform_.translate;
      break;
    case MotionSettings::Type::Linear: {
      // Spin about the moving reference point (the translate), then translate.
      p.translation = transform_.translate + motion_.velocity * t;
      const Vec3d w = motion_.angularVelocityDeg * kDegToRad * t;
      const double angle = w.norm();
      const Mat3d spin = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix()
                                   : Mat3d::Identity();
      p.rotation = spin * base;
      break;
    }
    case MotionSettings::Type::Keyframes: {
      const auto& k = motion_.keys;
      if (t <= k.front().t) {
        p.translation = k.front().translate;
        p.rotation = rotationFromDegrees(k.front().rotateDeg);
      } else if (t >= k.back().t) {
        p.translation = k.back().translate;
        p.rotation = rotationFromDegrees(k.back().rotateDeg);
      } else {
        const auto hi = std::upper_bound(k.begin(), k.end(), t,
                                         [](double x, const Keyframe& key) { return x < key.t; });
        const auto lo = hi - 1;
        const double span = hi->t - lo->t;
        const double f = span > 0 ? (t - lo->t) / span : 1.0;
        p.translation = lo->translate + f * (hi->translate - lo->translate);
        p.rotation = rotationFromDegrees(lo->rotateDeg + f * (hi->rotateDeg - lo->rotateDeg));
      }
      break;
    }
  }
  return p;
}

Vec3d RigidMotion::velocityAt(const Vec3d& world, double t) const {
  switch (motion_.type) {
    case MotionSettings::Type::None:
      return Vec3d::Zero();
    case MotionSettings::Type::Linear: {
      const Vec3d center = transform_.translate + motion_.velocity * t;
      return motion_.velocity + (motion_.angularVelocityDeg * kDegToRad).cross(world - center);
    }
    case MotionSettings::Type::Keyframes: {
      // Follow the material point through the piecewise-linear pose; one-sided at the ends so a
      // key does not average two segments' velocities.
      const double eps = 1e-4;
      const RigidPose now = pose(t);
      const Vec3d body = now.toBody(world);
      const double t0 = std::max(t - eps, motion_.keys.front().t);
      const double t1 = std::min(t + eps, motion_.keys.back().t);
      if (t1 <= t0) return Vec3d::Zero();
      return (pose(t1).toWorld(body) - pose(t0).toWorld(body)) / (t1 - t0);
    }
  }
  return Vec3d::Zero();
}

}  // namespace nbflip
