#pragma once
// Particle-to-grid transfer (P2G): trilinear splatting of particle velocities onto the MAC faces,
// normalised by the summed weights. With APIC particles, each particle carries its affine field
// v_p + C_p (x - x_p) (Jiang et al. 2015).
#include <array>
#include <cstddef>
#include <vector>

#include "solver/grid/MacGrid.h"
#include "solver/particles/ParticleBins.h"

namespace nbflip {

/// The faces a particlesToGrid call may have written: per face component, per (j, k) row of its
/// faces, the range [begin, end) of i near a cell holding particles (rows without any: empty).
/// The next call on the same grid and fields clears just those and normalises just its own
/// faces, instead of sweeping every face of the box: NB-FLIP's particles fill a band around the
/// surface, and the dense fills and normalisation were a fifth of P2G at 128^3.
struct P2gFootprint {
  Vec3i cells = Vec3i::Zero();  ///< the grid described; any other means "unknown, clear all"
  std::array<std::vector<int>, 3> begin, end;
  std::vector<int> cellBegin, cellEnd;  ///< scratch: occupied i range of each cell row
};

/// The number of faces a footprint spans, over the three components.
std::size_t footprintFaces(const P2gFootprint& footprint);

/// velocity[f] = sum_p w_pf v_pf / sum_p w_pf where the weight sum exceeds a small threshold;
/// weight[f] = sum_p w_pf; mask[f] = 1 where velocity[f] came from particles; 0 elsewhere.
/// `particles` must be sorted by cell (bins from sortParticlesByCell on the same geometry).
/// `footprint` must describe what the previous call wrote into these three fields, or be
/// default-constructed (then every face is cleared); it is updated for the next call.
void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask, P2gFootprint& footprint);
/// The same from scratch: every face cleared first.
void particlesToGrid(const Particles& particles, const ParticleBins& bins, MacGrid& velocity,
                     FaceWeights& weight, FaceMask& mask);

}  // namespace nbflip
