#pragma once
// Triangle mesh of a level set's zero isosurface, with per-vertex normals, and its file formats.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "solver/grid/Field3.h"
#include "solver/scene/Scene.h"

namespace nbflip {

struct SurfaceMesh {
  std::vector<Vec3f> points;   ///< world space, m
  std::vector<Vec3f> normals;  ///< unit, one per point, pointing out of the liquid (grad phi)
  std::vector<std::array<std::uint32_t, 3>> triangles;  ///< counter-clockwise seen from outside
};

/// The zero isosurface of `phi` (OpenVDB volumeToMesh, quads split into triangles) with normals
/// from the phi gradient. bandWidth is the narrow-band half width in metres.
SurfaceMesh extractSurfaceMesh(const CellField& phi, double bandWidth);

/// Wavefront OBJ text: v, vn and f v//vn lines (1-based indices).
std::string encodeObj(const SurfaceMesh& mesh);
/// PLY, binary little endian: vertex x y z nx ny nz (float), face vertex_indices (uchar, int).
std::string encodePly(const SurfaceMesh& mesh);
/// Writes the mesh as OBJ or PLY atomically; returns the file size.
std::uint64_t writeSurfaceMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                               MeshFormat format);

}  // namespace nbflip
