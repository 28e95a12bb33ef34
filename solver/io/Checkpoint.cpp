#include "solver/io/Checkpoint.h"

#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/H5Files.h"

namespace nbflip {
namespace {

/// A checkpoint whose arrays disagree with its geometry could not be resumed; refuse to write it
/// rather than discover that on restart.
void checkConsistent(const std::filesystem::path& path, const CheckpointData& data) {
  auto fail = [&](const std::string& reason) {
    throw std::runtime_error("checkpoint '" + path.string() + "': " + reason);
  };
  const GridGeometry& g = data.geometry;
  if ((g.cells.array() < 1).any() || !(g.h > 0.0)) {
    fail("geometry has no cells or a non-positive cell size");
  }
  auto checkField = [&](const char* name, const auto& field, Location loc) {
    if (field.geometry() != g || field.location() != loc ||
        field.dims() != storageDims(loc, g.cells)) {
      fail(std::string(name) + " does not match the checkpoint's grid geometry");
    }
  };
  checkField("liquid phi", data.liquidPhi, Location::CellCenter);
  checkField("pressure", data.pressure, Location::CellCenter);
  checkField("velocity u", data.velocity.u(), Location::FaceX);
  checkField("velocity v", data.velocity.v(), Location::FaceY);
  checkField("velocity w", data.velocity.w(), Location::FaceZ);
  const Particles& p = data.particles;
  if (p.velocity.size() != p.size()) {
    fail(std::to_string(p.size()) + " particle positions but " + std::to_string(p.velocity.size()) +
         " velocities");
  }
  if (p.hasAffine() && p.affine.size() != p.size()) {
    fail(std::to_string(p.size()) + " particle positions but " + std::to_string(p.affine.size()) +
         " affine matrices");
  }
}

}  // namespace

void writeCheckpoint(const std::filesystem::path& path, const CheckpointData& data) {
  checkConsistent(path, data);
  writeAtomically(path, [&](const std::filesystem::path& tmp) { writeCheckpointH5(tmp, data); });
}

CheckpointData readCheckpoint(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::runtime_error("checkpoint '" + path.string() + "' does not exist");
  }
  return readCheckpointH5(path);
}

}  // namespace nbflip
