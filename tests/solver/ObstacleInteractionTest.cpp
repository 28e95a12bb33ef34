// Liquid against obstacles: thin solids hold liquid, moving solids drag it, nothing ends inside.
#include <gtest/gtest.h>

#include "solver/LiquidSolver.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip {
namespace {

using testing::box;
using testing::sphere;

TEST(ObstacleInteraction, APlateThinnerThanACellHoldsAPool) {
  // A plate 0.3 cells thick across the whole tank at y = 0.3 m, 0.2 m of liquid resting on it.
  // The grid cannot resolve it; it must still hold every particle above it for 0.5 s.
  for (Method m : {Method::NbFlip, Method::Flip}) {
    Scene s = testing::tank(Vec3d(0.5, 0.6, 0.25), 20, m);  // h = 0.03
    const double h = 0.6 / 20, plateTop = 0.31, plateBottom = plateTop - 0.3 * h;
    ObstacleSettings plate;
    plate.shape = box(Vec3d(-0.1, plateBottom, -0.1), Vec3d(0.6, plateTop, 0.35));
    s.obstacles.push_back(plate);
    s.fluids.push_back(
        {box(Vec3d(0, plateTop, 0), Vec3d(0.5, plateTop + 0.2, 0.25)), Vec3d::Zero()});
    LiquidSolver solver(s, {});
    solver.initialize();
    const std::size_t n0 = solver.particles().size();
    ASSERT_GT(n0, 0u);
    for (int frame = 1; frame <= 15; ++frame) {
      solver.advanceTo(frame / 30.0);
      std::size_t below = 0;
      for (const auto& x : solver.particles().position)
        below += x.y() < plateBottom;
      ASSERT_EQ(below, 0u) << toString(m) << " frame " << frame;
      ASSERT_EQ(solver.particlesInsideSolids(), 0u) << toString(m) << " frame " << frame;
    }
    // The pool stays a pool: its level set keeps its volume above the plate.
    EXPECT_NEAR(solver.liquidVolume(), 0.5 * 0.2 * 0.25, 0.1 * 0.5 * 0.2 * 0.25) << toString(m);
  }
}

TEST(ObstacleInteraction, ASphereMovingThroughStillLiquidDragsIt) {
  // A sphere of radius 0.08 m crosses a pool at 0.5 m/s (no gravity: only the sphere drives the
  // flow). Liquid just ahead of it moves with it; none ends a step inside it.
  Scene s = testing::tank(Vec3d(1, 0.5, 0.5), 24, Method::NbFlip);
  s.gravity = Vec3d::Zero();
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(1, 0.4, 0.5)), Vec3d::Zero()});
  s.obstacles.push_back(testing::movingObstacle(sphere(Vec3d::Zero(), 0.08), Vec3d(0.25, 0.2, 0.25),
                                                Vec3d(0.5, 0, 0)));
  LiquidSolver solver(s, {});
  solver.initialize();
  for (int step = 1; step <= 12; ++step) {
    solver.advanceTo(step / 60.0);
    ASSERT_EQ(solver.particlesInsideSolids(), 0u) << "step " << step;
  }
  // At t = 0.2 s the sphere's front is at x = 0.25 + 0.1 + 0.08 = 0.43; the liquid half a cell
  // ahead on its axis moves forward (potential flow: U (R/r)^3 = 0.35 m/s there; the trilinear
  // sample spans half a cell into the sphere), and liquid far away is nearly still.
  const double h = solver.geometry().h;
  const Vec3d ahead(0.43 + 0.5 * h, 0.2, 0.25);
  EXPECT_GT(solver.velocity().velocity(ahead).x(), 0.15);
  EXPECT_LT(solver.velocity().velocity(Vec3d(0.9, 0.2, 0.25)).norm(), 0.05);
}

}  // namespace
}  // namespace nbflip
