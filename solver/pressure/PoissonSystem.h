#pragma once
// The assembled pressure system in 7-point form (symmetric positive definite on liquid cells),
// exposed so tests and benchmarks can compare solvers on the very same matrix.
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
  std::vector<double> diag;                 ///< A(i,i)
  std::vector<double> offX, offY, offZ;     ///< A(i, i+x), A(i, i+y), A(i, i+z) (<= 0), per row
  std::vector<double> rhs;                  ///< b

  std::size_t size() const { return diag.size(); }
  /// y = A x
  void multiply(const std::vector<double>& x, std::vector<double>& y) const;
  Eigen::SparseMatrix<double> toEigen() const;
};

/// Assembles the system for `in` (scaled so that A p = b has p in Pa).
PoissonSystem assemblePoisson(const MacGrid& velocity, const PressureInput& in);

struct PcgResult {
  int iterations = 0;
  double residual = 0.0;
  bool converged = false;
};

/// Preconditioned CG on `sys`, starting from x (its size must be sys.size()).
PcgResult solvePcg(const PoissonSystem& sys, std::vector<double>& x, const PressureSettings& s);

}  // namespace nbflip
