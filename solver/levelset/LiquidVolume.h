#pragma once
// The volume enclosed by a cell-centred level set, sub-cell accurate: phi is read as the piecewise
// linear function on the lattice of cell centres (each brick between eight centres split into six
// tetrahedra along its main diagonal, Kuhn's triangulation), extended to the domain faces by the
// value of the cell beside them, and the part of every tetrahedron where that function is negative
// is integrated exactly. Exact for a planar surface at any position and orientation; second order
// in h for a curved one (a sphere 32 cells across is measured to 0.1%); a droplet smaller than a
// cell counts with its own size, not as a whole cell as a clamp(1/2 - phi/h) h^3 sum does.
#include "solver/grid/MacGrid.h"

namespace nbflip {

/// Volume (m^3) of {phi + offset < 0} over the whole domain of phi's grid (cell-centred); cells
/// marked in `frozen` (on phi's grid) keep their value without the offset.
double enclosedVolume(const CellField& phi, double offset = 0.0, const CellFlags* frozen = nullptr);

/// The part of that volume inside the bricks that read any of the cells lo..hi (inclusive, clamped
/// to the grid): two fields that differ only in those cells differ in enclosedVolume by exactly the
/// difference of this. Empty (0) when lo > hi on some axis.
double enclosedVolumeNear(const CellField& phi, const Vec3i& lo, const Vec3i& hi);

/// The constant d, |d| <= maxOffset, for which enclosedVolume(phi, d, frozen) is target to a
/// relative `tolerance`, given volume = enclosedVolume(phi) (secant iterations, usually one or
/// two measures of the grid); the bound when it is out of reach, 0 when target <= 0 or already
/// met. `area` (m^2, -dV/dd) seeds the first step when > 0 and returns the last secant's.
double offsetForVolume(const CellField& phi, double volume, double target, double maxOffset,
                       double tolerance, const CellFlags* frozen, double& area);

/// Fraction (0..1) of a tetrahedron where the linear function with these vertex values is
/// negative. Exposed for the tests.
double tetrahedronNegativeFraction(const double value[4]);

}  // namespace nbflip
