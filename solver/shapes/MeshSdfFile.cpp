#include "solver/shapes/MeshSdfFile.h"

#include <unistd.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include "solver/errors/Errors.h"

namespace nbflip {

void writeMeshSdfVdb(const std::filesystem::path& mesh, double cellSize,
                     const std::filesystem::path& outVdb) {
  if (!(cellSize > 0.0) || !std::isfinite(cellSize))
    throw BadInput("sdf: cell size must be a positive number");
  if (outVdb.empty()) throw BadInput("sdf: no output file given");
  MeshReport report;
  TriangleMesh m = loadTriangleMesh(mesh, ShapeBuildOptions{}.maxTriangles, &report);
  MeshSdf::Options o;
  o.method = MeshSdf::Method::OpenVdb;
  o.voxelSize = cellSize;
  // MeshSdf stores two voxels beyond bandWidth for interpolation; the file keeps exactly
  // kSdfFileBandCells voxels of exact distances on each side.
  o.bandWidth = (kSdfFileBandCells - 2.0) * cellSize;
  const MeshSdf sdf(std::move(m), report, o);

  // Temporary name in the destination folder, so the rename is atomic (same file system).
  const std::filesystem::path dir = outVdb.has_parent_path() ? outVdb.parent_path() : ".";
  if (!std::filesystem::is_directory(dir))
    throw Failure("sdf: output folder " + dir.string() + " does not exist");
  const std::filesystem::path tmp =
      dir / std::string(".")
                .append(outVdb.filename().string())
                .append(".tmp")
                .append(std::to_string(::getpid()));  // appended: GCC bug 105329 at -O3
  try {
    sdf.writeVdb(tmp, "sdf");
    std::filesystem::rename(tmp, outVdb);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Failure("sdf: cannot write " + outVdb.string() + ": " + e.what());
  }
}

}  // namespace nbflip
