// Fuzz target: the checkpoint reader (solver/io/Checkpoint, DIR/checkpoint.h5), through a scratch
// file as `nbflip run --resume` and a requeued job open it. Properties: a damaged file is a
// std::runtime_error naming the reason, never another exception or a crash; a file that reads
// has arrays that match its geometry.
#include <cstdint>
#include <string>

#include "fuzz/FuzzSupport.h"
#include "solver/io/Checkpoint.h"

using namespace nbflip;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static fuzz::ScratchFile scratch("nbflip-fuzz-checkpoint");
  const auto& path = scratch.write(fuzz::bytes(data, size), "h5");
  CheckpointData c;
  try {
    c = readCheckpoint(path);
  } catch (const std::runtime_error&) {
    return 0;
  }
  const GridGeometry& g = c.geometry;
  fuzz::check((g.cells.array() >= 1).all() && g.h > 0.0, "a read checkpoint has a grid");
  fuzz::check(c.liquidPhi.geometry() == g && c.pressure.geometry() == g,
              "the cell fields match the grid");
  const std::size_t n = c.particles.position.size();
  fuzz::check(c.particles.velocity.size() == n, "every particle has a velocity");
  fuzz::check(c.particles.id.size() == n, "every particle has an id");
  fuzz::check(!c.particles.withAffine || c.particles.affine.size() == n,
              "every APIC particle has an affine matrix");
  return 0;
}
