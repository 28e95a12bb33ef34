#include "solver/pressure/Multigrid.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/ParallelLoops.h"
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

/// Levels up to this many cells run every pass on the calling thread. A coarse level's pass is a
/// few microseconds of work, about what a parallel loop costs to start and join, and a V-cycle
/// runs some 70 of them (basin_dam 64^3 on 2 threads: the pressure phase took 12.3-12.5 ms per
/// substep with them in parallel, 11.8 with them here, against 16.0 on 1 thread).
constexpr std::int64_t kOneThreadLevelCells = 32 * 32 * 32;

bool runsOnOneThread(const Level& level) {
  return std::int64_t{level.cells.x()} * level.cells.y() * level.cells.z() <= kOneThreadLevelCells;
}

template <class F>
void forEachPlane(const Level& level, const F& f) {
  if (runsOnOneThread(level)) {
    for (int k = 0; k < level.cells.z(); ++k)
      f(k);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<int>(0, level.cells.z()),
                    [&](const tbb::blocked_range<int>& r) {
                      for (int k = r.begin(); k < r.end(); ++k)
                        f(k);
                    });
}

/// The cells of one colour on a line within [begin, end) of i: the first one's i and index and
/// how many (consecutive in the colour's block).
struct ColourRun {
  int firstI = 0;
  int count = 0;
  std::size_t first = 0;
};

ColourRun colourRun(const Level& L, int colour, int j, int k, int begin, int end) {
  ColourRun run;
  run.firstI = begin + (((begin + j + k) ^ colour) & 1);
  run.count = run.firstI < end ? (end - run.firstI + 1) / 2 : 0;
  run.first = L.lineStart(colour, j, k) + static_cast<std::size_t>((run.firstI + 1) >> 1);
  return run;
}

/// Calls f(first, count) for the runs of span cells (unknowns and the gaps between them) of
/// both colours on plane k.
template <class F>
void forEachSpanRunOfPlane(const Level& L, int k, const F& f) {
  for (int j = L.firstLine(k); j < L.endLine(k); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
    for (int colour = 0; colour < 2; ++colour) {
      const ColourRun run = colourRun(L, colour, j, k, L.spanBegin[line], L.spanEnd[line]);
      if (run.count > 0) f(run.first, static_cast<std::size_t>(run.count));
    }
  }
}

/// Sets the span cells of every plane of `v` (laid out as L's arrays) to 0.
void clearSpans(const Level& L, std::vector<float>& v) {
  forEachPlane(L, [&](int k) {
    forEachSpanRunOfPlane(L, k, [&](std::size_t first, std::size_t count) {
      std::fill(v.begin() + first, v.begin() + first + count, 0.0f);
    });
  });
}

/// Sizes `L` for `cells` with every coefficient and vector zero, reusing its memory. Everything a
/// build and the cycles write lies on the spans of unknowns (gaps included), so when `L` already
/// has this shape only the previous spans are cleared: the liquid usually fills a fraction of
/// the box, and clearing all of it was most of the setup's time.
void resetLevel(Level& L, const Vec3i& cells) {
  const std::size_t lines = static_cast<std::size_t>(cells.y()) * cells.z();
  if (L.cells == cells && L.spanBegin.size() == lines && L.spanEnd.size() == lines &&
      L.planeLineEnd.size() == static_cast<std::size_t>(cells.z())) {
    // One pass over the old spans for all arrays: most of the setup's time is memory traffic.
    forEachPlane(L, [&](int k) {
      // The runs are short (half a line): one loop storing to every array beats a fill call
      // per array and run.
      forEachSpanRunOfPlane(L, k, [&](std::size_t first, std::size_t count) {
        float* __restrict diag = L.diag.data() + first;
        float* __restrict ox = L.off[0].data() + first;
        float* __restrict oy = L.off[1].data() + first;
        float* __restrict oz = L.off[2].data() + first;
        float* __restrict invWeight = L.invWeight.data() + first;
        float* __restrict x = L.x.data() + first;
        float* __restrict b = L.b.data() + first;
        for (std::size_t t = 0; t < count; ++t)
          diag[t] = ox[t] = oy[t] = oz[t] = invWeight[t] = x[t] = b[t] = 0.0f;
      });
      for (int j = L.firstLine(k); j < L.endLine(k); ++j) {
        const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
        if (L.spanBegin[line] >= L.spanEnd[line]) continue;
        const auto first = L.plainX.begin() + L.plainIndex(L.spanBegin[line], j, k);
        std::fill(first, first + (L.spanEnd[line] - L.spanBegin[line]), 0.0f);
      }
    });
    return;
  }
  L.cells = cells;
  // Storage i runs over -1 .. cells.x + 1 (the halo), at (i + 1) / 2 in its colour's row.
  L.sy = static_cast<std::size_t>(cells.x() / 2 + 2);
  L.sz = L.sy * static_cast<std::size_t>(cells.y() + 3);
  L.half = L.sz * static_cast<std::size_t>(cells.z() + 3);
  const std::size_t n = 2 * L.half;
  L.diag.assign(n, 0.0f);
  for (std::vector<float>& o : L.off)
    o.assign(n, 0.0f);
  L.invWeight.assign(n, 0.0f);
  L.x.assign(n, 0.0f);
  L.b.assign(n, 0.0f);
  L.plainSy = static_cast<std::size_t>(cells.x() + 3);
  L.plainSz = L.plainSy * static_cast<std::size_t>(cells.y() + 3);
  L.plainX.assign(L.plainSz * static_cast<std::size_t>(cells.z() + 3), 0.0f);
}

/// Per z-plane, the span cells of its lines (the smoothing's work there) and the range of its
/// lines with a span (all that the per-plane passes visit).
void computePlaneExtents(Level& L) {
  const std::size_t planes = static_cast<std::size_t>(L.cells.z());
  L.planeCost.assign(planes, 0);
  L.planeLineBegin.assign(planes, 0);
  L.planeLineEnd.assign(planes, 0);
  forEachPlane(L, [&](int k) {
    std::uint32_t cost = 0;
    int first = -1, last = -1;
    for (int j = 0; j < L.cells.y(); ++j) {
      const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
      if (L.spanBegin[line] >= L.spanEnd[line]) continue;
      cost += static_cast<std::uint32_t>(L.spanEnd[line] - L.spanBegin[line]);
      if (first < 0) first = j;
      last = j;
    }
    const std::size_t plane = static_cast<std::size_t>(k);
    L.planeCost[plane] = cost;
    L.planeLineBegin[plane] = std::max(first, 0);
    L.planeLineEnd[plane] = last + 1;
  });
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
    // Coarse lines over the fine planes' lines with spans.
    int firstJ = nc.y(), endJ = 0;
    for (int dk = 0; dk < 2 && 2 * K + dk < f.cells.z(); ++dk) {
      if (f.firstLine(2 * K + dk) >= f.endLine(2 * K + dk)) continue;
      firstJ = std::min(firstJ, f.firstLine(2 * K + dk) / 2);
      endJ = std::max(endJ, (f.endLine(2 * K + dk) + 1) / 2);
    }
    for (int J = firstJ; J < endJ; ++J) {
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
      const std::array<Level::Line, 4> childLines = {f.line(2 * J, 2 * K), f.line(2 * J + 1, 2 * K),
                                                     f.line(2 * J, 2 * K + 1),
                                                     f.line(2 * J + 1, 2 * K + 1)};
      const Level::Line coarseLine = c.line(J, K);
      for (int I = begin / 2; I < (end + 1) / 2; ++I) {
        const std::size_t cc = coarseLine.at(I);
        // Fine children beyond the fine box are halo cells (all zero), so no bounds tests.
        const auto child = [&](int di, int dj, int dk) {
          // Line.at(2I + di), with the parity and halving of 2I + di done by hand.
          return childLines[static_cast<std::size_t>(dj + 2 * dk)].start[di] +
                 static_cast<std::size_t>(I + di);
        };
        double diagSum = 0.0, internal = 0.0;
        for (int dk = 0; dk < 2; ++dk)
          for (int dj = 0; dj < 2; ++dj)
            for (int di = 0; di < 2; ++di) {
              const std::size_t fc = child(di, dj, dk);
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
          const auto onSide = [&](int d1, int d2) {
            std::array<int, 3> d{};
            d[a] = 1;
            d[(a + 1) % 3] = d1;
            d[(a + 2) % 3] = d2;
            return double(f.off[a][child(d[0], d[1], d[2])]);
          };
          c.off[a][cc] =
              static_cast<float>(0.5 * (onSide(0, 0) + onSide(1, 0) + onSide(0, 1) + onSide(1, 1)));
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
  computePlaneExtents(c);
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
  forEachPlane(f, [&](int k) {
    const int K = k >> 1, Kside = K + ((k & 1) ? 1 : -1);
    for (int j = f.firstLine(k); j < f.endLine(k); ++j) {
      const std::size_t line = static_cast<std::size_t>(j + k * f.cells.y());
      const int J = j >> 1, Jside = J + ((j & 1) ? 1 : -1);
      const std::array<Level::Line, 4> parentLines = {c.line(J, K), c.line(Jside, K),
                                                      c.line(J, Kside), c.line(Jside, Kside)};
      const Level::Line fineLine = f.line(j, k);
      for (int i = f.spanBegin[line]; i < f.spanEnd[line]; ++i) {
        const std::size_t fc = fineLine.at(i);
        if (!f.isUnknown(fc)) continue;
        const int I = i >> 1, Iside = I + ((i & 1) ? 1 : -1);
        double sum = 0.0;
        for (int l = 0; l < 4; ++l) {
          const bool own = c.isUnknown(parentLines[l].at(I));
          const bool side = c.isUnknown(parentLines[l].at(Iside));
          sum += kLineWeights[l] * ((own ? 0.75 : 0.0) + (side ? 0.25 : 0.0));
        }
        f.invWeight[fc] = sum > 0.0 ? static_cast<float>(1.0 / sum) : 0.0f;
      }
    }
  });
}

/// The arrays of a level at one run of cells of a colour, `own` its first cell and `other` the
/// same place in the other colour's block. The cell at run position t has its x neighbours at
/// t + west and t + west + 1 of the other block (west = 0 if its storage i, i + 1, is odd,
/// else -1), its y and z neighbours at t -/+ sy and t -/+ sz there. The loops copy these into
/// restrict-qualified locals: through members (or arrays of pointers) GCC does not vectorise.
struct RunStencil {
  const float* diag;
  const float* b;
  const float* xOwn;
  const float* invWeight;
  const float *oxOwn, *oyOwn, *ozOwn;
  const float *oxOther, *oyOther, *ozOther;
  const float* xOther;
  std::ptrdiff_t west, sy, sz;

  RunStencil(const Level& L, int colour, std::size_t own, int firstI)
      : diag(L.diag.data() + own),
        b(L.b.data() + own),
        xOwn(L.x.data() + own),
        invWeight(L.invWeight.data() + own),
        oxOwn(L.off[0].data() + own),
        oyOwn(L.off[1].data() + own),
        ozOwn(L.off[2].data() + own),
        west(((firstI + 1) & 1) - 1),
        sy(static_cast<std::ptrdiff_t>(L.sy)),
        sz(static_cast<std::ptrdiff_t>(L.sz)) {
    const std::size_t other = colour == 0 ? own + L.half : own - L.half;
    oxOther = L.off[0].data() + other;
    oyOther = L.off[1].data() + other;
    ozOther = L.off[2].data() + other;
    xOther = L.x.data() + other;
  }
};

/// What a loop over a run computes (see runKernel).
enum class RunPass { RelaxFromZero, Relax, ScaledResidual };

/// One pass over a run of `count` cells of one colour, into out:
/// - Relax: x = (b - off-diagonal part of A x) / diag, the red-black update;
/// - RelaxFromZero: x = b / diag, the same as if x were 0 beforehand;
/// - ScaledResidual: (b - A x) * invWeight, the diagonal term first.
/// Terms in the plain layout's order. Gaps between unknowns (diag 0, b 0, couplings 0) relax to
/// +0: their numerator is +0, and the divisor max(diag, FLT_MIN), equal to diag at any unknown,
/// keeps the loop free of branches (a select on the quotient does not vectorise).
/// In the relax passes `out` is the run's own x, which they never read through s.xOwn.
template <RunPass Pass>
void runKernel(const RunStencil& s, float* __restrict out, std::ptrdiff_t count) {
  const float* __restrict b = s.b;
  const float* __restrict diag = s.diag;
  const float* __restrict x = s.xOwn;
  const float* __restrict invWeight = s.invWeight;
  const float* __restrict ox = s.oxOwn;
  const float* __restrict oy = s.oyOwn;
  const float* __restrict oz = s.ozOwn;
  const float* __restrict oxo = s.oxOther;
  const float* __restrict oyo = s.oyOther;
  const float* __restrict ozo = s.ozOther;
  const float* __restrict xo = s.xOther;
  const std::ptrdiff_t w = s.west, sy = s.sy, sz = s.sz;
  for (std::ptrdiff_t t = 0; t < count; ++t) {
    if constexpr (Pass == RunPass::RelaxFromZero) {
      out[t] = b[t] / std::max(diag[t], std::numeric_limits<float>::min());
    } else {
      const float ownTerm = Pass == RunPass::ScaledResidual ? b[t] - diag[t] * x[t] : b[t];
      const float r = ownTerm - oxo[t + w] * xo[t + w] - ox[t] * xo[t + w + 1] -
                      oyo[t - sy] * xo[t - sy] - oy[t] * xo[t + sy] - ozo[t - sz] * xo[t - sz] -
                      oz[t] * xo[t + sz];
      if constexpr (Pass == RunPass::Relax) {
        out[t] = r / std::max(diag[t], std::numeric_limits<float>::min());
      } else {
        out[t] = r * invWeight[t];
      }
    }
  }
}

/// Red-black Gauss-Seidel update of the cells of one colour ((i + j + k) % 2 == colour) on plane
/// k: each update reads only cells of the other colour.
/// With zeroGuess the update acts as if x were 0 beforehand (the first sweep of a cycle), which
/// spares clearing x: every span cell of the colour is written from b alone.
void relaxPlane(Level& L, int k, int colour, bool zeroGuess) {
  for (int j = L.firstLine(k); j < L.endLine(k); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
    const ColourRun run = colourRun(L, colour, j, k, L.spanBegin[line], L.spanEnd[line]);
    if (run.count == 0) continue;
    const RunStencil stencil(L, colour, run.first, run.firstI);
    float* x = L.x.data() + run.first;
    if (zeroGuess) {
      runKernel<RunPass::RelaxFromZero>(stencil, x, run.count);
    } else {
      runKernel<RunPass::Relax>(stencil, x, run.count);
    }
  }
}

/// scaled = (b - A x) / (prolongation weight sum) on plane k, 0 off the unknowns (scaled must be
/// zero outside the spans already).
void residualPlane(const Level& L, int k, std::vector<float>& scaled) {
  for (int j = L.firstLine(k); j < L.endLine(k); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
    for (int colour = 0; colour < 2; ++colour) {
      const ColourRun run = colourRun(L, colour, j, k, L.spanBegin[line], L.spanEnd[line]);
      if (run.count == 0) continue;
      runKernel<RunPass::ScaledResidual>(RunStencil(L, colour, run.first, run.firstI),
                                         scaled.data() + run.first, run.count);
    }
  }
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
      level.planeCost.data(), runsOnOneThread(level) ? 1 : availableThreads());
}

/// Coarse cells restricted per pass of restrictResidual's inner loop (its line buffer).
constexpr int kRestrictChunk = 64;

/// out[t] += weight * (the restriction's x-stencil over one fine line at coarse cell t), t in
/// [0, count): r holds the line's fine cells 2I - 1 and 2I + 1, s the cells 2I and 2I + 2, at
/// r[t], r[t + 1], s[t], s[t + 1]. A function of its own, so that the pointers are restrict
/// parameters of a call that is not inlined: inside restrictResidual's loop nest, taken from its
/// arrays of line pointers, GCC 12 found their evolution "not affine" and left the loop scalar.
[[gnu::noinline]] void accumulateRestrictedLine(const float* __restrict r,
                                                const float* __restrict s, float weight,
                                                float* __restrict out, int count) {
  for (int t = 0; t < count; ++t) {
    const float sumOfLine = kRestrictWeights[0] * r[t] + kRestrictWeights[1] * s[t] +
                            kRestrictWeights[2] * r[t + 1] + kRestrictWeights[3] * s[t + 1];
    out[t] += weight * sumOfLine;
  }
}

/// c.b = P^T r: each coarse unknown gathers the 4x4x4 fine cells whose interpolation uses it.
void restrictResidual(const Level& f, const std::vector<float>& scaled, Level& c) {
  forEachPlane(c, [&](int K) {
    for (int J = c.firstLine(K); J < c.endLine(K); ++J) {
      const std::size_t line = static_cast<std::size_t>(J + K * c.cells.y());
      // The 4x4 fine lines under this coarse line: on each, fine cells 2I - 1 .. 2I + 2
      // alternate colours, starting with colour (1 + j + k) % 2 whatever I, two at each of the
      // colour rows' places I and I + 1.
      std::array<const float*, 16> first{}, second{};
      for (int d = 0; d < 16; ++d) {
        const int j = 2 * J - 1 + d % 4, k = 2 * K - 1 + d / 4;
        const int colour = (1 + j + k) & 1;
        first[d] = scaled.data() + f.lineStart(colour, j, k);
        second[d] = scaled.data() + f.lineStart(colour ^ 1, j, k);
      }
      const Level::Line coarseLine = c.line(J, K);
      // A chunk of consecutive I at a time, fine line by fine line: every fine line's values
      // are then unit-stride in I and the loop vectorises; each sum still adds the 16 lines in
      // the order dk, dj (the coarse cells' colour blocks are written afterwards).
      for (int I0 = c.spanBegin[line]; I0 < c.spanEnd[line]; I0 += kRestrictChunk) {
        const int count = std::min(kRestrictChunk, c.spanEnd[line] - I0);
        std::array<float, kRestrictChunk> sum{};
        for (int dk = 0; dk < 4; ++dk)
          for (int dj = 0; dj < 4; ++dj)
            accumulateRestrictedLine(first[dj + 4 * dk] + I0, second[dj + 4 * dk] + I0,
                                     kRestrictWeights[dj] * kRestrictWeights[dk], sum.data(),
                                     count);
        for (int t = 0; t < count; ++t) {
          const std::size_t cc = coarseLine.at(I0 + t);
          if (c.isUnknown(cc)) c.b[cc] = sum[static_cast<std::size_t>(t)];
        }
      }
    }
  });
}

/// L.plainX = L.x on the spans (the rest of plainX stays 0).
void copyToPlain(Level& L) {
  forEachPlane(L, [&](int k) {
    for (int j = L.firstLine(k); j < L.endLine(k); ++j) {
      const std::size_t line = static_cast<std::size_t>(j + k * L.cells.y());
      const Level::Line storage = L.line(j, k);
      float* plain = L.plainX.data() + L.plainIndex(0, j, k);
      for (int i = L.spanBegin[line]; i < L.spanEnd[line]; ++i)
        plain[i] = L.x[storage.at(i)];
    }
  });
}

/// f.x += P c.x on plane k of f (trilinear from the 8 nearest coarse centres; missing parents
/// hold x = 0 and invWeight rescales the rest, so cells off the unknowns add 0), from c.plainX.
/// Along a run of fine cells of one colour, i steps by 2: the own parent I = i / 2 steps by 1
/// and the side parent is I + 1 (odd i) or I - 1 (even i) throughout.
void prolongAddPlane(const Level& c, Level& f, int k) {
  const int K = k >> 1, Kside = K + ((k & 1) ? 1 : -1);
  for (int j = f.firstLine(k); j < f.endLine(k); ++j) {
    const std::size_t line = static_cast<std::size_t>(j + k * f.cells.y());
    const int J = j >> 1, Jside = J + ((j & 1) ? 1 : -1);
    for (int colour = 0; colour < 2; ++colour) {
      const ColourRun run = colourRun(f, colour, j, k, f.spanBegin[line], f.spanEnd[line]);
      if (run.count == 0) continue;
      const int I = run.firstI >> 1;
      const std::ptrdiff_t side = (run.firstI & 1) ? 1 : -1;
      const float* __restrict own = c.plainX.data() + c.plainIndex(I, J, K);
      const float* __restrict y = c.plainX.data() + c.plainIndex(I, Jside, K);
      const float* __restrict z = c.plainX.data() + c.plainIndex(I, J, Kside);
      const float* __restrict yz = c.plainX.data() + c.plainIndex(I, Jside, Kside);
      const float* __restrict invWeight = f.invWeight.data() + run.first;
      float* __restrict x = f.x.data() + run.first;
      for (std::ptrdiff_t t = 0; t < run.count; ++t) {
        const float near = 0.75f * own[t] + 0.25f * own[t + side];
        const float nearY = 0.75f * y[t] + 0.25f * y[t + side];
        const float nearZ = 0.75f * z[t] + 0.25f * z[t + side];
        const float farYZ = 0.75f * yz[t] + 0.25f * yz[t + side];
        const float planeK = 0.75f * near + 0.25f * nearY;
        const float planeOther = 0.75f * nearZ + 0.25f * farYZ;
        x[t] += invWeight[t] * (0.75f * planeK + 0.25f * planeOther);
      }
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
      const Level::Line storageLine = fine.line(j, k);
      for (int i = sys.lineBegin[line]; i < sys.lineEnd[line]; ++i) {
        const std::int32_t r = sys.unknownOfCell[cellRow + i];
        if (r < 0) continue;
        const std::size_t c = storageLine.at(i);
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
  computePlaneExtents(fine);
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
  clearSpans(L, scaled);
  cycle(l + 1);
  copyToPlain(C);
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
        // Four running maxima: a single one is a chain of dependent max instructions (GCC does
        // not reorder the reduction itself). The largest value is the same.
        const double* v = in->data();
        std::array<double, 4> lane = {m, m, m, m};
        std::size_t i = range.begin();
        for (; i + 4 <= range.end(); i += 4)
          for (int l = 0; l < 4; ++l)
            lane[l] = std::max(lane[l], std::fabs(v[i + l]));
        for (; i < range.end(); ++i)
          lane[0] = std::max(lane[0], std::fabs(v[i]));
        return std::max(std::max(lane[0], lane[1]), std::max(lane[2], lane[3]));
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
