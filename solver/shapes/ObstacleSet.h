#pragma once
// The union of the solid obstacles as the solver samples it: solid phi on grid nodes, solid
// velocity on faces.
#include <memory>
#include <vector>

#include "solver/grid/MacGrid.h"
#include "solver/shapes/PlacedShape.h"

namespace nbflip {

/// The solid obstacles of a scene (domain walls are not in here: they are grid boundaries).
class ObstacleSet {
 public:
  ObstacleSet() = default;
  explicit ObstacleSet(std::vector<PlacedShape> shapes) : shapes_(std::move(shapes)) {}

  bool empty() const { return shapes_.empty(); }
  bool anyMoving() const;
  const std::vector<PlacedShape>& shapes() const { return shapes_; }

  /// The distance reported where there is no obstacle at all: far beyond any narrow band, and
  /// still exactly representable in the float fields the solver samples into.
  static constexpr double kNoObstacleDistance = 1e6;
  /// Distance (in cells) within which a face takes its nearest obstacle's velocity.
  static constexpr double kVelocityBandCells = 2.0;

  /// Union SDF at a world point: min over the obstacles (kNoObstacleDistance when none).
  double signedDistance(const Vec3d& world, double t) const;
  /// Velocity of the obstacle closest to (or containing) the point.
  Vec3d velocityAt(const Vec3d& world, double t) const;
  /// Gradient of the union SDF by central differences of step eps (m).
  Vec3d gradient(const Vec3d& world, double t, double eps) const;

  /// Samples signedDistance at every node of `phi` (parallel).
  void sampleNodes(NodeField& phi, double t) const;
  /// Samples signedDistance at every cell centre of `phi` (parallel).
  void sampleCells(CellField& phi, double t) const;
  /// Solid velocity at every face centre (parallel): the velocity of the obstacle with the
  /// smallest phi there where that phi < kVelocityBandCells * h, zero elsewhere. nodePhi (as
  /// filled by sampleNodes) lets faces far from every obstacle skip the shape queries.
  void sampleFaceVelocity(MacGrid& vel, const NodeField& nodePhi, double t) const;

 private:
  std::vector<PlacedShape> shapes_;
};

}  // namespace nbflip
