#pragma once
// Checks on an uploaded mesh before a job is accepted: its format from the file name and its
// element counts from the file's own bookkeeping (solver/shapes/MeshCounts.h: OBJ lines, the
// binary STL count, the PLY header against the bytes it needs), so an oversized or lying mesh is
// refused with 422 at once instead of costing a worker gigabytes minutes later. Not through
// assimp, the loader the worker uses: assimp 5.2 has no count-only read, and its PLY reader
// reserves whatever the header declares. The counts read the bytes once and allocate nothing
// per element.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace nbflip::server {

struct MeshUploadCheck {
  std::string extension;  ///< "obj", "stl" or "ply"; empty when the format is unknown
  std::optional<std::size_t> triangles;
  std::string error;  ///< why the mesh is unusable; empty when it is fine
};

/// `fileName` is the part's filename (or its name when no filename was sent); `maxTriangles`
/// the server's limit.
MeshUploadCheck checkMeshUpload(std::string_view fileName, std::string_view content,
                                std::uint64_t maxTriangles);

}  // namespace nbflip::server
