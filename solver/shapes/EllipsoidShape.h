#pragma once
// A sphere in its body frame; with a per-axis scale it becomes an axis-aligned ellipsoid.
#include <algorithm>

#include "solver/shapes/BoxShape.h"

namespace nbflip {

/// Exact for a sphere (equal radii). For an ellipsoid the distance has no closed form, so this
/// returns a conservative value with the exact sign: f = (|(p-c)/a| - 1) * min(a) is 1-Lipschitz
/// (|grad| <= 1) and zero on the surface, hence |f| <= the true distance; outside it is raised to
/// the distance to the bounding box, which is also a lower bound. Conservative means obstacle
/// culling and narrow-band tests never miss the surface, only see it a little closer.
class EllipsoidShape final : public Shape {
 public:
  EllipsoidShape(const Vec3d& center, const Vec3d& radii) : center_(center), radii_(radii) {
    box_.min = center - radii;
    box_.max = center + radii;
  }
  double signedDistance(const Vec3d& body) const override {
    const Vec3d d = body - center_;
    const double rmin = radii_.minCoeff();
    if (radii_.maxCoeff() == rmin) return d.norm() - rmin;
    const double f = (d.cwiseQuotient(radii_).norm() - 1.0) * rmin;
    return f > 0.0 ? std::max(f, boxDistanceLowerBound(body, box_)) : f;
  }
  Aabb bounds() const override { return box_; }
  const Vec3d& center() const { return center_; }
  const Vec3d& radii() const { return radii_; }

 private:
  Vec3d center_;
  Vec3d radii_;
  Aabb box_;
};

}  // namespace nbflip
