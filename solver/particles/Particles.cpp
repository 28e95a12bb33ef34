#include "solver/particles/Particles.h"

namespace nbflip {

void Particles::compact(const std::vector<unsigned char>& keep) {
  std::size_t out = 0;
  const bool withAffine = hasAffine();
  const bool withIds = hasIds();
  for (std::size_t n = 0; n < position.size(); ++n) {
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
}

}  // namespace nbflip
