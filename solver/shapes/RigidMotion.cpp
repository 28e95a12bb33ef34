#include "solver/shapes/RigidMotion.h"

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
    : transform_(transform), motion_(motion), base_(rotationFromDegrees(transform.rotateDeg)) {
  std::sort(motion_.keys.begin(), motion_.keys.end(),
            [](const Keyframe& a, const Keyframe& b) { return a.t < b.t; });
  if (motion_.type == MotionSettings::Type::Keyframes && motion_.keys.empty())
    motion_.type = MotionSettings::Type::None;
}

RigidPose RigidMotion::pose(double t) const {
  RigidPose p;
  const Mat3d& base = base_;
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
      const Mat3d spin =
          angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Mat3d::Identity();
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

RigidVelocity RigidMotion::velocity(double t) const {
  RigidVelocity v;
  switch (motion_.type) {
    case MotionSettings::Type::None:
      break;
    case MotionSettings::Type::Linear: {
      // v(x) = v0 + w x (x - centre(t)): the spin is about the moving translate point.
      const Vec3d w = motion_.angularVelocityDeg * kDegToRad;
      const Vec3d center = transform_.translate + motion_.velocity * t;
      v.A << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
      v.c = motion_.velocity - w.cross(center);
      break;
    }
    case MotionSettings::Type::Keyframes: {
      // Follow the material point through the piecewise-linear pose by a difference that stays
      // inside t's segment, so a key does not average the velocities of the two segments.
      const auto& k = motion_.keys;
      if (t < k.front().t || t >= k.back().t) break;
      const auto hi = std::upper_bound(k.begin(), k.end(), t,
                                       [](double x, const Keyframe& key) { return x < key.t; });
      const auto lo = hi - 1;
      const double eps = 1e-4 * std::max(hi->t - lo->t, 1e-12);
      const double t0 = std::max(t - eps, lo->t), t1 = std::min(t + eps, hi->t);
      const RigidPose now = pose(t), p0 = pose(t0), p1 = pose(t1);
      // x(t') = R(t') R(t)^T (x - T(t)) + T(t'), differentiated in t' and linear in x.
      v.A = (p1.rotation - p0.rotation) * now.rotation.transpose() / (t1 - t0);
      v.c = (p1.translation - p0.translation) / (t1 - t0) - v.A * now.translation;
      break;
    }
  }
  return v;
}

}  // namespace nbflip
