#pragma once
// Pressure projection: assemble the variational Poisson system on liquid cells (ghost-fluid free
// surface, fractional solid face areas after Batty, Bertails & Bridson 2007, solid velocity in the
// divergence as in the paper's Algorithm 2), solve it with PCG and subtract the pressure gradient.
#include <array>
#include <cstddef>
#include <memory>

#include "solver/grid/MacGrid.h"
#include "solver/scene/Scene.h"

namespace nbflip {

class ActiveTiles;

struct PressureInput {
  const CellField& liquidPhi;        ///< signed distance to the free surface, < 0 in liquid
  const FaceWeights& faceOpen;       ///< open (non-solid) area fraction per face, 0 at walls
  const MacGrid& solidVelocity;      ///< solid velocity per face (walls: 0)
  std::array<Boundary, 6> boundary;  ///< x-, x+, y-, y+, z-, z+; open sides are air (p = 0)
  double dt = 0.0;
  double density = 1000.0;
  PressureSettings settings;
  /// The divergence (1/s) the projected velocity is to have on every liquid cell instead of 0:
  /// the volume correction's source term (VolumeCorrection.h; Kim et al. 2007, Eq. 4). A sealed,
  /// completely full region keeps its volume whatever this says (its rhs mean is removed).
  double divergenceSource = 0.0;
  /// Optional: a pressure (Pa, on liquidPhi's cells) to start the PCG from instead of zero, such
  /// as the previous substep's. Much of the pressure carries over from one substep to the next
  /// (in a pool most of it is hydrostatic), so the same relative tolerance takes fewer
  /// iterations: 10% fewer on basin_dam at 64^3. It may be the `pressure` output field.
  const CellField* initialGuess = nullptr;
  /// Optional: the active set of a narrow-band step, on liquidPhi's cells, whose air tiles hold
  /// no liquid cell (phi >= 0 throughout them; the solver builds its tiles on a level set no lower
  /// than liquidPhi there). The assembly then looks for unknowns in the other tiles only, and the
  /// projection closes or leaves invalid the faces with both cells in air tiles, so their cost
  /// follows the liquid, not the box; the results are the same as without them.
  const ActiveTiles* tiles = nullptr;
};

/// Solver result: what the PCG did (docs/ARCHITECTURE.md section 8, rule 5: no printing).
struct PressureResult {
  int iterations = 0;
  double residual = 0.0;  ///< final relative residual ||b - Ap|| / ||b||
  bool converged = false;
  std::size_t unknowns = 0;  ///< liquid cells in the system
};

/// The memory projectPressure works in (the Poisson system, the PCG vectors, the multigrid
/// hierarchy, the pressure in cell order), kept by the caller from one solve to the next so that
/// every solve after the first allocates nothing: the fresh pages cost more than the arithmetic
/// of the setup and several CG iterations. Holds up to ~180 bytes per cell of the largest grid
/// solved in it. Its contents between solves are meaningless: results never depend on them.
/// Since it carries no state, a copy is a fresh, empty workspace (so that a solver holding one
/// stays copyable) and assigning one keeps the target's own memory.
class PressureWorkspace {
 public:
  PressureWorkspace();
  ~PressureWorkspace();
  PressureWorkspace(PressureWorkspace&&) noexcept;
  PressureWorkspace& operator=(PressureWorkspace&&) noexcept;
  PressureWorkspace(const PressureWorkspace&) : PressureWorkspace() {}
  PressureWorkspace& operator=(const PressureWorkspace&) { return *this; }

  struct Buffers;  ///< defined in PressureSolver.cpp, out of the way of the solver's includes
  Buffers& buffers() { return *buffers_; }

 private:
  std::unique_ptr<Buffers> buffers_;
};

/// Makes `velocity` discretely divergence-free on liquid cells. Writes the pressure (Pa, 0 in air
/// and solid) and marks in `valid` the faces whose velocity the projection defined (faces with
/// liquid on a side and open area > 0) with 1. Faces with no open area (inside solids, and every
/// face on a wall side whatever faceOpen says there) take the solid velocity and are marked
/// kKnownBoundary (MacGrid.h): known, but no extrapolation ring starts from them. The PCG
/// uses in.settings.preconditioner: MIC(0), the multigrid V-cycle of Multigrid.h or none. Throws
/// std::runtime_error on mismatched grids, dt or density <= 0; a solve that stops at
/// maxIterations returns converged = false. `pressure` and `valid` are refilled in place when
/// they already have the liquid level set's grid; everything else lives in `workspace`.
PressureResult projectPressure(MacGrid& velocity, const PressureInput& in, CellField& pressure,
                               FaceMask& valid, PressureWorkspace& workspace);
/// The same in one workspace per calling thread, kept until the thread ends.
PressureResult projectPressure(MacGrid& velocity, const PressureInput& in, CellField& pressure,
                               FaceMask& valid);

/// Open area fraction of every face from the solid SDF on nodes (Batty et al. 2007: the part of
/// each face square where phi > 0, exact for planar phi), with faces on wall sides closed (0) and
/// faces on open sides following the same rule (air outside). Fractions below 0.01 become 0.
/// `faceOpen` is resized to solidPhi's grid.
void computeFaceOpenFractions(const NodeField& solidPhi, const std::array<Boundary, 6>& boundary,
                              FaceWeights& faceOpen);

}  // namespace nbflip
