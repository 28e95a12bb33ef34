#pragma once
// A solid or liquid shape as a signed distance function in its body frame (negative inside).
// Scale is baked into the body frame (so distances stay distances); rotation and translation are
// the rigid pose of RigidMotion. Box, sphere and triangle mesh all implement this interface.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "solver/grid/Vec.h"
#include "solver/scene/Scene.h"

namespace nbflip {

struct Aabb {
  Vec3d min = Vec3d::Constant(1e30);
  Vec3d max = Vec3d::Constant(-1e30);
  bool empty() const { return (min.array() > max.array()).any(); }
  void extend(const Vec3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
};

class Shape {
 public:
  virtual ~Shape() = default;
  /// Signed distance in metres at a body-frame point; negative inside.
  virtual double signedDistance(const Vec3d& body) const = 0;
  /// Body-frame bounds of the shape's inside.
  virtual Aabb bounds() const = 0;
};

/// Where mesh files come from, builtin names aside (locateMesh handles those). The CLI resolves
/// paths relative to the scene file; the daemon resolves the names of uploaded parts. It returns
/// the file to read or throws std::runtime_error.
using MeshLocator = std::function<std::filesystem::path(const std::string& name)>;

struct ShapeBuildOptions {
  MeshLocator locator;     ///< required for mesh shapes
  double cellSize = 0.01;  ///< simulation h: mesh SDFs are sampled at this spacing or finer
  double bandWidth = 0.1;  ///< m: the SDF must be accurate within this distance
  std::size_t maxTriangles = 5'000'000;
};

/// Builds the body-frame shape of `s` (scale applied). Throws std::runtime_error whose message
/// names the problem (unreadable mesh, empty, NaN coordinates, too many triangles, ...).
std::shared_ptr<const Shape> makeShape(const ShapeSettings& s, const ShapeBuildOptions& opt);

/// True for "builtin:NAME", the meshes shipped in data/ (whether NAME is known or not).
bool isBuiltinMeshName(std::string_view name);
/// "builtin:bunny" -> the shipped bunny.obj: in NBFLIP_DATA_DIR when set, else in share/nbflip
/// beside the executable's folder (installed: PREFIX/share/nbflip; the build tree mirrors it).
/// Throws std::runtime_error naming the known names for an unknown one.
std::filesystem::path builtinMeshPath(const std::string& name);
/// The file of a mesh name: builtin names first, then `locator` (nullptr: the name is a path).
std::filesystem::path locateMesh(const std::string& name, const MeshLocator& locator);

}  // namespace nbflip
