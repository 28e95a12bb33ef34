#pragma once
// Checks on an uploaded mesh before a job is accepted: its format from the file name and its
// triangle count from the file's own bookkeeping (OBJ face lines, the binary STL count, the PLY
// header), so an oversized mesh is refused with 422 instead of failing minutes later in a worker.
// Not through assimp, the loader the worker uses: assimp 5.2 has no count-only read; its
// Importer::ReadFileFromMemory builds the whole aiScene (every vertex and face) before anything
// can be counted, so a 64 MiB upload would cost a full import per request on an HTTP thread.
// These counts read the bytes once and allocate nothing per face.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace nbflip::server {

struct MeshUploadCheck {
  std::string extension;  ///< "obj", "stl" or "ply"; empty when the format is unknown
  std::optional<std::size_t> triangles;
  std::string error;  ///< why the mesh is unusable; empty when it is fine
};

/// `fileName` is the part's filename (or its name when no filename was sent).
MeshUploadCheck checkMeshUpload(std::string_view fileName, std::string_view content);

}  // namespace nbflip::server
