#include "solver/particles/ParticleSeeder.h"

#include "solver/particles/ParticleBins.h"

namespace nbflip {

Vec3d ParticleSeeder::position(SeedPurpose purpose, std::uint64_t substep, const Vec3i& c, int s,
                               bool stratified) const {
  const GridGeometry& g = geometry_;
  const std::uint64_t cell =
      static_cast<std::uint64_t>(c.x()) +
      static_cast<std::uint64_t>(g.cells.x()) *
          (static_cast<std::uint64_t>(c.y()) + static_cast<std::uint64_t>(g.cells.y()) * c.z());
  const std::uint64_t stream = substep * g.cellCount() + cell;
  Vec3d jitter = hashJitter(seed_ ^ static_cast<std::uint64_t>(purpose), stream, s);
  if (stratified) jitter = 0.5 * (jitter + Vec3d(s & 1, (s >> 1) & 1, (s >> 2) & 1));
  return g.node(c.x(), c.y(), c.z()) + g.h * jitter;
}

}  // namespace nbflip
