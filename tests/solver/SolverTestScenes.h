#pragma once
// Small scenes for the solver tests, built in code so each test states its physics.
#include <utility>

#include "solver/scene/Scene.h"
#include "tests/support/Shapes.h"

namespace nbflip::testing {

/// An obstacle placed at `at` and moving with constant velocity `velocity`.
inline ObstacleSettings movingObstacle(ShapeSettings shape, const Vec3d& at,
                                       const Vec3d& velocity) {
  ObstacleSettings o;
  o.shape = std::move(shape);
  o.shape.transform.translate = at;
  o.motion.type = MotionSettings::Type::Linear;
  o.motion.velocity = velocity;
  return o;
}

/// A box emitter from t = 0 to 1 s.
inline EmitterSettings boxEmitter(const Vec3d& lo, const Vec3d& hi, const Vec3d& velocity) {
  EmitterSettings e;
  e.shape = box(lo, hi);
  e.velocity = velocity;
  e.start = 0.0;
  e.end = 1.0;
  return e;
}

/// Closed on every side but an open top; no outputs.
inline Scene tank(const Vec3d& size, int resolution, Method method) {
  Scene s;
  s.name = "test";
  s.domain.min = Vec3d::Zero();
  s.domain.max = size;
  s.domain.resolution = resolution;
  s.solver.method = method;
  s.time.fps = 30;
  s.time.duration = 1.0;
  s.output.surfaceVdb = false;
  s.output.surfaceMesh = MeshFormat::None;
  s.output.previewPng = false;
  s.output.checkpointEvery = 0;
  return s;
}

/// The paper's dam break (section 4.1) in a 1 x 1 x 0.25 tank.
inline Scene damBreak(int resolution, Method method) {
  Scene s = tank(Vec3d(1, 1, 0.25), resolution, method);
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(0.25, 0.5, 0.25)), Vec3d::Zero()});
  return s;
}

/// basin_dam.json: a 0.15 m basin and a dam block in a 1 m cube.
inline Scene basinDam(int resolution, Method method) {
  Scene s = tank(Vec3d(1, 1, 1), resolution, method);
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(1, 0.15, 1)), Vec3d::Zero()});
  s.fluids.push_back({box(Vec3d(0, 0.15, 0), Vec3d(0.4, 0.5, 0.8)), Vec3d::Zero()});
  return s;
}

}  // namespace nbflip::testing
