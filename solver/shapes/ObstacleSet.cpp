#include "solver/shapes/ObstacleSet.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "solver/shapes/BoxShape.h"

namespace nbflip {

namespace {

/// One obstacle frozen at the sampling time, so a grid sweep evaluates each pose once.
struct PosedShape {
  const PlacedShape* placed;
  RigidPose pose;
  Aabb body;
};

std::vector<PosedShape> poseAll(const std::vector<PlacedShape>& shapes, double t) {
  std::vector<PosedShape> out;
  out.reserve(shapes.size());
  for (const PlacedShape& s : shapes)
    out.push_back({&s, s.motion().pose(t), s.shape().bounds()});
  return out;
}

struct Nearest {
  double phi = ObstacleSet::kNoObstacleDistance;
  int index = -1;
};

/// Min over the obstacles, posedAt(i) giving obstacle i's PosedShape. An obstacle whose body box
/// is at least as far as the best phi so far is skipped without evaluating its SDF: every Shape's
/// value outside its box is at least the distance to the box (the box bounds the shape), so
/// skipping never changes the minimum.
template <class PosedAt>
Nearest nearestAt(std::size_t count, const PosedAt& posedAt, const Vec3d& world) {
  Nearest n;
  for (std::size_t i = 0; i < count; ++i) {
    const PosedShape posed = posedAt(i);
    const Vec3d body = posed.pose.toBody(world);
    if (boxDistanceLowerBound(body, posed.body) >= n.phi) continue;
    const double d = posed.placed->shape().signedDistance(body);
    if (d < n.phi) n = {d, static_cast<int>(i)};
  }
  return n;
}

/// Grid sweeps pose every obstacle once, up front.
Nearest nearestAt(const std::vector<PosedShape>& posed, const Vec3d& world) {
  return nearestAt(
      posed.size(), [&](std::size_t i) { return posed[i]; }, world);
}

/// Point queries (called per particle from parallel loops) pose each obstacle as they go: a
/// vector of poses per query was thousands of allocations per substep with a moving obstacle.
Nearest nearestAt(const std::vector<PlacedShape>& shapes, double t, const Vec3d& world) {
  return nearestAt(
      shapes.size(),
      [&](std::size_t i) {
        const PlacedShape& s = shapes[i];
        return PosedShape{&s, s.motion().pose(t), s.shape().bounds()};
      },
      world);
}

void sampleField(const std::vector<PlacedShape>& shapes, Field3<float>& phi, double t) {
  const std::vector<PosedShape> posed = poseAll(shapes, t);
  const Vec3i n = phi.dims();
  tbb::parallel_for(
      tbb::blocked_range<int>(0, n.y() * n.z()), [&](const tbb::blocked_range<int>& r) {
        for (int row = r.begin(); row != r.end(); ++row) {
          const int j = row % n.y(), k = row / n.y();
          for (int i = 0; i < n.x(); ++i)
            phi(i, j, k) = static_cast<float>(nearestAt(posed, phi.position(i, j, k)).phi);
        }
      });
}

}  // namespace

bool ObstacleSet::anyMoving() const {
  return std::any_of(shapes_.begin(), shapes_.end(),
                     [](const PlacedShape& s) { return !s.isStatic(); });
}

double ObstacleSet::signedDistance(const Vec3d& world, double t) const {
  return nearestAt(shapes_, t, world).phi;
}

Vec3d ObstacleSet::velocityAt(const Vec3d& world, double t) const {
  const Nearest n = nearestAt(shapes_, t, world);
  return n.index < 0 ? Vec3d::Zero() : shapes_[n.index].velocityAt(world, t);
}

Vec3d ObstacleSet::gradient(const Vec3d& world, double t, double eps) const {
  Vec3d g;
  for (int a = 0; a < 3; ++a) {
    const Vec3d e = Vec3d::Unit(a) * eps;
    g[a] =
        (nearestAt(shapes_, t, world + e).phi - nearestAt(shapes_, t, world - e).phi) / (2.0 * eps);
  }
  return g;
}

void ObstacleSet::sampleNodes(NodeField& phi, double t) const {
  if (phi.location() != Location::Node)
    throw std::invalid_argument("ObstacleSet::sampleNodes: the field does not live on nodes");
  sampleField(shapes_, phi, t);
}

void ObstacleSet::sampleCells(CellField& phi, double t) const {
  if (phi.location() != Location::CellCenter)
    throw std::invalid_argument(
        "ObstacleSet::sampleCells: the field does not live at cell centres");
  sampleField(shapes_, phi, t);
}

void ObstacleSet::sampleFaceVelocity(MacGrid& vel, const NodeField& nodePhi, double t) const {
  vel.fill(0.0f);
  if (!anyMoving()) return;
  const GridGeometry& g = vel.geometry();
  if (nodePhi.location() != Location::Node ||
      nodePhi.dims() != storageDims(Location::Node, g.cells))
    throw std::invalid_argument(
        "ObstacleSet::sampleFaceVelocity: nodePhi is not a node field of the velocity's grid");
  const std::vector<PosedShape> posed = poseAll(shapes_, t);
  std::vector<RigidVelocity> rigid;
  rigid.reserve(shapes_.size());
  for (const PlacedShape& s : shapes_)
    rigid.push_back(s.motion().velocity(t));
  const double band = kVelocityBandCells * g.h;
  // A face centre lies h/sqrt(2) from its four corner nodes and phi is 1-Lipschitz, so when all
  // four exceed band + h the face is certainly outside the band.
  const float skipAbove = static_cast<float>(band + g.h);
  for (int a = 0; a < 3; ++a) {
    Field3<float>& f = vel[a];
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    const Vec3i n = f.dims();
    tbb::parallel_for(tbb::blocked_range<int>(0, n.y() * n.z()),
                      [&](const tbb::blocked_range<int>& r) {
                        for (int row = r.begin(); row != r.end(); ++row) {
                          const int j = row % n.y(), k = row / n.y();
                          for (int i = 0; i < n.x(); ++i) {
                            const Vec3i face(i, j, k);
                            float nodeMin = nodePhi(i, j, k);
                            for (int corner = 1; corner < 4; ++corner) {
                              Vec3i q = face;
                              q[b] += corner & 1;
                              q[c] += corner >> 1;
                              nodeMin = std::min(nodeMin, nodePhi(q.x(), q.y(), q.z()));
                            }
                            if (nodeMin > skipAbove) continue;
                            const Vec3d x = f.position(i, j, k);
                            const Nearest near = nearestAt(posed, x);
                            if (near.index >= 0 && near.phi < band)
                              f(i, j, k) = static_cast<float>(rigid[near.index].at(x)[a]);
                          }
                        }
                      });
  }
}

}  // namespace nbflip
