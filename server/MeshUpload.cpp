#include "server/MeshUpload.h"

#include "solver/shapes/MeshCounts.h"

namespace nbflip::server {

MeshUploadCheck checkMeshUpload(std::string_view fileName, std::string_view content,
                                std::uint64_t maxTriangles) {
  MeshUploadCheck check;
  const std::optional<MeshFileFormat> format = meshFormatOf(fileName);
  if (!format) {
    check.error = "unknown mesh format: the file name must end in .obj, .stl or .ply";
    return check;
  }
  check.extension = *format == MeshFileFormat::Obj   ? "obj"
                    : *format == MeshFileFormat::Stl ? "stl"
                                                     : "ply";
  if (content.empty()) {
    check.error = "the mesh file is empty";
    return check;
  }
  const MeshCounts counts = countMeshElements(*format, content, maxTriangles);
  if (!counts.error.empty()) {
    check.error = counts.error;
    return check;
  }
  check.triangles = counts.triangles;
  if (counts.triangles == 0) check.error = "the mesh has no triangles";
  return check;
}

}  // namespace nbflip::server
