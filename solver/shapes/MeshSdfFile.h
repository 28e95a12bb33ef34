#pragma once
// `nbflip sdf MESH --cell-size H --out FILE.vdb`: a mesh file to an OpenVDB level set file.
#include <filesystem>

#include "solver/shapes/MeshSdf.h"

namespace nbflip {

/// Reads `mesh` (OBJ, STL or PLY; at most ShapeBuildOptions::maxTriangles triangles), builds its
/// SDF by the OpenVdb method at voxel size cellSize with a narrow band of kSdfFileBandCells
/// cells on each side, and writes a FloatGrid named "sdf" (class level set, linear transform of
/// voxel size cellSize, mesh coordinates = world coordinates) to `outVdb` atomically: a reader
/// never sees a partial file. Throws std::runtime_error naming the file and the reason.
void writeMeshSdfVdb(const std::filesystem::path& mesh, double cellSize,
                     const std::filesystem::path& outVdb);

/// Band half-width of writeMeshSdfVdb's output in cells: OpenVDB's customary level-set width.
inline constexpr double kSdfFileBandCells = 3.0;

}  // namespace nbflip
