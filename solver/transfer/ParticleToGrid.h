#pragma once
// Particle-to-grid transfer (P2G): trilinear splatting of particle velocities onto the MAC faces,
// normalised by the summed weights. With APIC particles, each particle carries its affine field
// v_p + C_p (x - x_p) (Jiang et al. 2015).
#include "solver/grid/MacGrid.h"
#include "solver/particles/ParticleBins.h"

namespace nbflip {

/// velocity[f] = sum_p w_pf v_pf / sum_p w_pf where the weight sum exceeds a small threshold;
/// weight[f] = sum_p w_pf; mask[f] = 1 where velocity[f] came from particles.
/// `particles` must be sorted by cell (bins from sortParticlesByCell on the same geometry).
void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask);

}  // namespace nbflip
