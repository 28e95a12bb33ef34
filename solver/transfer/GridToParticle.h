#pragma once
// Grid-to-particle transfer (G2P): PIC, FLIP (blend of the two) and APIC velocity updates.
#include "solver/grid/MacGrid.h"
#include "solver/particles/Particles.h"

namespace nbflip {

/// FLIP/PIC blend (Zhu & Bridson 2005): v = ratio * (v + u_new(x) - u_old(x)) + (1-ratio) u_new(x).
/// ratio = 0 is PIC, 1 is pure FLIP. Leaves u_new(x) in particles.sampledVelocity.
void gridToParticlesFlip(const MacGrid& newVelocity, const MacGrid& oldVelocity, double flipRatio,
                         Particles& particles);

/// APIC (Jiang et al. 2015): v = u_new(x), C = sum over the trilinear stencil of u_f grad w_f.
void gridToParticlesApic(const MacGrid& newVelocity, Particles& particles);

}  // namespace nbflip
