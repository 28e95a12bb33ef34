#include "solver/particles/Particles.h"

namespace nbflip {

void Particles::compact(const std::vector<unsigned char>& keep) {
  std::size_t out = 0;
  const bool withAffine = hasAffine();
  for (std::size_t n = 0; n < position.size(); ++n) {
    if (!keep[n]) continue;
    position[out] = position[n];
    velocity[out] = velocity[n];
    if (withAffine) affine[out] = affine[n];
    ++out;
  }
  position.resize(out);
  velocity.resize(out);
  if (withAffine) affine.resize(out);
}

}  // namespace nbflip
