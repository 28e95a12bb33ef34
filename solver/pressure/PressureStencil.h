#pragma once
// Internal to solver/pressure: the face-level pieces of the discrete pressure operator. The
// assembly (PoissonSystem.cpp) and the velocity update (PressureSolver.cpp) both use them, so the
// matrix and the subtracted gradient are one operator; that consistency is what makes the
// projected field discretely divergence-free (checked by tests/pressure/ProjectionTest.cpp).
#include <algorithm>
#include <cstddef>

#include "solver/pressure/PressureSolver.h"

namespace nbflip {

/// What the assembly (PoissonSystem.cpp) and the gradient update (PressureSolver.cpp) share of
/// the face-level operator: the input checks and the ghost-fluid interface fraction. Both treat
/// wall sides as faces without open area and the open sides as air half a cell out.
class PressureStencil {
 public:
  /// Smallest interface fraction: a liquid cell whose surface nearly touches its centre would
  /// otherwise get a diagonal of order 1/theta -> infinity (Gibou et al. 2002 clamp).
  static constexpr double kMinTheta = 0.01;
  /// An open domain side is air with p = 0 on the boundary face, half a cell from the centre.
  static constexpr double kOpenSideTheta = 0.5;

  /// Throws std::runtime_error unless every field matches the liquid level set's grid and dt,
  /// density and the settings are usable.
  static void validate(const MacGrid& velocity, const PressureInput& in);

  /// Distance, in cells, from the centre of a liquid cell (level set pc < 0) to the p = 0
  /// interface towards its non-liquid neighbour inside the grid (level set pn) (ghost fluid,
  /// Gibou et al. 2002; Enright et al. 2003). Towards an open side it is kOpenSideTheta.
  static double interfaceFraction(double pc, double pn) {
    return std::clamp(pc / (pc - pn), kMinTheta, 1.0);
  }
};

}  // namespace nbflip
