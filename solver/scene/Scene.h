#pragma once
// The scene model: one struct per object of the scene JSON (docs/ARCHITECTURE.md section 3), field
// for field, with the documented defaults. SceneJson.h parses, validates and normalises it.
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "solver/grid/GridGeometry.h"
#include "solver/grid/Vec.h"

namespace nbflip {

enum class Boundary { Wall, Open };
enum class Method { Pic, Flip, Apic, NbFlip };
enum class Preconditioner { Mic0, Multigrid, None };
enum class ShapeKind { Box, Sphere, Mesh };
enum class MeshFormat { None, Obj, Ply };
/// Which world axis the output files call up: the solver is y-up; "z" rotates every output by
/// (x, y, z) -> (x, -z, y), a right-handed turn of +90 degrees about x (Blender's convention).
enum class UpAxis { Y, Z };

/// "domain": the simulated box. resolution = cells along the longest side.
struct DomainSettings {
  Vec3d min = Vec3d::Zero();
  Vec3d max = Vec3d::Ones();
  int resolution = 64;
  /// Faces in order x-, x+, y-, y+, z-, z+. Default: walls everywhere but an open top (y+).
  std::array<Boundary, 6> boundary = {Boundary::Wall, Boundary::Wall, Boundary::Wall,
                                      Boundary::Open, Boundary::Wall, Boundary::Wall};

  double cellSize() const { return (max - min).maxCoeff() / resolution; }
  /// The simulation grid: cells = ceil(extent / h) per axis (at least 1).
  GridGeometry geometry() const;
};

struct TimeSettings {
  double duration = 1.0;  ///< s, required in the JSON
  double fps = 30.0;
  int frameCount() const { return static_cast<int>(std::lround(duration * fps)); }
};

struct PressureSettings {
  double tolerance = 1e-6;  ///< relative residual ||r|| / ||b||
  int maxIterations = 1000;
  Preconditioner preconditioner = Preconditioner::Multigrid;  ///< O(1) iterations, parallel
};

struct NarrowBandSettings {
  double width = 3.0;        ///< R in cells: particles live in -R <= phi <= 0
  double combination = 2.0;  ///< r in cells: faces with phi >= -r take the particle velocity
};

struct SolverSettings {
  Method method = Method::NbFlip;
  double flipRatio = 0.97;   ///< FLIP share of the particle velocity update (1 = pure FLIP)
  int particlesPerCell = 8;  ///< seeding density; NB-FLIP resampling keeps 8..10 per cell
  NarrowBandSettings narrowBand;
  double cfl = 3.0;      ///< max cells a particle may travel per substep
  int maxSubsteps = 16;  ///< per frame; past this the substep exceeds the CFL limit
  PressureSettings pressure;
  double density = 1000.0;  ///< kg/m^3 (water); pressure comes out in Pa
  unsigned seed = 1;        ///< seeds particle jitter; same seed = same run
  /// Hold the liquid volume to initial + emitted - outflow (solver/pressure/VolumeCorrection.h);
  /// false leaves the volume to the level set as it comes.
  bool volumeCorrection = true;
  double volumeCorrectionGain = 10.0;  ///< 1/s: the controller's proportional gain kp
};

/// Pose of a shape: world = translate + R(rotate_deg) * (scale .* local).
/// Rotation: degrees about x, then y, then z (R = Rz Ry Rx).
struct TransformSettings {
  Vec3d translate = Vec3d::Zero();
  Vec3d scale = Vec3d::Ones();
  Vec3d rotateDeg = Vec3d::Zero();
};

struct Keyframe {
  double t = 0.0;
  Vec3d translate = Vec3d::Zero();  ///< defaults to the shape's transform
  Vec3d rotateDeg = Vec3d::Zero();  ///< defaults to the shape's transform
};

/// Rigid motion applied on top of the transform.
struct MotionSettings {
  enum class Type { None, Linear, Keyframes };
  Type type = Type::None;
  Vec3d velocity = Vec3d::Zero();            ///< linear: m/s
  Vec3d angularVelocityDeg = Vec3d::Zero();  ///< linear: deg/s about the shape's translate point
  std::vector<Keyframe> keys;                ///< keyframes: sorted by t, linear interpolation
};

struct ShapeSettings {
  ShapeKind kind = ShapeKind::Box;
  Vec3d min = Vec3d::Zero();     ///< box
  Vec3d max = Vec3d::Ones();     ///< box
  Vec3d center = Vec3d::Zero();  ///< sphere
  double radius = 0.0;           ///< sphere
  std::string mesh;  ///< mesh: "builtin:bunny", a path relative to the scene, or an upload's name
  TransformSettings transform;
};

struct FluidSettings {
  ShapeSettings shape;
  Vec3d velocity = Vec3d::Zero();
};

struct EmitterSettings {
  ShapeSettings shape;
  MotionSettings motion;
  Vec3d velocity = Vec3d::Zero();
  double start = 0.0;  ///< s
  double end = 1e30;   ///< s; normalised to the duration when absent
};

struct ObstacleSettings {
  ShapeSettings shape;
  MotionSettings motion;
};

struct OutputSettings {
  int every = 1;  ///< write frame outputs every N frames
  bool surfaceVdb = true;
  bool velocityVdb = false;
  bool velocityInSurface = false;  ///< grid "velocity" beside "surface" in surface_NNNN.vdb
  MeshFormat surfaceMesh = MeshFormat::Obj;  ///< "obj", "ply" or "none"
  bool fieldsH5 = false;
  bool particlesH5 = false;
  bool previewPng = true;
  int checkpointEvery = 10;  ///< frames between checkpoints; 0 = never
  UpAxis upAxis = UpAxis::Y;
};

struct Scene {
  std::string name = "scene";
  DomainSettings domain;
  Vec3d gravity = Vec3d(0.0, -9.81, 0.0);
  TimeSettings time;
  SolverSettings solver;
  std::vector<FluidSettings> fluids;
  std::vector<EmitterSettings> emitters;
  std::vector<ObstacleSettings> obstacles;
  OutputSettings output;
};

const char* toString(Method m);
const char* toString(Preconditioner p);
const char* toString(Boundary b);
const char* toString(UpAxis a);

/// A mesh a shape of the scene names, with the JSON pointer of its "mesh" key.
struct MeshReference {
  std::string pointer;  ///< "/obstacles/0/mesh"
  std::string name;     ///< as in the scene: "builtin:bunny", a path or an upload's name
};
/// Every mesh the scene's fluids, emitters and obstacles name, in document order.
std::vector<MeshReference> meshReferences(const Scene& scene);

}  // namespace nbflip
