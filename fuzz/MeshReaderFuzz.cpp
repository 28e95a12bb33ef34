// Fuzz target: the mesh readers (solver/shapes/TriangleMesh: OBJ, STL and PLY through assimp,
// then cleanMesh), as a worker loads an uploaded or referenced mesh. Properties: a bad file is
// BadInput (nbflip exits 2, nbflipd fails the job with the reason), never another exception or a
// crash; a loaded mesh has triangles, every index in range and every coordinate finite.
#include <cstdint>
#include <string>

#include "fuzz/FuzzSupport.h"
#include "solver/errors/Errors.h"
#include "solver/shapes/TriangleMesh.h"

using namespace nbflip;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static fuzz::ScratchFile scratch("nbflip-fuzz-mesh");
  const std::string_view content = fuzz::bytes(data, size);
  const auto& path = scratch.write(content, fuzz::meshExtensionFor(content));
  TriangleMesh mesh;
  try {
    // The daemon's default triangle limit (DaemonConfig::maxMeshTriangles) is of this order.
    mesh = loadTriangleMesh(path, 2'000'000);
  } catch (const BadInput&) {
    return 0;
  }
  fuzz::check(!mesh.triangles.empty(), "a loaded mesh has triangles");
  for (const auto& t : mesh.triangles)
    for (int v : t)
      fuzz::check(v >= 0 && static_cast<std::size_t>(v) < mesh.vertices.size(),
                  "triangle index " + std::to_string(v) + " out of range");
  for (const Vec3d& p : mesh.vertices)
    fuzz::check(p.allFinite(), "a loaded vertex is not finite");
  return 0;
}
