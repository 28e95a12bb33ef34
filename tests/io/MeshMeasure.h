#pragma once
// What the surface tests measure on a triangle mesh: open edges and the enclosed volume.
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <utility>

#include "solver/io/SurfaceMesh.h"

namespace nbflip::testing {

/// Edges not matched by an opposite half-edge of another triangle: 0 on a closed, consistently
/// oriented mesh (an edge used twice in one direction counts as open too).
inline std::size_t boundaryEdges(const SurfaceMesh& mesh) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e)
      ++directed[{t[e], t[(e + 1) % 3]}];
  std::size_t open = 0;
  for (const auto& [edge, count] : directed) {
    const auto back = directed.find({edge.second, edge.first});
    if (count != 1 || back == directed.end() || back->second != 1) ++open;
  }
  return open;
}

/// Volume enclosed by a closed counter-clockwise mesh (divergence theorem: sum of the signed
/// tetrahedra from the origin), m^3.
inline double enclosedVolume(const SurfaceMesh& mesh) {
  double six = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vec3d a = mesh.points[t[0]].cast<double>(), b = mesh.points[t[1]].cast<double>(),
                c = mesh.points[t[2]].cast<double>();
    six += a.dot(b.cross(c));
  }
  return six / 6.0;
}

}  // namespace nbflip::testing
