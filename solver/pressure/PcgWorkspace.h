#pragma once
// The memory solvePcg works in, owned by the caller so that a simulation's substeps after the
// first allocate nothing (fresh pages cost more to fault in than several CG iterations compute).
#include <vector>

#include "solver/pressure/Multigrid.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip {

/// Vectors of one PCG solve and the preconditioners' state, rebuilt for every system in the
/// memory of the last. Contents between solves are meaningless; results never depend on them.
struct PcgWorkspace {
  std::vector<double> r, z, p, t;             ///< residual, preconditioned residual, direction, A p
  std::vector<double> micPivots, micScratch;  ///< MIC(0): inverse pivot roots, forward sweep
  MultigridPreconditioner multigrid;
};

/// solvePcg in `ws`: the same iterates, bit for bit, as the overload without a workspace.
PcgResult solvePcg(const PoissonSystem& sys, std::vector<double>& x, const PressureSettings& s,
                   PcgWorkspace& ws);

}  // namespace nbflip
