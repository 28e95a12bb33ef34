#include "solver/shapes/TriangleMesh.h"

#include <algorithm>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include <assimp/DefaultIOSystem.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include "solver/errors/Errors.h"
#include "solver/shapes/MeshCounts.h"

namespace nbflip {

namespace {

[[noreturn]] void fail(const std::string& name, const std::string& reason) {
  throw BadInput("mesh " + name + ": " + reason);
}

/// Lets assimp open the one file it was given and nothing else: an OBJ's mtllib line names any
/// path it likes, and /dev/zero would never end nor a FIFO ever answer. A material library is
/// of no use to a distance field; the OBJ reader goes on without it.
class OneFileIoSystem : public Assimp::DefaultIOSystem {
 public:
  explicit OneFileIoSystem(std::string path) : path_(std::move(path)) {}
  bool Exists(const char* file) const override { return path_ == file; }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    return path_ == file ? Assimp::DefaultIOSystem::Open(file, mode) : nullptr;
  }

 private:
  std::string path_;
};

/// Appends the triangles of `node` and its children, with the node transforms applied (OBJ, STL
/// and PLY put everything under an identity root, but a file may still carry a hierarchy).
void collect(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent, TriangleMesh& out,
             std::size_t& faces) {
  const aiMatrix4x4 m = parent * node.mTransformation;
  for (unsigned n = 0; n < node.mNumMeshes; ++n) {
    const aiMesh& mesh = *scene.mMeshes[node.mMeshes[n]];
    const int base = static_cast<int>(out.vertices.size());
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D p = m * mesh.mVertices[v];
      out.vertices.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      ++faces;
      // After aiProcess_Triangulate only points and lines remain non-triangular: not surface.
      if (face.mNumIndices != 3) continue;
      out.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                               base + static_cast<int>(face.mIndices[1]),
                               base + static_cast<int>(face.mIndices[2])});
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c)
    collect(scene, *node.mChildren[c], m, out, faces);
}

/// assimp 5.2's triangulation reads every face's vertices unchecked and aborts the process
/// (ai_assert) when a mesh's primitive-type flags disagree with its faces, as a damaged PLY leaves
/// them (found by fuzz_mesh_reader; tests/regression/mesh_reader/). So: refuse indices past the
/// vertices, and set the flags from the faces themselves, before it runs.
void checkFacesBeforeTriangulating(const aiScene& scene, const std::string& name) {
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    aiMesh& mesh = *scene.mMeshes[m];  // the importer's own scene: fixing flags is allowed
    unsigned types = 0;
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      for (unsigned i = 0; i < face.mNumIndices; ++i)
        if (face.mIndices[i] >= mesh.mNumVertices)
          fail(name, "a face refers to vertex " + std::to_string(face.mIndices[i]) +
                         " which does not exist");
      const unsigned n = face.mNumIndices;
      types |= n == 0   ? 0u
               : n == 1 ? unsigned{aiPrimitiveType_POINT}
               : n == 2 ? unsigned{aiPrimitiveType_LINE}
               : n == 3 ? unsigned{aiPrimitiveType_TRIANGLE}
                        : unsigned{aiPrimitiveType_POLYGON};
    }
    mesh.mPrimitiveTypes = types;
  }
}

bool isDegenerate(const TriangleMesh& mesh, const std::array<int, 3>& t) {
  if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return true;
  const Vec3d& a = mesh.vertices[t[0]];
  const Vec3d e1 = mesh.vertices[t[1]] - a, e2 = mesh.vertices[t[2]] - a;
  const double longest = std::max({e1.squaredNorm(), e2.squaredNorm(), (e2 - e1).squaredNorm()});
  // Relative to the longest edge so the test does not depend on the mesh's units.
  return e1.cross(e2).norm() <= 1e-12 * longest;
}

}  // namespace

Aabb TriangleMesh::bounds() const {
  Aabb b;
  for (const auto& t : triangles)
    for (int v : t)
      b.extend(vertices[v]);
  return b;
}

MeshReport cleanMesh(TriangleMesh& mesh, const std::string& name) {
  MeshReport report;
  if (mesh.triangles.empty()) fail(name, "contains no triangles");
  for (const auto& t : mesh.triangles)
    for (int v : t) {
      if (v < 0 || static_cast<std::size_t>(v) >= mesh.vertices.size())
        fail(name, "a triangle refers to vertex " + std::to_string(v) + " which does not exist");
      if (!mesh.vertices[v].allFinite())
        fail(name, "vertex " + std::to_string(v) + " has a NaN or infinite coordinate");
    }

  // Weld bit-identical positions (STL stores every corner separately; closedness needs shared
  // vertices). Sorting makes the result independent of any hashing order.
  std::vector<int> order(mesh.vertices.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    order[i] = static_cast<int>(i);
  const auto less = [&](int a, int b) {
    const Vec3d &p = mesh.vertices[a], &q = mesh.vertices[b];
    return std::tie(p.x(), p.y(), p.z(), a) < std::tie(q.x(), q.y(), q.z(), b);
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int> remap(mesh.vertices.size());
  std::vector<Vec3d> welded;
  welded.reserve(mesh.vertices.size());
  for (std::size_t r = 0; r < order.size(); ++r) {
    if (r == 0 || mesh.vertices[order[r]] != mesh.vertices[order[r - 1]])
      welded.push_back(mesh.vertices[order[r]]);
    remap[order[r]] = static_cast<int>(welded.size()) - 1;
  }
  report.verticesWelded = mesh.vertices.size() - welded.size();
  mesh.vertices = std::move(welded);
  for (auto& t : mesh.triangles)
    for (int& v : t)
      v = remap[v];

  const std::size_t before = mesh.triangles.size();
  std::erase_if(mesh.triangles, [&](const auto& t) { return isDegenerate(mesh, t); });
  report.degenerateRemoved = before - mesh.triangles.size();
  if (mesh.triangles.empty())
    fail(name, "all " + std::to_string(before) + " triangles are degenerate (zero area)");

  // Closed and consistently oriented: every directed edge appears once and its reverse once.
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e)
      edges.emplace_back(t[e], t[(e + 1) % 3]);
  std::sort(edges.begin(), edges.end());
  bool closed = std::adjacent_find(edges.begin(), edges.end()) == edges.end();
  for (std::size_t e = 0; closed && e < edges.size(); ++e)
    closed = std::binary_search(edges.begin(), edges.end(),
                                std::make_pair(edges[e].second, edges[e].first));
  report.closedOriented = closed;

  // Signed volume by the divergence theorem, about the box centre: exact for a closed surface
  // wherever the origin is; with holes the error is hole area x distance to the origin, so a
  // central origin keeps it small even for meshes modelled far from (0,0,0).
  const Aabb box = mesh.bounds();
  const Vec3d o = 0.5 * (box.min + box.max);
  double volume = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vec3d a = mesh.vertices[t[0]] - o, b = mesh.vertices[t[1]] - o,
                c = mesh.vertices[t[2]] - o;
    volume += a.dot(b.cross(c)) / 6.0;
  }
  // Inside-out (negative volume): flip, so that winding numbers are +1 inside. For a mesh with
  // holes the volume is still that of its nearly closed surface, so the test holds there too.
  if (volume < 0.0) {
    for (auto& t : mesh.triangles)
      std::swap(t[1], t[2]);
    volume = -volume;
    report.reoriented = true;
  }
  report.volume = volume;
  return report;
}

TriangleMesh loadTriangleMesh(const std::filesystem::path& file, std::size_t maxTriangles,
                              MeshReport* report) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) fail(name, "is not a readable file");
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec) fail(name, "is not a readable file");
  if (size == 0) fail(name, "is empty (0 bytes)");
  // The counts a file declares are judged before assimp sizes its arrays by them.
  const std::optional<MeshFileFormat> format = meshFormatOf(file.filename().string());
  if (!format) fail(name, "cannot be read: the file name must end in .obj, .stl or .ply");
  {
    std::ifstream in(file, std::ios::binary);
    if (!in) fail(name, "is not a readable file");
    const MeshCounts counts = countMeshElements(*format, in, size, maxTriangles);
    if (!counts.error.empty()) fail(name, counts.error);
  }
  Assimp::Importer importer;
  importer.SetIOHandler(new OneFileIoSystem(name));  // the importer owns it
  // No post-processing beyond triangulation: welding and degeneracy are ours to judge, and
  // assimp's own cleanup would silently hide the faults we must report.
  const aiScene* scene = importer.ReadFile(file.string(), 0);
  if (scene == nullptr || scene->mRootNode == nullptr)
    fail(name, std::string("cannot be read (") + importer.GetErrorString() + ")");
  checkFacesBeforeTriangulating(*scene, name);
  scene = importer.ApplyPostProcessing(aiProcess_Triangulate);
  if (scene == nullptr || scene->mRootNode == nullptr)
    fail(name, std::string("cannot be triangulated (") + importer.GetErrorString() + ")");
  TriangleMesh mesh;
  std::size_t faces = 0;
  collect(*scene, *scene->mRootNode, aiMatrix4x4(), mesh, faces);
  if (mesh.triangles.size() > maxTriangles)
    fail(name, "has " + std::to_string(mesh.triangles.size()) + " triangles, more than the limit " +
                   std::to_string(maxTriangles));
  const MeshReport r = cleanMesh(mesh, name);
  if (report != nullptr) *report = r;
  return mesh;
}

}  // namespace nbflip
