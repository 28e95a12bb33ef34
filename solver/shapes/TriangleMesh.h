#pragma once
// An indexed triangle mesh as read from OBJ, STL (ascii and binary) or PLY (ascii and binary),
// cleaned for distance computations: coincident vertices welded, degenerate triangles dropped.
#include <array>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <vector>

#include <Eigen/Geometry>  // cross products

#include "solver/shapes/Shape.h"

namespace nbflip {

struct TriangleMesh {
  std::vector<Vec3d> vertices;
  std::vector<std::array<int, 3>> triangles;

  Aabb bounds() const;
  Vec3d corner(std::size_t tri, int v) const { return vertices[triangles[tri][v]]; }
};

/// What cleanMesh changed and found: the facts the SDF builder uses to pick its sign method.
struct MeshReport {
  std::size_t degenerateRemoved = 0;  ///< zero-area or repeated-index triangles dropped
  std::size_t verticesWelded = 0;     ///< vertices merged into an identical position
  /// Every edge is shared by exactly two triangles traversing it in opposite directions, and no
  /// triangle repeats: the surface is closed and consistently oriented.
  bool closedOriented = false;
  bool reoriented = false;  ///< inward-facing (negative volume): every triangle was flipped
  double volume = 0.0;      ///< signed volume after reorienting (meaningful when closed)
};

/// Reads a mesh with assimp, applies nothing but triangulation, then validates it (see
/// cleanMesh). Throws std::runtime_error naming the file and the reason: unreadable, no
/// triangles, non-finite coordinates, only degenerate triangles, more than maxTriangles.
TriangleMesh loadTriangleMesh(const std::filesystem::path& file,
                              std::size_t maxTriangles = std::numeric_limits<std::size_t>::max(),
                              MeshReport* report = nullptr);

/// Welds bit-identical vertices, drops degenerate triangles, checks closedness/orientation and
/// flips an inside-out mesh. `name` goes into the error messages.
MeshReport cleanMesh(TriangleMesh& mesh, const std::string& name);

}  // namespace nbflip
