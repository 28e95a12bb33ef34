#pragma once
// Triangle mesh of a level set's zero isosurface, with per-vertex normals, and its file formats.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "solver/grid/Field3.h"
#include "solver/grid/MacGrid.h"
#include "solver/scene/Scene.h"

namespace nbflip {

struct SurfaceMesh {
  std::vector<Vec3f> points;      ///< world space, m
  std::vector<Vec3f> normals;     ///< unit, one per point, pointing out of the liquid (grad phi)
  std::vector<Vec3f> velocities;  ///< m/s, one per point, or empty (not sampled)
  std::vector<std::array<std::uint32_t, 3>> triangles;  ///< counter-clockwise seen from outside
  UpAxis upAxis = UpAxis::Y;  ///< the frame the coordinates are in (the solver's is y-up)
};

/// The zero isosurface of `phi` closed at the grid box (the level set of writeLevelSetVdb;
/// OpenVDB volumeToMesh, quads split into triangles) with normals from its gradient, in the
/// solver's frame. bandWidth is the narrow-band half width in metres.
SurfaceMesh extractSurfaceMesh(const CellField& phi, double bandWidth);
/// Fills mesh.velocities from the grid velocity at each vertex (trilinear on the MAC faces, the
/// values the particles are advected with); the mesh must still be in the solver's frame.
void sampleVertexVelocities(SurfaceMesh& mesh, const MacGrid& velocity);
/// Turns points, normals and velocities into the `up` frame (OutputFrame.h).
void toOutputFrame(SurfaceMesh& mesh, UpAxis up);

/// Wavefront OBJ text: v, vn and f v//vn lines (1-based indices), a comment "up_axis y|z".
std::string encodeObj(const SurfaceMesh& mesh);
/// PLY, binary little endian: vertex x y z nx ny nz [vx vy vz] (float), face vertex_indices
/// (uchar, int), a comment "up_axis y|z".
std::string encodePly(const SurfaceMesh& mesh);
/// Writes the mesh as OBJ or PLY atomically; returns the file size.
std::uint64_t writeSurfaceMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                               MeshFormat format);

}  // namespace nbflip
