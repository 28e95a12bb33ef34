#include <bit>
#include <cstring>
#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/OutputFrame.h"
#include "solver/io/SurfaceMesh.h"

namespace nbflip {
namespace {

/// Appends the little-endian bytes of a 4-byte value (PLY binary_little_endian).
template <class T>
void appendLittleEndian(std::string& out, T value) {
  static_assert(sizeof(T) == 4);
  char bytes[4];
  std::memcpy(bytes, &value, 4);
  if constexpr (std::endian::native == std::endian::big) {
    std::swap(bytes[0], bytes[3]);
    std::swap(bytes[1], bytes[2]);
  }
  out.append(bytes, 4);
}

}  // namespace

void sampleVertexVelocities(SurfaceMesh& mesh, const MacGrid& velocity) {
  if (mesh.upAxis != UpAxis::Y) {
    throw std::runtime_error("surface mesh: velocities are sampled in the solver's (y-up) frame");
  }
  mesh.velocities.resize(mesh.points.size());
  for (std::size_t n = 0; n < mesh.points.size(); ++n)
    mesh.velocities[n] = velocity.velocity(mesh.points[n].cast<double>()).cast<float>();
}

void toOutputFrame(SurfaceMesh& mesh, UpAxis up) {
  if (mesh.upAxis == up) return;
  if (mesh.upAxis != UpAxis::Y) throw std::runtime_error("surface mesh: already turned");
  for (auto* list : {&mesh.points, &mesh.normals, &mesh.velocities})
    for (Vec3f& v : *list)
      v = toOutputFrame(v, up);
  mesh.upAxis = up;  // a rotation keeps the triangles' winding
}

std::string encodeObj(const SurfaceMesh& mesh) {
  std::string out;
  out.reserve(mesh.points.size() * 64 + mesh.triangles.size() * 32);
  out += "# nbflip liquid surface (zero level set), units m\n# up_axis ";
  out += toString(mesh.upAxis);
  out += "\n";
  char line[128];
  for (const Vec3f& p : mesh.points) {
    out.append(line, std::snprintf(line, sizeof line, "v %.7g %.7g %.7g\n", p.x(), p.y(), p.z()));
  }
  for (const Vec3f& n : mesh.normals) {
    out.append(line, std::snprintf(line, sizeof line, "vn %.5g %.5g %.5g\n", n.x(), n.y(), n.z()));
  }
  for (const auto& t : mesh.triangles) {
    const unsigned a = t[0] + 1, b = t[1] + 1, c = t[2] + 1;
    out.append(line,
               std::snprintf(line, sizeof line, "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c));
  }
  return out;
}

std::string encodePly(const SurfaceMesh& mesh) {
  const bool withVelocity = !mesh.velocities.empty();
  if (withVelocity && mesh.velocities.size() != mesh.points.size()) {
    throw std::runtime_error("surface mesh: " + std::to_string(mesh.points.size()) +
                             " points but " + std::to_string(mesh.velocities.size()) +
                             " velocities");
  }
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment nbflip liquid surface, units m";
  out += withVelocity ? ", velocity m/s\n" : "\n";
  out += std::string("comment up_axis ") + toString(mesh.upAxis) + "\n";
  out += "element vertex " + std::to_string(mesh.points.size()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (withVelocity) out += "property float vx\nproperty float vy\nproperty float vz\n";
  out += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + mesh.points.size() * (withVelocity ? 36 : 24) +
              mesh.triangles.size() * 13);
  for (std::size_t n = 0; n < mesh.points.size(); ++n) {
    for (int a = 0; a < 3; ++a)
      appendLittleEndian(out, mesh.points[n][a]);
    for (int a = 0; a < 3; ++a)
      appendLittleEndian(out, mesh.normals[n][a]);
    if (!withVelocity) continue;
    for (int a = 0; a < 3; ++a)
      appendLittleEndian(out, mesh.velocities[n][a]);
  }
  for (const auto& t : mesh.triangles) {
    out.push_back(static_cast<char>(3));
    for (std::uint32_t v : t)
      appendLittleEndian(out, static_cast<std::int32_t>(v));
  }
  return out;
}

std::uint64_t writeSurfaceMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                               MeshFormat format) {
  switch (format) {
    case MeshFormat::Obj:
      return writeFileAtomically(path, encodeObj(mesh));
    case MeshFormat::Ply:
      return writeFileAtomically(path, encodePly(mesh));
    case MeshFormat::None:
      break;
  }
  throw std::runtime_error("surface mesh '" + path.string() + "': no mesh format chosen");
}

}  // namespace nbflip
