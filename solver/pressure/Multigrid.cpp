#include "solver/pressure/Multigrid.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/PlanePipeline.h"

namespace nbflip {
namespace {

using Level = MultigridPreconditioner::Level;

/// Red-black Gauss-Seidel sweeps before and (in the reverse colour order) after the coarse-grid
/// correction. Measured on the 128^3 dam break of bench_pressure, 1 thread: 1 sweep needs 13 CG
/// iterations (0.40 s), 2 need 8 (0.37 s), 3 need 6 (0.33 s).
constexpr int kSmoothingSweeps = 3;
/// Symmetric sweeps standing in for a direct solve on the coarsest level (at most 4 cells a side,
/// where a few dozen sweeps already reduce the error well below what the fine levels leave).
constexpr int kCoarsestSweeps = 16;
/// Coarsening stops once no axis has more cells than this.
constexpr int kCoarsestCells = 4;
/// A coarse diagonal this small relative to its children's is round-off of cancelling internal
/// couplings (float couplings, 6e-8 relative): the cell is then a pocket coupled to nothing
/// outside it (see coarsen()) and is left out of its level.
constexpr double kVanishingDiagonal = 1e-5;

/// Cell-centred linear interpolation along one axis: a fine cell takes 3/4 of its own parent and
/// 1/4 of the parent on its side; as a function of the distance from the coarse centre in fine
/// cells (restriction stencil of fine cells 2P-1 .. 2P+2).
constexpr std::array<float, 4> kRestrictWeights = {0.25f, 0.75f, 0.75f, 0.25f};

template <class F>
void forEachPlane(const Level& level, const F& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, level.cells.z()),
                    [&](const tbb::blocked_range<int>& r) {
                      for (int k = r.begin(); k < r.end(); ++k)
                        f(k);
                    });
}

/// Calls f(c) for every storage index of a span cell (unknowns and the gaps between them) on
/// plane k.
template <class F>
void forEachSpanCellOfPlane(const Level& level, int k, const F& f) {
  for (int j = 0; j < level.cells.y(); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * level.cells.y());
    const std::size_t row = level.index(0, j, k);
    for (int i = level.spanBegin[line]; i < level.spanEnd[line]; ++i)
      f(row + static_cast<std::size_t>(i));
  }
}

/// forEachSpanCellOfPlane over every plane, in parallel.
template <class F>
void forEachSpanCell(const Level& level, const F& f) {
  forEachPlane(level, [&](int k) { forEachSpanCellOfPlane(level, k, f); });
}

/// Sizes `L` for `cells` with every coefficient and vector zero, reusing its memory. Everything a
/// build and the cycles write lies on the spans of unknowns (gaps included), so when `L` already
/// has this shape only the previous spans are cleared: the liquid usually fills a fraction of
/// the box, and clearing all of it was most of the setup's time.
void resetLevel(Level& L, const Vec3i& cells) {
  const std::size_t lines = static_cast<std::size_t>(cells.y()) * cells.z();
  if (L.cells == cells && L.spanBegin.size() == lines && L.spanEnd.size() == lines) {
    forEachPlane(L, [&](int k) {
      for (int j = 0; j < L.cells.y(); ++j) {
        const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
        const std::size_t begin = L.index(L.spanBegin[line], j, k);
        const std::size_t end =
            begin + static_cast<std::size_t>(std::max(0, L.spanEnd[line] - L.spanBegin[line]));
        std::fill(L.diag.begin() + begin, L.diag.begin() + end, 0.0f);
        for (std::vector<float>& o : L.off)
          std::fill(o.begin() + begin, o.begin() + end, 0.0f);
        std::fill(L.invWeight.begin() + begin, L.invWeight.begin() + end, 0.0f);
        std::fill(L.x.begin() + begin, L.x.begin() + end, 0.0f);
        std::fill(L.b.begin() + begin, L.b.begin() + end, 0.0f);
      }
    });
    return;
  }
  L.cells = cells;
  L.storage = cells + Vec3i(3, 3, 3);
  L.sy = static_cast<std::size_t>(L.storage.x());
  L.sz = L.sy * static_cast<std::size_t>(L.storage.y());
  const std::size_t n = L.sz * static_cast<std::size_t>(L.storage.z());
  L.diag.assign(n, 0.0f);
  for (std::vector<float>& o : L.off)
    o.assign(n, 0.0f);
  L.invWeight.assign(n, 0.0f);
  L.x.assign(n, 0.0f);
  L.b.assign(n, 0.0f);
}

/// Per z-plane, the span cells of its lines (the smoothing's work there).
void computePlaneCosts(Level& L) {
  L.planeCost.assign(static_cast<std::size_t>(L.cells.z()), 0);
  forEachPlane(L, [&](int k) {
    std::uint32_t cost = 0;
    for (int j = 0; j < L.cells.y(); ++j) {
      const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
      cost += static_cast<std::uint32_t>(std::max(0, L.spanEnd[line] - L.spanBegin[line]));
    }
    L.planeCost[static_cast<std::size_t>(k)] = cost;
  });
}

std::size_t strideOf(const Level& L, int axis) {
  return axis == 0 ? 1 : (axis == 1 ? L.sy : L.sz);
}

/// The next coarser level: 2x2x2 children per cell, a cell an unknown if a child couples to
/// anything outside the cell. Coarse operator = P0^T A P0 / 2 with P0 the piecewise-constant
/// injection: each coarse face couples by half the sum of the 4 fine couplings crossing it, and
/// each coarse diagonal is half the sum of its children's Dirichlet (ghost-fluid) excess plus its
/// couplings. In the interior this is exactly the 7-point operator rediscretised at 2h (times the
/// 8 of the unscaled restriction), at fractional solid faces the face coefficient is the average
/// open area, and at the free surface it keeps the fine ghost-fluid weights. It is chosen over a
/// rediscretisation from cell labels because the PoissonSystem already holds all the boundary
/// information in its coefficients (no theta or solid fractions to re-derive per level), and
/// over the full Galerkin product with trilinear transfers because that has 27-point coarse
/// stencils. Symmetric and diagonally dominant by construction, so every level is positive
/// (semi)definite like the fine one.
void coarsen(const Level& f, Level& c) {
  const Vec3i nc((f.cells.x() + 1) / 2, (f.cells.y() + 1) / 2, (f.cells.z() + 1) / 2);
  resetLevel(c, nc);
  const std::size_t lines = static_cast<std::size_t>(nc.y()) * nc.z();
  c.spanBegin.assign(lines, 0);
  c.spanEnd.assign(lines, 0);
  forEachPlane(c, [&](int K) {
    for (int J = 0; J < nc.y(); ++J) {
      int spanFirst = -1, spanLast = -1;  // the line's span of unknowns
      // Coarse cells over the spans of the (up to) 4 fine lines below this coarse line.
      int begin = f.cells.x(), end = 0;
      for (int dk = 0; dk < 2 && 2 * K + dk < f.cells.z(); ++dk)
        for (int dj = 0; dj < 2 && 2 * J + dj < f.cells.y(); ++dj) {
          const std::size_t line =
              static_cast<std::size_t>(2 * J + dj + (2 * K + dk) * f.cells.y());
          if (f.spanBegin[line] >= f.spanEnd[line]) continue;
          begin = std::min(begin, f.spanBegin[line]);
          end = std::max(end, f.spanEnd[line]);
        }
      for (int I = begin / 2; I < (end + 1) / 2; ++I) {
        const std::size_t cc = c.index(I, J, K);
        // Fine children beyond the fine box are halo cells (all zero), so no bounds tests.
        const std::size_t first = f.index(2 * I, 2 * J, 2 * K);
        double diagSum = 0.0, internal = 0.0;
        for (int dk = 0; dk < 2; ++dk)
          for (int dj = 0; dj < 2; ++dj)
            for (int di = 0; di < 2; ++di) {
              const std::size_t fc = first + di + dj * f.sy + dk * f.sz;
              diagSum += f.diag[fc];
              if (di == 0) internal += f.off[0][fc];
              if (dj == 0) internal += f.off[1][fc];
              if (dk == 0) internal += f.off[2][fc];
            }
        const double diag = 0.5 * (diagSum + 2.0 * internal);
        if (!(diag > kVanishingDiagonal * diagSum)) continue;
        c.diag[cc] = static_cast<float>(diag);
        if (spanFirst < 0) spanFirst = I;
        spanLast = I;
        const std::array<int, 3> coarse = {I, J, K};
        for (int a = 0; a < 3; ++a) {
          if (coarse[a] + 1 >= nc[a]) continue;
          // The 4 children on the +a side of this cell, coupled to those of the next cell.
          const std::size_t base = first + strideOf(f, a);
          const std::size_t s1 = strideOf(f, (a + 1) % 3), s2 = strideOf(f, (a + 2) % 3);
          c.off[a][cc] = static_cast<float>(0.5 * (double(f.off[a][base]) + f.off[a][base + s1] +
                                                   f.off[a][base + s2] + f.off[a][base + s1 + s2]));
        }
      }
      if (spanLast >= 0) {
        const std::size_t line = static_cast<std::size_t>(J) + static_cast<std::size_t>(nc.y()) * K;
        c.spanBegin[line] = spanFirst;
        c.spanEnd[line] = spanLast + 1;
      }
    }
  });
  // A coupling towards a vanished pocket cell is 0 already (the pocket couples to nothing
  // outside itself), so the coarse matrix is consistent without a second pass.
  computePlaneCosts(c);
}

/// Weight sums of the trilinear prolongation from `c` to `f` restricted to the parents that are
/// unknowns: dividing by them makes the interpolation reproduce constants next to walls and the
/// free surface (where parents are missing), and restriction is its exact transpose because it
/// uses the same scaled weights.
void computeProlongationWeights(Level& f, const Level& c) {
  // Along each axis a fine cell has its own parent (weight 3/4) and the one on its side (1/4).
  // Per fine line the y and z parents are fixed, so the 8 parents lie on 4 coarse lines; all
  // weights and partial sums are multiples of 1/64, exact in any order.
  static constexpr std::array<double, 4> kLineWeights = {0.75 * 0.75, 0.25 * 0.75, 0.75 * 0.25,
                                                         0.25 * 0.25};
  const float* parentDiag = c.diag.data();
  forEachPlane(f, [&](int k) {
    const int K = k >> 1, Kside = K + ((k & 1) ? 1 : -1);
    for (int j = 0; j < f.cells.y(); ++j) {
      const std::size_t line = static_cast<std::size_t>(j + k * f.cells.y());
      const int J = j >> 1, Jside = J + ((j & 1) ? 1 : -1);
      const std::array<std::size_t, 4> parentLines = {
          c.index(0, J, K), c.index(0, Jside, K), c.index(0, J, Kside), c.index(0, Jside, Kside)};
      for (int i = f.spanBegin[line]; i < f.spanEnd[line]; ++i) {
        const std::size_t fc = f.index(i, j, k);
        if (!f.isUnknown(fc)) continue;
        const std::ptrdiff_t side = (i & 1) ? 1 : -1;
        double sum = 0.0;
        for (int l = 0; l < 4; ++l) {
          const float* d = parentDiag + parentLines[l] + (i >> 1);
          sum += kLineWeights[l] * ((d[0] > 0.0f ? 0.75 : 0.0) + (d[side] > 0.0f ? 0.25 : 0.0));
        }
        f.invWeight[fc] = sum > 0.0 ? static_cast<float>(1.0 / sum) : 0.0f;
      }
    }
  });
}

/// Red-black Gauss-Seidel update of the cells of one colour ((i + j + k) % 2 == colour) on plane
/// k: each update reads only cells of the other colour.
/// With zeroGuess the update acts as if x were 0 beforehand (the first sweep of a cycle), which
/// spares clearing x: every span cell of the colour is written from b alone.
void relaxPlane(Level& L, int k, int colour, bool zeroGuess) {
  const float* diag = L.diag.data();
  const float* ox = L.off[0].data();
  const float* oy = L.off[1].data();
  const float* oz = L.off[2].data();
  const float* b = L.b.data();
  float* x = L.x.data();
  const std::size_t sy = L.sy, sz = L.sz;
  for (int j = 0; j < L.cells.y(); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
    const int begin = L.spanBegin[line];
    const int i0 = begin + (((begin + j + k) ^ colour) & 1);
    const std::size_t row = L.index(0, j, k);
    for (int i = i0; i < L.spanEnd[line]; i += 2) {
      const std::size_t c = row + static_cast<std::size_t>(i);
      const float s = zeroGuess ? b[c]
                                : b[c] - ox[c - 1] * x[c - 1] - ox[c] * x[c + 1] -
                                      oy[c - sy] * x[c - sy] - oy[c] * x[c + sy] -
                                      oz[c - sz] * x[c - sz] - oz[c] * x[c + sz];
      // Gaps between unknowns in a span (diag 0) keep x = 0.
      x[c] = diag[c] > 0.0f ? s / diag[c] : 0.0f;
    }
  }
}

/// scaled = (b - A x) / (prolongation weight sum) on plane k, 0 off the unknowns (scaled must be
/// zero outside the spans already).
void residualPlane(const Level& L, int k, std::vector<float>& scaled) {
  const std::size_t sy = L.sy, sz = L.sz;
  const std::vector<float>& x = L.x;
  forEachSpanCellOfPlane(L, k, [&](std::size_t c) {
    const float r = L.b[c] - L.diag[c] * x[c] - L.off[0][c - 1] * x[c - 1] -
                    L.off[0][c] * x[c + 1] - L.off[1][c - sy] * x[c - sy] -
                    L.off[1][c] * x[c + sy] - L.off[2][c - sz] * x[c - sz] -
                    L.off[2][c] * x[c + sz];
    scaled[c] = r * L.invWeight[c];
  });
}

/// No extra stage in smooth().
struct NoStage {};

/// `sweeps` red-black sweeps, each red then black, or with `reverse` black then red (the adjoint,
/// so that pre- and post-smoothing together are symmetric); x = 0 beforehand when zeroGuess (x
/// itself is then never read). before(k) and after(k), unless NoStage, are per-plane passes run
/// ahead of the sweeps (writing plane k of x, as the prolongation does) and after them (reading
/// x on planes k - 1 .. k + 1, as the residual does). All of it is one pipelined pass over the
/// level's planes (PlanePipeline): the same values, in the same order per cell, as the plain
/// sequence of passes, on any number of threads.
template <class Before = NoStage, class After = NoStage>
void smooth(Level& level, int sweeps, bool reverse, bool zeroGuess, const Before& before = {},
            const After& after = {}) {
  constexpr int offset = std::is_same_v<Before, NoStage> ? 0 : 1;
  const int halfSweeps = 2 * sweeps;
  const int first = reverse ? 1 : 0;
  const int stages = offset + halfSweeps + (std::is_same_v<After, NoStage> ? 0 : 1);
  PlanePipeline::run(
      level.cells.z(), stages,
      [&](int stage, int k) {
        const int h = stage - offset;
        if (h >= 0 && h < halfSweeps) {
          relaxPlane(level, k, (first + h) & 1, zeroGuess && h == 0);
        } else if (h < 0) {
          if constexpr (offset == 1) before(k);
        } else {
          if constexpr (!std::is_same_v<After, NoStage>) after(k);
        }
      },
      level.planeCost.data());
}

/// c.b = P^T r: each coarse unknown gathers the 4x4x4 fine cells whose interpolation uses it.
void restrictResidual(const Level& f, const std::vector<float>& scaled, Level& c) {
  forEachSpanCell(c, [&](std::size_t cc) {
    if (!c.isUnknown(cc)) return;
    // Storage index -> logical coarse coordinates.
    const int I = static_cast<int>(cc % c.sy) - 1;
    const int J = static_cast<int>((cc / c.sy) % static_cast<std::size_t>(c.storage.y())) - 1;
    const int K = static_cast<int>(cc / c.sz) - 1;
    const std::size_t first = f.index(2 * I - 1, 2 * J - 1, 2 * K - 1);
    float sum = 0.0f;
    for (int dk = 0; dk < 4; ++dk)
      for (int dj = 0; dj < 4; ++dj) {
        const float* r = scaled.data() + first + dj * f.sy + dk * f.sz;
        const float line = kRestrictWeights[0] * r[0] + kRestrictWeights[1] * r[1] +
                           kRestrictWeights[2] * r[2] + kRestrictWeights[3] * r[3];
        sum += kRestrictWeights[dj] * kRestrictWeights[dk] * line;
      }
    c.b[cc] = sum;
  });
}

/// f.x += P c.x on plane k of f (trilinear from the 8 nearest coarse centres; missing parents
/// hold x = 0 and invWeight rescales the rest).
void prolongAddPlane(const Level& c, Level& f, int k) {
  for (int j = 0; j < f.cells.y(); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * f.cells.y());
    for (int i = f.spanBegin[line]; i < f.spanEnd[line]; ++i) {
      const std::size_t fc = f.index(i, j, k);
      if (f.invWeight[fc] == 0.0f) continue;
      const std::size_t own = c.index(i >> 1, j >> 1, k >> 1);
      const std::ptrdiff_t dx = (i & 1) ? 1 : -1;
      const std::ptrdiff_t dy = ((j & 1) ? 1 : -1) * static_cast<std::ptrdiff_t>(c.sy);
      const std::ptrdiff_t dz = ((k & 1) ? 1 : -1) * static_cast<std::ptrdiff_t>(c.sz);
      const float* x = c.x.data() + own;
      const float near = 0.75f * x[0] + 0.25f * x[dx];
      const float nearY = 0.75f * x[dy] + 0.25f * x[dy + dx];
      const float nearZ = 0.75f * x[dz] + 0.25f * x[dz + dx];
      const float farYZ = 0.75f * x[dz + dy] + 0.25f * x[dz + dy + dx];
      const float planeK = 0.75f * near + 0.25f * nearY;
      const float planeOther = 0.75f * nearZ + 0.25f * farYZ;
      f.x[fc] += f.invWeight[fc] * (0.75f * planeK + 0.25f * planeOther);
    }
  }
}

}  // namespace

void MultigridPreconditioner::build(const PoissonSystem& sys) {
  if (sys.unknownOfCell.size() != static_cast<std::size_t>(sys.cells.prod()))
    throw std::runtime_error("MultigridPreconditioner: the system's unknownOfCell has " +
                             std::to_string(sys.unknownOfCell.size()) + " entries for " +
                             std::to_string(sys.cells.prod()) + " cells");
  const std::size_t lines = static_cast<std::size_t>(sys.cells.y()) * sys.cells.z();
  if (sys.lineBegin.size() != lines || sys.lineEnd.size() != lines)
    throw std::runtime_error(
        "MultigridPreconditioner: the system has no spans of unknowns "
        "(lineBegin, lineEnd) for its " +
        std::to_string(lines) + " lines of cells");
  sys_ = &sys;
  if (levels_.empty()) levels_.resize(1);
  Level& fine = levels_.front();
  resetLevel(fine, sys.cells);
  resizeWithHeadroom(rowStorage_, sys.size());
  // Over the system's spans of unknowns, line by line: storage and cell indices both advance by
  // 1 along x.
  const int nx = sys.cells.x(), ny = sys.cells.y();
  forEachPlane(fine, [&](int k) {
    for (int j = 0; j < ny; ++j) {
      const std::size_t line = static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k;
      const std::size_t cellRow =
          static_cast<std::size_t>(nx) * (j + static_cast<std::size_t>(ny) * k);
      const std::size_t storageRow = fine.index(0, j, k);
      for (int i = sys.lineBegin[line]; i < sys.lineEnd[line]; ++i) {
        const std::int32_t r = sys.unknownOfCell[cellRow + i];
        if (r < 0) continue;
        const std::size_t c = storageRow + i;
        rowStorage_[r] = c;
        fine.diag[c] = static_cast<float>(sys.diag[r]);
        for (int a = 0; a < 3; ++a)
          fine.off[a][c] = static_cast<float>(sys.off(a)[r]);
      }
    }
  });
  // An unknown's diagonal is positive (it has an open face), so the system's spans are the
  // fine level's.
  fine.spanBegin = sys.lineBegin;
  fine.spanEnd = sys.lineEnd;
  computePlaneCosts(fine);
  levelCount_ = 1;
  while (levels_[levelCount_ - 1].cells.maxCoeff() > kCoarsestCells) {
    if (levels_.size() == static_cast<std::size_t>(levelCount_)) levels_.emplace_back();
    coarsen(levels_[levelCount_ - 1], levels_[levelCount_]);
    computeProlongationWeights(levels_[levelCount_ - 1], levels_[levelCount_]);
    ++levelCount_;
  }
  // Every level clears what it writes to the scratch (see cycle()), so it stays zero.
  if (scaledResidual_.size() != levels_.front().diag.size())
    scaledResidual_.assign(levels_.front().diag.size(), 0.0f);
}

void MultigridPreconditioner::cycle(int l) {
  // Each level starts from x = 0 (the cycle is a linear map of b). Cells outside the spans stay
  // 0 from the build; the first half sweep writes every span cell of its colour from b alone.
  Level& L = levels_[l];
  if (l + 1 == levelCount_) {
    smooth(L, kCoarsestSweeps, false, true);
    smooth(L, kCoarsestSweeps, true, false);
    return;
  }
  // One scratch serves every level (each uses it only between its residual and restriction);
  // restriction reads cells off the spans too, so each level clears what it wrote before the
  // next level uses it.
  std::vector<float>& scaled = scaledResidual_;
  smooth(L, kSmoothingSweeps, false, true, NoStage{}, [&](int k) { residualPlane(L, k, scaled); });
  Level& C = levels_[l + 1];
  restrictResidual(L, scaled, C);
  forEachSpanCell(L, [&](std::size_t c) { scaled[c] = 0.0f; });
  cycle(l + 1);
  smooth(L, kSmoothingSweeps, true, false, [&](int k) { prolongAddPlane(C, L, k); });
}

void MultigridPreconditioner::apply(const std::vector<double>& r, std::vector<double>& z) {
  if (!sys_) throw std::runtime_error("MultigridPreconditioner::apply before build");
  const std::size_t n = sys_->size();
  if (r.size() != n)
    throw std::runtime_error("MultigridPreconditioner::apply: r has " + std::to_string(r.size()) +
                             " entries, the system " + std::to_string(n));
  // On a floating component M^-1 is applied between two projections onto the zero-mean vectors
  // (Q M^-1 Q), which keeps it symmetric and keeps CG off the null vector.
  const std::vector<double>* in = &r;
  if (sys_->floatingComponentCount > 0) {
    copyWithHeadroom(projected_, r);
    sys_->removeFloatingMeans(projected_);
    in = &projected_;
  }
  // The cycle runs in float, whose range (1e-38 .. 3e38) the residual of a tight solve or of a
  // system in unusual units can leave. M^-1 is linear, so it is applied to r scaled by the power
  // of two that brings max |r| into [0.5, 1), and z is scaled back: power-of-two scaling is
  // exact, so the result is the unscaled one wherever float could have held it.
  const double largest = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, n, 4096), 0.0,
      [&](const tbb::blocked_range<std::size_t>& range, double m) {
        for (std::size_t i = range.begin(); i < range.end(); ++i)
          m = std::max(m, std::fabs((*in)[i]));
        return m;
      },
      [](double a, double b) { return std::max(a, b); });
  int exponent = 0;
  if (largest > 0.0 && std::isfinite(largest)) std::frexp(largest, &exponent);
  const double down = std::ldexp(1.0, -exponent), up = std::ldexp(1.0, exponent);
  Level& fine = levels_.front();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i < range.end(); ++i)
                        fine.b[rowStorage_[i]] = static_cast<float>((*in)[i] * down);
                    });
  cycle(0);
  resizeWithHeadroom(z, n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i < range.end(); ++i)
                        z[i] = fine.x[rowStorage_[i]] * up;
                    });
  if (sys_->floatingComponentCount > 0) sys_->removeFloatingMeans(z);
}

}  // namespace nbflip
