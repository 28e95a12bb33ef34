#include "solver/shapes/Shape.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "solver/errors/Errors.h"
#include "solver/shapes/BoxShape.h"
#include "solver/shapes/EllipsoidShape.h"
#include "solver/shapes/MeshSdf.h"

namespace nbflip {

namespace {

void requireFinite(const Vec3d& v, const char* what) {
  if (!v.allFinite()) throw BadInput(std::string("shape: ") + what + " is not finite");
}

}  // namespace

std::shared_ptr<const Shape> makeShape(const ShapeSettings& s, const ShapeBuildOptions& opt) {
  const Vec3d& scale = s.transform.scale;
  requireFinite(scale, "transform.scale");
  if ((scale.array().abs() == 0.0).any())
    throw BadInput("shape: transform.scale has a zero component (the shape would be flat)");
  switch (s.kind) {
    case ShapeKind::Box: {
      requireFinite(s.min, "box min");
      requireFinite(s.max, "box max");
      if ((s.min.array() >= s.max.array()).any())
        throw BadInput("box shape: min must be below max on every axis");
      // A negative scale mirrors the box; its body-frame corners are re-sorted.
      const Vec3d a = scale.cwiseProduct(s.min), b = scale.cwiseProduct(s.max);
      return std::make_shared<BoxShape>(a.cwiseMin(b), a.cwiseMax(b));
    }
    case ShapeKind::Sphere: {
      requireFinite(s.center, "sphere center");
      if (!(s.radius > 0.0) || !std::isfinite(s.radius))
        throw BadInput("sphere shape: radius must be a positive number");
      return std::make_shared<EllipsoidShape>(scale.cwiseProduct(s.center),
                                              (scale.array().abs() * s.radius).matrix());
    }
    case ShapeKind::Mesh:
      return makeMeshShape(s, opt);
  }
  throw std::runtime_error("shape: unknown shape kind");
}

namespace {

constexpr std::string_view kBuiltinPrefix = "builtin:";

/// NBFLIP_DATA_DIR when set, else the install layout relative to the running executable
/// (BIN/../share/nbflip; CMakeLists.txt mirrors it in the build tree), so an installed or
/// relocated binary needs no environment.
std::filesystem::path shippedDataDir() {
  if (const char* env = std::getenv("NBFLIP_DATA_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return (exe.parent_path() / NBFLIP_DATA_DIR_FROM_BIN).lexically_normal();
}

}  // namespace

bool isBuiltinMeshName(std::string_view name) {
  return name.starts_with(kBuiltinPrefix);
}

std::filesystem::path locateMesh(const std::string& name, const MeshLocator& locator) {
  if (isBuiltinMeshName(name)) return builtinMeshPath(name);
  return locator ? locator(name) : std::filesystem::path(name);
}

std::filesystem::path builtinMeshPath(const std::string& name) {
  static const char* const kKnown[] = {"bunny"};
  const std::string prefix(kBuiltinPrefix);
  const std::string base = isBuiltinMeshName(name) ? name.substr(prefix.size()) : std::string();
  const bool known = std::find(std::begin(kKnown), std::end(kKnown), base) != std::end(kKnown);
  if (!known) {
    std::string list;
    for (const char* k : kKnown)
      list += (list.empty() ? "" : ", ") + prefix + k;
    throw BadInput("unknown builtin mesh '" + name + "' (known: " + list + ")");
  }
  const std::filesystem::path file = shippedDataDir() / (base + ".obj");
  if (!std::filesystem::is_regular_file(file))
    throw Failure("builtin mesh '" + name + "': data file " + file.string() +
                  " not found (set NBFLIP_DATA_DIR to the folder holding it)");
  return file;
}

}  // namespace nbflip
