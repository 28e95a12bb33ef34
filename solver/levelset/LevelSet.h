#pragma once
// Level-set tools on cell-centred signed distance fields (negative in liquid): the particle level
// set, redistancing and extrapolation of values into the cells and faces where they are unknown.
#include "solver/grid/MacGrid.h"
#include "solver/particles/Particles.h"

namespace nbflip {

/// Particle level set: phi(x) = min_p |x - x_p| - radius over particles within a few cells
/// (Zhu & Bridson 2005 style union of spheres); cells with no particle near get `farValue`.
void particleLevelSet(const Particles& particles, double radius, float farValue, CellField& phi);

/// Redistances phi to |grad phi| = 1 within `bandCells` cells of the zero crossing, keeping the
/// crossing in place (sub-cell accurate); values beyond the band are clamped to +-bandCells*h
/// with their sign kept.
void redistance(CellField& phi, int bandCells);

/// Extrapolates `field` from samples with valid != 0 into invalid ones, `layers` rings outward
/// (each new value = mean of its valid face-neighbours). Marks the filled samples valid.
void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers);
/// Same for the three MAC components.
void extrapolate(MacGrid& velocity, FaceMask& valid, int layers);

}  // namespace nbflip
