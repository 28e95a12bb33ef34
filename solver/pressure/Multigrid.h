#pragma once
// Geometric multigrid V-cycle as a preconditioner for CG on the assembled pressure system, after
// McAdams, Sifakis & Teran 2010, "A parallel multigrid Poisson solver for fluids simulation on
// large grids". Unlike MIC(0), whose triangular sweeps are recurrences over the cell order and so
// run on one thread, every step of the cycle (red-black Gauss-Seidel, residual, transfers) is a
// per-cell update that runs in parallel over z-planes, and the iteration count stays nearly flat
// as the grid is refined.
//
// Hand-written rather than a library: the only algebraic multigrid in Debian 12 is hypre, which is
// MPI-based, and its setup (coarsening and Galerkin products on a general sparse matrix) would be
// paid again every substep because the liquid moves; this geometric hierarchy is built in a few
// linear passes straight from the 7-point system.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/pressure/PoissonSystem.h"

namespace nbflip {

/// z = M^-1 r for the PoissonSystem it was built from: one V-cycle from a zero guess. Levels by
/// 2x coarsening of the cell box (a coarse cell is an unknown if a child is), coarse operators by
/// face-coupling sums (see coarsen() in Multigrid.cpp), trilinear prolongation (renormalised over
/// the parents that exist), restriction its exact transpose, red-black Gauss-Seidel smoothing
/// forwards before and backwards after the correction. That makes M^-1 symmetric, and positive
/// definite whatever the coarse levels do, since the smoother alone is (its part of M^-1 is
/// S^T D S); on the complement of the floating components' constant vectors, as CG requires.
/// Deterministic and independent of the thread count: every parallel step writes each cell
/// from values no other step of the same pass writes.
class MultigridPreconditioner {
 public:
  /// An empty hierarchy; build() before apply().
  MultigridPreconditioner() = default;
  /// Builds the level hierarchy for `sys`, which must outlive this object's use.
  explicit MultigridPreconditioner(const PoissonSystem& sys) { build(sys); }

  /// (Re)builds the hierarchy (fine level = `sys` itself), reusing the memory of a previous build
  /// where it is large enough: fresh pages cost more to fault in than the whole setup computes.
  void build(const PoissonSystem& sys);

  /// z = M^-1 r; r and z are in row order and have sys.size() entries (z is resized).
  void apply(const std::vector<double>& r, std::vector<double>& z);

  /// Number of grid levels, the fine one included.
  int levels() const { return levelCount_; }

  /// One level of the hierarchy on a cell box, stored with a halo of non-unknown cells (one layer
  /// below, two above every axis) so neighbour and transfer stencils need no bounds tests.
  /// Coefficients and vectors are floats: a preconditioner needs no more, and the sweeps are
  /// bandwidth bound (halving the bytes of x, b and the diagonal took bench_pressure's 128^3
  /// V-cycle from 13.2 to 10.5 ms on 1 thread, at the same CG iterations). M^-1 is then
  /// symmetric to float round-off (~1e-7 of its scale), far below what CG's tolerance resolves;
  /// CG itself keeps its vectors in double.
  ///
  /// Every array is split by colour ((i + j + k) % 2, the red-black colour): the cells of colour
  /// 0 in a block of `half` entries, then those of colour 1, each block in x-y-z order with the
  /// x axis halved (cell i at (i + 1) / 2 of its row). A half sweep then updates one block in
  /// unit steps, reading the other block in unit steps, and vectorises; in the plain layout it
  /// updated every other cell and read every cache line of every array for half of them. With
  /// the prolongation from plainX (below) this took the V-cycles of basin_dam's first 0.25 s at
  /// 128^3 from 3.0 to 1.8 s on 1 thread, to the same bits.
  struct Level {
    Vec3i cells = Vec3i::Zero();   ///< logical cells per axis
    std::size_t sy = 0, sz = 0;    ///< strides of y and z within a colour's block (x is 1)
    std::size_t half = 0;          ///< entries per colour block; colour 1's block follows 0's
    std::vector<float> diag;       ///< A(c, c); 0 where c is no unknown
    std::vector<float> off[3];     ///< A(c, c + axis) (<= 0), 0 where either side is no unknown
    std::vector<float> invWeight;  ///< 1 / (sum of the prolongation weights of existing parents)
    std::vector<float> x, b;       ///< correction and right-hand side of this level
    /// x in the plain layout (x-y-z order, the same halo), copied once the level's part of the
    /// cycle is done, for the finer level's prolongation: its trilinear stencil reads pairs of
    /// neighbours along x, which the colour split keeps in two blocks.
    std::vector<float> plainX;
    std::size_t plainSy = 0, plainSz = 0;  ///< strides of y and z in plainX
    /// Per (j, k) line: the first and one-past-last logical i holding an unknown.
    std::vector<int> spanBegin, spanEnd;
    /// Per z-plane: its span cells (the smoothing's work there), to balance threads by.
    std::vector<std::uint32_t> planeCost;
    /// Per z-plane: the first and one-past-last j of its lines with a span (empty without
    /// unknowns). Every pass over a plane visits these lines only, so a level's work follows
    /// the liquid rather than its box.
    std::vector<int> planeLineBegin, planeLineEnd;
    int firstLine(int k) const { return planeLineBegin[static_cast<std::size_t>(k)]; }
    int endLine(int k) const { return planeLineEnd[static_cast<std::size_t>(k)]; }

    /// Where line (j, k) starts in colour `colour`'s block: its cell i of that colour is at
    /// lineStart + (i + 1) / 2.
    std::size_t lineStart(int colour, int j, int k) const {
      return static_cast<std::size_t>(colour) * half + static_cast<std::size_t>(j + 1) * sy +
             static_cast<std::size_t>(k + 1) * sz;
    }
    /// The cells of line (j, k) in both colour blocks: at(i) is cell (i, j, k)'s index, without the
    /// line's part of the arithmetic for every cell.
    struct Line {
      std::size_t start[2];  ///< start[p]: lineStart of the colour of the cells with i % 2 == p
      std::size_t at(int i) const { return start[i & 1] + static_cast<std::size_t>((i + 1) >> 1); }
    };
    Line line(int j, int k) const {
      const int parity = (j + k) & 1;
      return {{lineStart(parity, j, k), lineStart(parity ^ 1, j, k)}};
    }
    std::size_t plainIndex(int i, int j, int k) const {
      return static_cast<std::size_t>(i + 1) + static_cast<std::size_t>(j + 1) * plainSy +
             static_cast<std::size_t>(k + 1) * plainSz;
    }
    bool isUnknown(std::size_t c) const { return diag[c] > 0.0f; }
  };

 private:
  void cycle(int l);

  const PoissonSystem* sys_ = nullptr;
  std::vector<Level> levels_;  ///< may hold more levels than in use, from an earlier build
  int levelCount_ = 0;
  std::vector<float> scaledResidual_;    ///< scratch: a level's residual / prolongation weight sum
  std::vector<double> projected_;        ///< r with the floating components' means removed
  std::vector<std::size_t> rowStorage_;  ///< row -> storage index on the fine level
};

}  // namespace nbflip
