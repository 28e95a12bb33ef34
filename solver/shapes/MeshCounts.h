#pragma once
// The element counts of a mesh file (OBJ, STL ascii and binary, PLY ascii and binary), checked
// against the bytes the file has and the triangle limit before any reader allocates for them.
// A reader sizes its arrays from these counts (assimp's PLY reader reserves what the header
// declares: a 226-byte file claiming 300 million vertices cost 3.5 GB), so they are judged
// here first: a PLY header's counts against the bytes its elements need at the least, a binary
// STL's count against the file size, and OBJ and ASCII STL lines counted in one bounded pass.
// Used by loadTriangleMesh (run, validate, the workers) and by nbflipd's upload check.
#include <cstdint>
#include <istream>
#include <optional>
#include <string>
#include <string_view>

namespace nbflip {

enum class MeshFileFormat { Obj, Stl, Ply };

/// The format a file name says (".obj", ".stl", ".ply", any case); nothing for any other.
std::optional<MeshFileFormat> meshFormatOf(std::string_view fileName);

struct MeshCounts {
  std::uint64_t vertices = 0;
  /// Triangles the faces make (an OBJ polygon of n corners fans into n - 2); a PLY face counts
  /// as one, the least it can make.
  std::uint64_t triangles = 0;
  std::string error;  ///< why the file cannot be read within the limits; empty when it can
};

/// Counts the elements of `in`, which holds `size` bytes of `format`. maxTriangles bounds the
/// triangles, and 3 * maxTriangles the vertices (more cannot all be corners). Reads the PLY header
/// and the binary STL count without the rest; OBJ and ASCII STL in 64 KiB blocks, keeping
/// nothing per line.
MeshCounts countMeshElements(MeshFileFormat format, std::istream& in, std::uint64_t size,
                             std::uint64_t maxTriangles);
/// The same for bytes in memory (an upload).
MeshCounts countMeshElements(MeshFileFormat format, std::string_view bytes,
                             std::uint64_t maxTriangles);

}  // namespace nbflip
