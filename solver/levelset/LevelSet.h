#pragma once
// Level-set tools on cell-centred signed distance fields (negative in liquid): the particle level
// set, redistancing and extrapolation of values into the cells and faces where they are unknown.
#include <cstddef>
#include <memory>

#include "solver/grid/ActiveTiles.h"
#include "solver/grid/MacGrid.h"
#include "solver/particles/ParticleBins.h"
#include "solver/particles/Particles.h"

namespace nbflip {

/// Particle level set: phi(x) = min_p |x - x_p| - radius over particles within a few cells (the
/// union of spheres, not Zhu & Bridson 2005's weighted-average surface: NB-FLIP uses phi^p only
/// through phi = min(phi^0 + h, phi^p) followed by redistancing, and the union is exact, cheap and
/// parameter-free); cells with no particle near get `farValue`.
/// `radius` is the sphere radius in metres. The solver uses 0.5 sqrt(3) 1.01 h = 0.875 h
/// (LiquidSolver::particleRadius, as mantaflow's unionParticleLevelset): jittered particles leave
/// gaps up to a sub-cell diagonal, which a smaller radius opens into air bubbles. Values are exact
/// (to float round-off) at cells whose nearest particle is within radius + 2h of the cell centre;
/// other cells get farValue. Throws on a cell field that is not cell-centred, a radius <= 0 or a
/// non-finite particle.
void particleLevelSet(const Particles& particles, double radius, float farValue, CellField& phi);
/// The same for particles already sorted by cell on phi's grid (sortParticlesByCell): no copy.
void particleLevelSet(const Particles& particles, const ParticleBins& bins, double radius,
                      float farValue, CellField& phi);
/// phi = min(cap + capShift, the union of spheres): NB-FLIP's combination of the advected grid
/// level set with the particles' in one pass. Exact, and cheaper than the union alone: a cell
/// whose cap is below -radius needs no search (no sphere reaches deeper), and the cap bounds the
/// search elsewhere. `cap` must be cell-centred on phi's grid, and another field than phi.
void particleLevelSetMin(const Particles& particles, const ParticleBins& bins, double radius,
                         float farValue, const CellField& cap, float capShift, CellField& phi);

/// Memory that redistance and extrapolate reuse from call to call: it grows to the largest grid
/// and band seen, after which a call allocates nothing. One per caller, never used by two calls
/// at once. A copy starts empty (like PressureWorkspace), so a copied solver shares nothing.
class LevelSetWorkspace {
 public:
  LevelSetWorkspace();
  ~LevelSetWorkspace();
  LevelSetWorkspace(LevelSetWorkspace&&) noexcept;
  LevelSetWorkspace& operator=(LevelSetWorkspace&&) noexcept;
  LevelSetWorkspace(const LevelSetWorkspace&) : LevelSetWorkspace() {}
  LevelSetWorkspace& operator=(const LevelSetWorkspace&) { return *this; }

  struct Buffers;  ///< defined in LevelSetWorkspace.h, included only by the level-set sources
  Buffers& buffers() { return *buffers_; }

 private:
  std::unique_ptr<Buffers> buffers_;
};

/// What redistance did.
struct RedistanceResult {
  std::size_t interfaceCells = 0;  ///< cells next to a sign change, fixed from the crossing
  std::size_t solvedCells = 0;     ///< other band cells, given their distance to the surface
  int sweeps = 0;                  ///< closest-point propagation sweeps until nothing changed
};

/// How far redistancing reaches on each side of the surface, in cells: a band may be deeper in the
/// liquid than in the air, where fewer readers need a distance.
struct RedistanceBand {
  int inside = 1;   ///< cells on the liquid side (phi < 0)
  int outside = 1;  ///< cells on the air side (phi >= 0)
};

/// Redistances phi to |grad phi| = 1 within `bandCells` cells of the zero crossing, keeping the
/// crossing in place (sub-cell accurate); values beyond the band are clamped to +-bandCells*h
/// with their sign kept. No cell changes sign. Throws on NaN or bandCells < 1.
RedistanceResult redistance(CellField& phi, int bandCells);
/// The same with reused memory (bit-identical results).
RedistanceResult redistance(CellField& phi, int bandCells, LevelSetWorkspace& workspace);
/// The same with a band of band.inside cells in the liquid (values clamped to -inside*h) and
/// band.outside cells in the air (clamped to +outside*h); {n, n} is the symmetric band n, bit for
/// bit. Throws if either is < 1.
RedistanceResult redistance(CellField& phi, RedistanceBand band, LevelSetWorkspace& workspace);

/// One pass of the separable [1 2 1]/4 filter along each axis, x, then y, then z: damps the
/// cell-scale bumps that jittered particles leave in the union of spheres (they would drive
/// spurious currents of about sqrt(g * bump)) while moving a smooth surface by O(h^2 curvature)
/// only. The border cells repeat themselves as their missing neighbour. `scratch` is working
/// memory (given phi's grid if it has another) and is left holding an intermediate pass.
void smoothSurface(CellField& phi, CellField& scratch);

/// Extrapolates `field` from samples with valid != 0 into invalid ones, `layers` rings outward:
/// the first ring is the invalid samples next to a valid one marked 1 (not kKnownBoundary,
/// MacGrid.h), each further ring the invalid neighbours of the last, and each new value the mean of
/// its valid face neighbours of either mark. Marks the filled samples 1.
void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers);
/// Same for the three MAC components.
void extrapolate(MacGrid& velocity, FaceMask& valid, int layers);
/// The same with reused memory (bit-identical results). With `tiles` (on the field's cells), the
/// search for the first ring skips the rows that cross only air tiles: the caller guarantees
/// that every sample marked 1 lies within two cells of a cell below the tiles' air threshold (as
/// the pressure projection marks them: faces next to liquid, or next to a solid cell that the
/// pressure's level set fills from a liquid neighbour), and the result is then the same as
/// without.
void extrapolate(Field3<float>& field, Field3<unsigned char>& valid, int layers,
                 LevelSetWorkspace& workspace, const ActiveTiles* tiles = nullptr);
void extrapolate(MacGrid& velocity, FaceMask& valid, int layers, LevelSetWorkspace& workspace,
                 const ActiveTiles* tiles = nullptr);

}  // namespace nbflip
