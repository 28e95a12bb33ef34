#include "solver/particles/Particles.h"

#include <algorithm>

namespace nbflip {

void Particles::compact(const std::vector<unsigned char>& keep) {
  const std::size_t count = position.size();
  std::size_t out = 0;
  const bool withAffine = hasAffine();
  const bool withIds = hasIds();
  for (std::size_t n = 0; n < count; ++n) {
    if (!keep[n]) continue;
    position[out] = position[n];
    velocity[out] = velocity[n];
    if (withAffine) affine[out] = affine[n];
    if (withIds) id[out] = id[n];
    ++out;
  }
  position.resize(out);
  velocity.resize(out);
  if (withAffine) affine.resize(out);
  if (withIds) id.resize(out);
  // The samples cover a prefix of the particles (sampledVelocity); the kept ones stay in order.
  const std::size_t sampled = std::min(sampledVelocity.size(), count);
  std::size_t sampledOut = 0;
  for (std::size_t n = 0; n < sampled; ++n)
    if (keep[n]) sampledVelocity[sampledOut++] = sampledVelocity[n];
  sampledVelocity.resize(sampledOut);
}

}  // namespace nbflip
