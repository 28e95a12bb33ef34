#pragma once
// An axis-aligned box in its body frame, with the exact signed distance inside and outside.
#include <algorithm>

#include "solver/shapes/Shape.h"

namespace nbflip {

/// Exact signed distance to the box [lo, hi]: Euclidean outside, minus the distance to the
/// nearest face inside.
inline double boxSignedDistance(const Vec3d& p, const Vec3d& lo, const Vec3d& hi) {
  const Vec3d center = 0.5 * (lo + hi);
  const Vec3d q = (p - center).cwiseAbs() - 0.5 * (hi - lo);
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

/// Distance from p to the box, 0 inside: a lower bound of the distance to anything in the box.
inline double boxDistanceLowerBound(const Vec3d& p, const Aabb& box) {
  return (box.min - p).cwiseMax(p - box.max).cwiseMax(0.0).norm();
}

class BoxShape final : public Shape {
 public:
  BoxShape(const Vec3d& lo, const Vec3d& hi) { box_.min = lo, box_.max = hi; }
  double signedDistance(const Vec3d& body) const override {
    return boxSignedDistance(body, box_.min, box_.max);
  }
  Aabb bounds() const override { return box_; }

 private:
  Aabb box_;
};

}  // namespace nbflip
