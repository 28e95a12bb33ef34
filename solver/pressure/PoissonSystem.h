#pragma once
// The assembled pressure system in 7-point form (symmetric; positive definite on every connected
// liquid region touching air, semi-definite on sealed full ones), exposed so tests and benchmarks
// can compare solvers on the very same matrix. Rows follow the cell order (x fastest).
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/SparseCore>

#include "solver/pressure/PressureSolver.h"

namespace nbflip {

struct PoissonSystem {
  Vec3i cells = Vec3i::Zero();
  std::vector<std::int32_t> unknownOfCell;  ///< cell index -> row, -1 if not an unknown
  std::vector<std::int32_t> cellOfUnknown;  ///< row -> cell index
  /// Per line of cells (j, k), at j + k * cells.y(): the first and one-past-last i of its
  /// unknowns (both 0 when it has none). The multigrid's fine level takes its spans from them,
  /// and the next assembly into this system resets unknownOfCell on them alone.
  std::vector<int> lineBegin, lineEnd;
  std::vector<double> diag;              ///< A(i,i)
  std::vector<double> offX, offY, offZ;  ///< A(i, i+x), A(i, i+y), A(i, i+z) (<= 0), per row
  std::vector<double> rhs;               ///< b
  /// Row -> id of its connected component when that component has no Dirichlet (air) cell, else
  /// -1. A is singular on such a "floating" component (constant null vector), so the assembly
  /// removed the rhs mean there and the solver returns the zero-mean solution.
  std::vector<std::int32_t> floatingComponent;
  int floatingComponentCount = 0;
  /// Working memory of assemblePoisson, meaningless once it returns; kept with the system so
  /// that assembling into it again allocates nothing when it has held a system as large.
  struct AssemblyScratch {
    std::vector<char> anchored;          ///< row, then component root -> has an air face
    std::vector<std::size_t> planeRows;  ///< z-plane -> its first row (nz + 1 entries)
  } scratch;

  std::size_t size() const { return diag.size(); }
  /// y = A x, for finite x (absent x-couplings enter as 0 * x, which keeps the loop branch-light).
  void multiply(const std::vector<double>& x, std::vector<double>& y) const;
  Eigen::SparseMatrix<double> toEigen() const;
  /// Subtracts from x its mean over each floating component. The pressure there is defined up to
  /// a constant; pinning it to zero mean makes the answer independent of the start vector and of
  /// round-off drift along the null vector. Sums in floatingSum and floatingRows: not for
  /// concurrent calls on one system (solvePcg calls it once per iteration, from one thread).
  void removeFloatingMeans(std::vector<double>& x) const;
  /// Per floating component: the sum of x and the row count, kept so that removeFloatingMeans
  /// allocates nothing after its first call on a system this size.
  mutable std::vector<double> floatingSum, floatingRows;

  const std::vector<double>& off(int axis) const {
    return axis == 0 ? offX : (axis == 1 ? offY : offZ);
  }
  /// Cell-index distance between neighbours along `axis` (rows follow the cell order).
  std::size_t stride(int axis) const {
    return axis == 0 ? 1
                     : (axis == 1 ? static_cast<std::size_t>(cells.x())
                                  : static_cast<std::size_t>(cells.x()) * cells.y());
  }
  /// Row of the cell one step down `axis` from row r, -1 if that cell is no unknown. At the low
  /// side of the domain this is the wrapped-around cell at the high side, whose +axis coupling is
  /// 0, so A(r, lowerRow) == off(axis)[lowerRow] holds without a bounds test.
  std::int32_t lowerRow(std::size_t r, int axis) const {
    const std::size_t c = static_cast<std::size_t>(cellOfUnknown[r]);
    const std::size_t s = stride(axis);
    return c >= s ? unknownOfCell[c - s] : -1;
  }
  /// Row of the cell one step up `axis`; only meaningful where off(axis)[r] != 0.
  std::int32_t upperRow(std::size_t r, int axis) const {
    return unknownOfCell[static_cast<std::size_t>(cellOfUnknown[r]) + stride(axis)];
  }
};

/// Assembles the system for `in` (scaled so that A p = b has p in Pa).
PoissonSystem assemblePoisson(const MacGrid& velocity, const PressureInput& in);
/// The same, into `sys` (every field overwritten), reusing its memory: no allocation once `sys`
/// has held a system at least as large, as in a simulation from one substep to the next.
void assemblePoisson(const MacGrid& velocity, const PressureInput& in, PoissonSystem& sys);

struct PcgResult {
  int iterations = 0;
  double residual = 0.0;  ///< ||b - A x||_2 / ||b||_2 of the returned x
  bool converged = false;
};

/// Preconditioned CG on `sys`, starting from x (its size must be sys.size()). Keeps its vectors
/// and the multigrid hierarchy in one PcgWorkspace per calling thread (up to ~110 bytes per cell
/// of the largest grid solved on it); the overload in PcgWorkspace.h takes the caller's.
PcgResult solvePcg(const PoissonSystem& sys, std::vector<double>& x, const PressureSettings& s);

}  // namespace nbflip
