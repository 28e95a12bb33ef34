#pragma once
// Where new particles go. Three places make them: the initial fill, the emitters and the narrow
// band's resampling. Each draws its jitter from its own hash stream (a salt of the scene's seed),
// indexed by substep, cell and sample, so that a run gives the same particles on any number of
// threads and a resumed run the same as an uninterrupted one: nothing random is kept in a
// checkpoint (solver/io/Checkpoint.h).
#include <cstdint>

#include "solver/grid/GridGeometry.h"
#include "solver/grid/Vec.h"

namespace nbflip {

/// Which of the three seeding loops asks; the value salts the seed so the streams differ.
enum class SeedPurpose : std::uint64_t { Initial = 0x00, Emitter = 0xE1, Resample = 0x5A };

/// Solid clearance of a new particle, in cells: seeded particles keep at least this distance
/// from every solid, so the push out of solids (margin 0.05 h) never moves one just made.
inline constexpr double kSeedClearanceCells = 0.1;

class ParticleSeeder {
 public:
  ParticleSeeder(const GridGeometry& geometry, std::uint64_t seed)
      : geometry_(geometry), seed_(seed) {}

  /// Sample `s` of cell `c` at substep `substep`: a point of the cell, uniform in it, or, with
  /// `stratified` (used when the count is a multiple of eight), uniform in octant s mod 8.
  Vec3d position(SeedPurpose purpose, std::uint64_t substep, const Vec3i& c, int s,
                 bool stratified = false) const;

 private:
  const GridGeometry& geometry_;
  std::uint64_t seed_;
};

}  // namespace nbflip
