// The union of obstacles as the solver samples it: nodes, cells and face velocities.
#include <gtest/gtest.h>

#include <cmath>

#include "solver/shapes/ObstacleSet.h"
#include "tests/support/Grids.h"
#include "tests/support/Shapes.h"

namespace nbflip {
namespace {

PlacedShape sphereAt(const Vec3d& c, double r, const MotionSettings& mo = {}) {
  ShapeSettings s = testing::sphere(Vec3d::Zero(), r);
  s.transform.translate = c;
  return makePlacedShape(s, mo, {});
}

PlacedShape boxAt(const Vec3d& lo, const Vec3d& hi, const MotionSettings& mo = {}) {
  return makePlacedShape(testing::box(lo, hi), mo, {});
}

TEST(ObstacleSet, EmptySetIsFarAndStill) {
  const ObstacleSet set;
  EXPECT_TRUE(set.empty());
  EXPECT_FALSE(set.anyMoving());
  EXPECT_EQ(set.signedDistance(Vec3d(0.5, 0.5, 0.5), 0.0), ObstacleSet::kNoObstacleDistance);
  NodeField phi = makeNodeField(testing::unitCube(4));
  set.sampleNodes(phi, 0.0);
  for (std::size_t n = 0; n < phi.size(); ++n)
    EXPECT_EQ(phi[n], 1e6f);
  MacGrid vel(testing::unitCube(4), 7.0f);
  set.sampleFaceVelocity(vel, phi, 0.0);
  EXPECT_EQ(vel.maxAbsComponent(), 0.0);
}

TEST(ObstacleSet, UnionIsTheMinimum) {
  const ObstacleSet set(
      {sphereAt(Vec3d(0.25, 0.5, 0.5), 0.1), boxAt(Vec3d(0.6, 0, 0), Vec3d(1, 1, 1))});
  // Between the two: sphere at 0.4 - 0.35 - ... distances 0.15 - 0.1 = 0.05 and 0.6 - 0.4 = 0.2.
  EXPECT_NEAR(set.signedDistance(Vec3d(0.4, 0.5, 0.5), 0), 0.05, 1e-15);
  EXPECT_NEAR(set.signedDistance(Vec3d(0.55, 0.5, 0.5), 0), 0.05, 1e-15);
  EXPECT_NEAR(set.signedDistance(Vec3d(0.8, 0.5, 0.5), 0), -0.2, 1e-15);
  const Vec3d g = set.gradient(Vec3d(0.25, 0.5, 0.3), 0, 1e-4);
  EXPECT_TRUE(g.isApprox(Vec3d(0, 0, -1), 1e-6)) << g.transpose();

  const GridGeometry geo = testing::unitCube(8);
  NodeField nodes = makeNodeField(geo);
  CellField cells = makeCellField(geo);
  set.sampleNodes(nodes, 0);
  set.sampleCells(cells, 0);
  // Node (2,4,4) sits at (0.25,0.5,0.5): the sphere's centre.
  EXPECT_NEAR(nodes(2, 4, 4), -0.1, 1e-7);
  // Cell (7,0,0) centre (15/16, 1/16, 1/16) is 1/16 inside the box's x+, y- and z- faces.
  EXPECT_NEAR(cells(7, 0, 0), -1.0 / 16, 1e-7);
  for (int k = 0; k <= 8; ++k)
    for (int j = 0; j <= 8; ++j)
      for (int i = 0; i <= 8; ++i)
        ASSERT_EQ(nodes(i, j, k), static_cast<float>(set.signedDistance(geo.node(i, j, k), 0)));
}

TEST(ObstacleSet, CullingKeepsTheExactUnionWithManyObstacles) {
  // A row of small spheres: the union sampled with box culling equals a brute-force minimum.
  std::vector<PlacedShape> shapes;
  for (int s = 0; s < 10; ++s)
    shapes.push_back(sphereAt(Vec3d(0.05 + 0.1 * s, 0.3, 0.6), 0.03));
  const ObstacleSet set(shapes);
  const GridGeometry geo = testing::unitCube(12);
  NodeField nodes = makeNodeField(geo);
  set.sampleNodes(nodes, 0);
  for (int k = 0; k <= 12; ++k)
    for (int j = 0; j <= 12; ++j)
      for (int i = 0; i <= 12; ++i) {
        double brute = 1e30;
        for (const auto& s : shapes)
          brute = std::min(brute, s.signedDistance(geo.node(i, j, k), 0));
        ASSERT_EQ(nodes(i, j, k), static_cast<float>(brute));
      }
}

TEST(ObstacleSet, FaceVelocityFollowsTheNearestMovingObstacle) {
  MotionSettings moving;
  moving.type = MotionSettings::Type::Linear;
  moving.velocity = Vec3d(1, -2, 0.5);
  // A moving box on the left half, a static box on the right half, a gap of 0.25 between.
  const ObstacleSet set(
      {boxAt(Vec3d(0, 0, 0), Vec3d(0.25, 1, 1), moving), boxAt(Vec3d(0.75, 0, 0), Vec3d(1, 1, 1))});
  EXPECT_TRUE(set.anyMoving());
  const GridGeometry geo = testing::unitCube(16);  // h = 1/16, band = 2h = 0.125
  NodeField nodes = makeNodeField(geo);
  set.sampleNodes(nodes, 0);
  MacGrid vel(geo);
  set.sampleFaceVelocity(vel, nodes, 0);
  for (int a = 0; a < 3; ++a) {
    const auto& f = vel[a];
    for (int k = 0; k < f.dims().z(); ++k)
      for (int j = 0; j < f.dims().y(); ++j)
        for (int i = 0; i < f.dims().x(); ++i) {
          const double x = f.position(i, j, k).x();
          // Inside or within 2h of the moving box (x < 0.375): its velocity; elsewhere zero.
          const double expect = x < 0.25 + 0.125 - 1e-9 ? moving.velocity[a] : 0.0;
          ASSERT_FLOAT_EQ(f(i, j, k), static_cast<float>(expect))
              << a << " " << i << " " << j << " " << k;
        }
  }
  EXPECT_TRUE(set.velocityAt(Vec3d(0.3, 0.5, 0.5), 0).isApprox(moving.velocity));
  EXPECT_EQ(set.velocityAt(Vec3d(0.7, 0.5, 0.5), 0), Vec3d::Zero());
}

TEST(ObstacleSet, SpinningObstacleGivesRigidFaceVelocity) {
  MotionSettings spin;
  spin.type = MotionSettings::Type::Linear;
  spin.angularVelocityDeg = Vec3d(0, 0, 90);
  const ObstacleSet set({sphereAt(Vec3d(0.5, 0.5, 0.5), 0.25, spin)});
  const GridGeometry geo = testing::unitCube(8);
  NodeField nodes = makeNodeField(geo);
  set.sampleNodes(nodes, 0);
  MacGrid vel(geo);
  set.sampleFaceVelocity(vel, nodes, 0);
  // u at x-face (i, j+1/2, k+1/2) = -w (y - 1/2); w = pi/2 rad/s. Face (4,5,4) at y = 11/16.
  const double w = M_PI / 2;
  EXPECT_NEAR(vel.u()(4, 5, 4), -w * (11.0 / 16 - 0.5), 1e-6);
  EXPECT_NEAR(vel.v()(5, 4, 4), w * (11.0 / 16 - 0.5), 1e-6);
  EXPECT_EQ(vel.w()(4, 4, 4), 0.0f);
  // Far corner face: more than 2h from the sphere.
  EXPECT_EQ(vel.u()(0, 0, 0), 0.0f);
  const NodeField wrong = makeNodeField(testing::unitCube(4));
  EXPECT_THROW(set.sampleFaceVelocity(vel, wrong, 0), std::invalid_argument);
}

TEST(PlacedShape, WorldBoundsOfARotatedBox) {
  ShapeSettings s;
  s.kind = ShapeKind::Box;
  s.min = Vec3d(-1, -0.5, -0.5);
  s.max = Vec3d(1, 0.5, 0.5);
  s.transform.translate = Vec3d(2, 0, 0);
  s.transform.rotateDeg = Vec3d(0, 0, 90);
  const PlacedShape p = makePlacedShape(s, {}, {});
  const Aabb b = p.worldBounds(0);
  EXPECT_TRUE(b.min.isApprox(Vec3d(1.5, -1, -0.5), 1e-12)) << b.min.transpose();
  EXPECT_TRUE(b.max.isApprox(Vec3d(2.5, 1, 0.5), 1e-12)) << b.max.transpose();
  // A point 0.5 above the rotated box's long axis end.
  EXPECT_NEAR(p.signedDistance(Vec3d(2, 1.5, 0), 0), 0.5, 1e-12);
}

}  // namespace
}  // namespace nbflip
