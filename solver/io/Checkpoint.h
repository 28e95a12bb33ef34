#pragma once
// Everything a run needs to continue exactly where it stopped (docs/ARCHITECTURE.md section 4,
// DIR/checkpoint.h5): the clock, the particles and the grids. No random stream needs saving:
// seeding hashes the scene's seed with substep, cell and sample indices (ParticleSeeder),
// so a resumed run seeds what an unbroken one would.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "solver/grid/Field3.h"
#include "solver/grid/GridGeometry.h"
#include "solver/grid/MacGrid.h"
#include "solver/particles/Particles.h"

namespace nbflip {

struct CheckpointData {
  int frame = 0;                   ///< last frame whose files are on disk
  double time = 0.0;               ///< simulated seconds at that frame
  std::uint64_t substepCount = 0;  ///< substeps taken since the start of the run
  /// The solver's volume account: initial, emitted, outflow (m^3), error integral (s), surface
  /// area (m^2); empty in checkpoints written before it existed.
  std::vector<double> volumeAccount;
  GridGeometry geometry;
  Particles particles;    ///< affine matrices only when the method uses them (APIC)
  MacGrid velocity;       ///< face velocities on `geometry`
  CellField liquidPhi;    ///< cell-centred, on `geometry`
  CellField pressure;     ///< cell-centred, on `geometry`
  std::string sceneJson;  ///< the normalised scene the run was started with
};

/// Writes `data` to an HDF5 file atomically: float arrays as float32, doubles as float64, so
/// readCheckpoint restores every value bit for bit. Throws std::runtime_error when the arrays do
/// not match `data.geometry` or the file cannot be written.
void writeCheckpoint(const std::filesystem::path& path, const CheckpointData& data);

/// Reads a file written by writeCheckpoint. Throws std::runtime_error naming the file and the
/// reason when it is missing, not a checkpoint, corrupt, or its arrays do not match its geometry.
CheckpointData readCheckpoint(const std::filesystem::path& path);

}  // namespace nbflip
