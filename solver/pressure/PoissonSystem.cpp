#include "solver/pressure/PoissonSystem.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/ActiveTiles.h"
#include "solver/grid/BufferGrowth.h"
#include "solver/pressure/PressureStencil.h"

namespace nbflip {
namespace {

std::string dimsText(const Vec3i& d) {
  return std::to_string(d.x()) + "x" + std::to_string(d.y()) + "x" + std::to_string(d.z());
}

void requireDims(const char* what, const Vec3i& got, const Vec3i& want) {
  if (got != want)
    throw std::runtime_error(std::string("pressure projection: ") + what + " has " + dimsText(got) +
                             " samples, expected " + dimsText(want) +
                             " for the liquid level set's grid");
}

/// The samples one row of cells (fixed j, k; i along x) reads, with its neighbours' rows and the
/// rows of its faces found once per row, and the domain walls resolved per row: the assembly's
/// inner loops then run along x over contiguous memory with no index arithmetic.
class CellRow {
 public:
  CellRow(const MacGrid& velocity, const PressureInput& in, int j, int k)
      : nx_(in.liquidPhi.dims().x()) {
    const Vec3i n = in.liquidPhi.dims();
    const std::array<int, 3> at = {0, j, k};
    phi_ = &in.liquidPhi(0, j, k);
    for (int a = 0; a < 3; ++a)
      for (int side = 0; side < 2; ++side) {
        // The face on `side` of the row's cells along a, and the neighbour cell beyond it.
        Vec3i face(0, j, k), nb(0, j, k);
        face[a] += side;
        nb[a] += side ? 1 : -1;
        open_[a][side] = &in.faceOpen[a](face.x(), face.y(), face.z());
        u_[a][side] = &velocity[a](face.x(), face.y(), face.z());
        us_[a][side] = &in.solidVelocity[a](face.x(), face.y(), face.z());
        // Along x the wall face and the missing neighbour are the row's ends only (see below).
        const bool beyond = a > 0 && (side ? at[a] + 1 >= n[a] : at[a] == 0);
        nbPhi_[a][side] = a == 0 || beyond ? nullptr : &in.liquidPhi(nb.x(), nb.y(), nb.z());
        wall_[a][side] = in.boundary[2 * a + side] == Boundary::Wall &&
                         (a == 0 || (side ? at[a] + 1 == n[a] : at[a] == 0));
      }
  }

  int size() const { return nx_; }
  double phi(int i) const { return phi_[i]; }
  /// Open fraction of cell i's face on `side` along a, forced to 0 on wall sides (a wall has no
  /// open area, whatever the caller's weights say).
  double open(int a, int side, int i) const {
    const bool rowEnd = a > 0 || i == (side ? nx_ - 1 : 0);
    return wall_[a][side] && rowEnd ? 0.0 : double(open_[a][side][i]);
  }
  /// Whether the neighbour beyond that face is a cell of the grid.
  bool neighbourInside(int a, int side, int i) const {
    return a == 0 ? (side ? i + 1 < nx_ : i > 0) : nbPhi_[a][side] != nullptr;
  }
  /// Its liquid level set (neighbourInside must hold).
  double neighbourPhi(int a, int side, int i) const {
    return a == 0 ? phi_[i + (side ? 1 : -1)] : nbPhi_[a][side][i];
  }

  /// The rows behind these, indexed by cell i, for a loop over a stretch of the row: the face on
  /// `side` along a (open fraction, velocity, solid velocity), the neighbours' level set
  /// (nullptr along x, where it is phi() shifted by one, and beyond the grid's sides) and whether
  /// the face is a wall (along x: only at the row's end on that side).
  const float* phiRow() const { return phi_; }
  const float* openRow(int a, int side) const { return open_[a][side]; }
  const float* velocityRow(int a, int side) const { return u_[a][side]; }
  const float* solidVelocityRow(int a, int side) const { return us_[a][side]; }
  const float* neighbourPhiRow(int a, int side) const { return nbPhi_[a][side]; }
  bool wall(int a, int side) const { return wall_[a][side]; }

 private:
  int nx_;
  const float* phi_;
  const float* nbPhi_[3][2];
  const float* open_[3][2];
  const float* u_[3][2];
  const float* us_[3][2];
  bool wall_[3][2];
};

/// Calls f(j, k) for every row of cells, z-planes in parallel.
template <class F>
void forEachRowInParallel(const Vec3i& n, const F& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < n.y(); ++j)
        f(j, k);
  });
}

/// Cells of a row whose coefficients are computed together (the assembly's line buffers).
constexpr int kAssemblyChunk = 64;

/// The sums one cell's row of A and b gathers over its six faces, for a chunk of a row of cells.
struct ChunkSums {
  std::array<double, kAssemblyChunk> diag, netFlux;
  std::array<std::array<double, kAssemblyChunk>, 3> off;  ///< to the neighbour above, per axis
  std::array<unsigned char, kAssemblyChunk> dirichlet;
};

/// Adds one face of each of `count` cells to their sums (diag, netFlux, dirichlet, and with
/// Upper the coupling above), face t of cell t: its volume flux density w u + (1 - w) u_solid
/// with the side's sign (liquid velocity on the open part, the solid's on the covered part: paper
/// Algorithm 2 `Usolid`, fractional per Batty, Bertails, Bridson 2007); where it is open towards
/// a liquid neighbour, its coefficient c = w scale on the diagonal and, on the high side, -c as
/// the coupling; where it is open towards anything else (no neighbour in the grid, or one not
/// liquid), only the mark that makes the row a Dirichlet one, whose diagonal dirichletDiagonal()
/// sums again with the ghost-fluid terms. Any other face adds +0 to the diagonal, which leaves it
/// as it was. Branch-free, and built with -fno-trapping-math (solver/CMakeLists.txt), so that the
/// loop vectorises: per cell the per-face branches cost most of the assembly. The same arithmetic
/// as the per-face path, face after face in the same order.
template <bool HasNeighbour, bool Upper>
[[gnu::noinline]] void addFaceTerms(const float* __restrict open, const float* __restrict u,
                                    const float* __restrict us,
                                    const float* __restrict neighbourPhi, double sign, double scale,
                                    double* __restrict diag, double* __restrict netFlux,
                                    double* __restrict off, unsigned char* __restrict dirichlet,
                                    int count) {
  for (int t = 0; t < count; ++t) {
    const double w = open[t];
    netFlux[t] += sign * (w * u[t] + (1.0 - w) * us[t]);
    const double c = w * scale;
    const bool isOpen = w > 0.0;
    bool liquidNeighbour = false;
    if constexpr (HasNeighbour) liquidNeighbour = neighbourPhi[t] < 0.0;
    // A ghost-fluid face's term (a division) is left to the caller, which sums the diagonal of
    // such a row again in full: a division per face and lane cost more than the branches saved.
    diag[t] += isOpen & liquidNeighbour ? c : 0.0;
    if constexpr (Upper) off[t] = isOpen & liquidNeighbour ? -c : 0.0;
    dirichlet[t] |= static_cast<unsigned char>(isOpen & !liquidNeighbour);
  }
}

/// The diagonal of a Dirichlet row (cell i of `row`), face by face as the general path sums it:
/// c towards a liquid neighbour, c / theta (ghost fluid) towards any other.
double dirichletDiagonal(const CellRow& row, int i, double scale) {
  double diag = 0.0;
  for (int a = 0; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      const double open = row.open(a, side, i);
      if (open <= 0.0) continue;
      const double c = open * scale;
      const bool inside = row.neighbourInside(a, side, i);
      if (inside && row.neighbourPhi(a, side, i) < 0.0) {
        diag += c;
      } else {
        diag += c / (inside ? PressureStencil::interfaceFraction(row.phi(i),
                                                                 row.neighbourPhi(a, side, i))
                            : PressureStencil::kOpenSideTheta);
      }
    }
  return diag;
}

/// The sums of cells [c0, c1) of `row` into `sums` (index i - c0), every face in the order of
/// the general path: axes x, y, z, each its low then its high side.
void chunkSums(const CellRow& row, int c0, int c1, double scale, ChunkSums& sums) {
  static constexpr std::array<float, kAssemblyChunk> kClosed{};  // a wall's open fractions
  const int count = c1 - c0, nx = row.size();
  std::fill(sums.diag.begin(), sums.diag.begin() + count, 0.0);
  std::fill(sums.netFlux.begin(), sums.netFlux.begin() + count, 0.0);
  std::fill(sums.dirichlet.begin(), sums.dirichlet.begin() + count, 0);
  // Face rows from cell `from` on, a wall's open fractions 0, into the sums at `from - c0`.
  const auto add = [&](int a, int side, int from, int to, const float* neighbourPhi, bool wall) {
    if (from >= to) return;
    const int t = from - c0;
    const float* open = wall ? kClosed.data() : row.openRow(a, side) + from;
    const float* u = row.velocityRow(a, side) + from;
    const float* us = row.solidVelocityRow(a, side) + from;
    double* off = sums.off[static_cast<std::size_t>(a)].data() + t;
    const double sign = side ? 1.0 : -1.0;
    const auto run = [&](auto hasNeighbour, auto upper) {
      addFaceTerms<decltype(hasNeighbour)::value, decltype(upper)::value>(
          open, u, us, neighbourPhi, sign, scale, sums.diag.data() + t, sums.netFlux.data() + t,
          off, sums.dirichlet.data() + t, to - from);
    };
    using Yes = std::true_type;
    using No = std::false_type;
    if (neighbourPhi) {
      side ? run(Yes{}, Yes{}) : run(Yes{}, No{});
    } else {
      side ? run(No{}, Yes{}) : run(No{}, No{});
    }
  };
  // Along x the neighbours are the row's own cells, but for the row's two end cells, whose end
  // face is the domain's side (a wall when the boundary is one).
  const float* cells = row.phiRow();
  if (c0 == 0) add(0, 0, 0, 1, nullptr, row.wall(0, 0));
  add(0, 0, std::max(c0, 1), c1, cells + std::max(c0, 1) - 1, false);
  add(0, 1, c0, std::min(c1, nx - 1), cells + c0 + 1, false);
  if (c1 == nx) add(0, 1, nx - 1, nx, nullptr, row.wall(0, 1));
  for (int a = 1; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      const float* neighbours = row.neighbourPhiRow(a, side);
      add(a, side, c0, c1, neighbours ? neighbours + c0 : nullptr, row.wall(a, side));
    }
}

/// Union-find root with path halving; parent[x] <= x throughout (the root of a set is its
/// smallest row), so roots do not depend on the order of the unions.
std::int32_t findRoot(std::vector<std::int32_t>& parent, std::int32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

/// Labels the connected components (through nonzero couplings) that contain no Dirichlet row
/// and removes the rhs mean on each: A is symmetric with null vector 1 there, so b must be
/// orthogonal to 1 for A p = b to have a solution (a closed, completely full container). Finds
/// the components by union-find over the upward couplings, in sys.floatingComponent as the
/// parent array; `anchored` (row -> has an air face) is overwritten.
void makeFloatingComponentsCompatible(PoissonSystem& sys, std::vector<char>& anchored) {
  const std::size_t n = sys.size();
  std::vector<std::int32_t>& parent = sys.floatingComponent;
  resizeWithHeadroom(parent, n);
  // A run of rows coupled along x (row r - 1 to r where offX[r - 1] != 0) joins without a find:
  // each row takes the run's first row as parent. The y and z couplings then unite runs, and a
  // row whose x-predecessor in its run was coupled along the same axis to the x-predecessor of
  // its own upper neighbour adds nothing (both pairs are in one set already): in the liquid's
  // bulk only a run's first row looks for roots. One find per coupling took 5.3 ms per substep
  // at 128^3 (basin_dam), serially. Roots stay each set's smallest row whatever the order of
  // the unions, so the labels below are the same.
  for (std::size_t r = 0; r < n; ++r)
    parent[r] = r > 0 && sys.offX[r - 1] != 0.0 ? parent[r - 1] : static_cast<std::int32_t>(r);
  for (int a = 1; a < 3; ++a) {
    const std::vector<double>& off = sys.off(a);
    std::int32_t previousUpper = -1;  // row r - 1's upper neighbour along a, if coupled
    for (std::size_t r = 0; r < n; ++r) {
      if (off[r] == 0.0) {
        previousUpper = -1;
        continue;
      }
      const std::int32_t upper = sys.upperRow(r, a);
      // Then upper is previousUpper + 1, the cell after it along x.
      const bool joined =
          previousUpper >= 0 && sys.offX[r - 1] != 0.0 && sys.offX[previousUpper] != 0.0;
      previousUpper = upper;
      if (joined) continue;
      const std::int32_t lo = findRoot(parent, static_cast<std::int32_t>(r));
      const std::int32_t hi = findRoot(parent, upper);
      if (lo != hi) parent[std::max(lo, hi)] = std::min(lo, hi);
    }
  }
  // In row order every parent is final before its children: one step reaches the root. Each
  // root then collects whether any of its rows has an air face.
  for (std::size_t r = 0; r < n; ++r) {
    parent[r] = parent[parent[r]];
    if (anchored[r]) anchored[parent[r]] = 1;
  }
  // Floating ids in order of their first row; a root is relabelled before its other rows read it.
  sys.floatingComponentCount = 0;
  for (std::size_t r = 0; r < n; ++r) {
    const std::int32_t root = parent[r];
    if (anchored[root]) {
      parent[r] = -1;
    } else {
      parent[r] =
          root == static_cast<std::int32_t>(r) ? sys.floatingComponentCount++ : parent[root];
    }
  }
  // Compatibility: b loses its mean on each floating component (the same sums as the solver's).
  sys.removeFloatingMeans(sys.rhs);
}

}  // namespace

void PressureStencil::validate(const MacGrid& velocity, const PressureInput& in) {
  const GridGeometry& g = in.liquidPhi.geometry();
  if (in.liquidPhi.location() != Location::CellCenter)
    throw std::runtime_error("pressure projection: liquidPhi must be cell-centred");
  requireDims("liquidPhi", in.liquidPhi.dims(), g.cells);
  for (int a = 0; a < 3; ++a) {
    const Vec3i want = storageDims(faceLocation(a), g.cells);
    const std::string axis(1, "uvw"[a]);
    requireDims(("velocity." + axis).c_str(), velocity[a].dims(), want);
    requireDims(("faceOpen." + axis).c_str(), in.faceOpen[a].dims(), want);
    requireDims(("solidVelocity." + axis).c_str(), in.solidVelocity[a].dims(), want);
  }
  for (int a = 0; a < 3; ++a) {
    const std::vector<float>& w = in.faceOpen[a].array().values();
    const auto outside = [](float f) { return !(f >= 0.0f && f <= 1.0f); };
    // Every substep reads every face: first a branch-free test over the whole array (it
    // vectorises and splits over the threads; find_if's early exit did neither, 2.2 ms per
    // substep at 128^3), and the search for the first bad value only when there is one.
    const bool anyBad = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, w.size(), 1 << 16), false,
        [&](const tbb::blocked_range<std::size_t>& r, bool found) {
          unsigned bad = 0;  // bitwise, not ||: no branch per value
          for (std::size_t f = r.begin(); f < r.end(); ++f)
            bad |= static_cast<unsigned>(!(w[f] >= 0.0f)) | static_cast<unsigned>(!(w[f] <= 1.0f));
          return found || bad != 0;
        },
        [](bool x, bool y) { return x || y; });
    if (!anyBad) continue;
    const auto bad = std::find_if(w.begin(), w.end(), outside);
    if (bad != w.end())
      throw std::runtime_error(std::string("pressure projection: faceOpen.") + "uvw"[a] + " has " +
                               std::to_string(*bad) + " at sample " +
                               std::to_string(bad - w.begin()) + ", outside [0, 1]");
  }
  if (!(g.h > 0.0) || !std::isfinite(g.h))
    throw std::runtime_error("pressure projection: cell size must be positive, got " +
                             std::to_string(g.h));
  if (!(in.dt > 0.0) || !std::isfinite(in.dt))
    throw std::runtime_error("pressure projection: dt must be positive, got " +
                             std::to_string(in.dt));
  if (!(in.density > 0.0) || !std::isfinite(in.density))
    throw std::runtime_error("pressure projection: density must be positive, got " +
                             std::to_string(in.density));
}

void PoissonSystem::multiply(const std::vector<double>& x, std::vector<double>& y) const {
  if (x.size() != size())
    throw std::runtime_error("PoissonSystem::multiply: x has " + std::to_string(x.size()) +
                             " entries, the system " + std::to_string(size()));
  resizeWithHeadroom(y, size());
  const std::size_t sy = stride(1), sz = stride(2);
  const std::size_t n = size();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t r = range.begin(); r < range.end(); ++r) {
                        const std::size_t c = static_cast<std::size_t>(cellOfUnknown[r]);
                        double s = diag[r] * x[r];
                        // Rows follow the cell order, so x-neighbours that are both unknowns
                        // are rows r - 1, r + 1; offX[r - 1] is 0 unless row r - 1 is cell c - 1
                        // coupled to c (then the term is the same, else it adds 0).
                        if (r > 0) s += offX[r - 1] * x[r - 1];
                        if (offX[r] != 0.0) s += offX[r] * x[r + 1];
                        if (c >= sy)
                          if (const std::int32_t lo = unknownOfCell[c - sy]; lo >= 0)
                            s += offY[lo] * x[lo];
                        if (offY[r] != 0.0) s += offY[r] * x[unknownOfCell[c + sy]];
                        if (c >= sz)
                          if (const std::int32_t lo = unknownOfCell[c - sz]; lo >= 0)
                            s += offZ[lo] * x[lo];
                        if (offZ[r] != 0.0) s += offZ[r] * x[unknownOfCell[c + sz]];
                        y[r] = s;
                      }
                    });
}

void PoissonSystem::removeFloatingMeans(std::vector<double>& x) const {
  if (floatingComponentCount == 0) return;
  // Serial sums in row order: the same result on any number of threads.
  std::vector<double>& sum = floatingSum;
  std::vector<double>& count = floatingRows;
  assignWithHeadroom(sum, static_cast<std::size_t>(floatingComponentCount), 0.0);
  assignWithHeadroom(count, static_cast<std::size_t>(floatingComponentCount), 0.0);
  for (std::size_t r = 0; r < size(); ++r) {
    if (const std::int32_t c = floatingComponent[r]; c >= 0) {
      sum[c] += x[r];
      count[c] += 1.0;
    }
  }
  for (std::size_t r = 0; r < size(); ++r)
    if (const std::int32_t c = floatingComponent[r]; c >= 0) x[r] -= sum[c] / count[c];
}

Eigen::SparseMatrix<double> PoissonSystem::toEigen() const {
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(7 * size());
  for (std::size_t r = 0; r < size(); ++r) {
    const int row = static_cast<int>(r);
    entries.emplace_back(row, row, diag[r]);
    for (int a = 0; a < 3; ++a) {
      if (off(a)[r] == 0.0) continue;
      const int col = upperRow(r, a);
      entries.emplace_back(row, col, off(a)[r]);
      entries.emplace_back(col, row, off(a)[r]);
    }
  }
  const int n = static_cast<int>(size());
  Eigen::SparseMatrix<double> m(n, n);
  m.setFromTriplets(entries.begin(), entries.end());
  return m;
}

PoissonSystem assemblePoisson(const MacGrid& velocity, const PressureInput& in) {
  PoissonSystem sys;
  assemblePoisson(velocity, in, sys);
  return sys;
}

void assemblePoisson(const MacGrid& velocity, const PressureInput& in, PoissonSystem& sys) {
  PressureStencil::validate(velocity, in);
  const Vec3i n = in.liquidPhi.geometry().cells;
  const double h = in.liquidPhi.geometry().h;
  if (in.tiles && in.tiles->cells() != n)
    throw std::runtime_error("pressure projection: the active tiles were built on another grid");
  const std::size_t lines = static_cast<std::size_t>(n.y()) * n.z();
  const std::size_t cellCount = in.liquidPhi.geometry().cellCount();
  // unknownOfCell is -1 off the unknowns once assembled. Into a system of this shape only the
  // last system's spans of unknowns go back to -1 (each row's, just before it is marked anew);
  // anything else is reset whole.
  const bool sameShape = sys.cells == n && sys.unknownOfCell.size() == cellCount &&
                         sys.lineBegin.size() == lines && sys.lineEnd.size() == lines;
  sys.cells = n;
  if (!sameShape) {
    sys.unknownOfCell.assign(cellCount, -1);
    sys.lineBegin.assign(lines, 0);
    sys.lineEnd.assign(lines, 0);
  }
  std::vector<std::size_t>& planeRows = sys.scratch.planeRows;
  planeRows.assign(static_cast<std::size_t>(n.z()) + 1, 0);

  // Which cells are unknowns: liquid with some open face, marked 0, with each line's span and
  // each z-plane's count, in parallel. Air tiles hold no liquid, so with tiles only the others
  // are looked at. Rows then follow the cell order (x fastest), which the MIC(0) sweeps and
  // lowerRow() rely on: each plane's rows start after the previous planes' count.
  forEachRowInParallel(n, [&](int j, int k) {
    const std::size_t line = static_cast<std::size_t>(j) + static_cast<std::size_t>(n.y()) * k;
    std::int32_t* mark = sys.unknownOfCell.data() + in.liquidPhi.index(0, j, k);
    std::fill(mark + sys.lineBegin[line], mark + std::max(sys.lineBegin[line], sys.lineEnd[line]),
              -1);
    const CellRow row(velocity, in, j, k);
    std::size_t count = 0;
    int first = row.size(), last = -1;
    forEachStretchOfRow(
        in.tiles, row.size(), j, k, [](int, int) {},
        [&](int i0, int i1) {
          for (int i = i0; i < i1; ++i) {
            if (!(row.phi(i) < 0.0)) continue;
            bool anyOpen = false;
            for (int a = 0; a < 3 && !anyOpen; ++a)
              anyOpen = row.open(a, 0, i) > 0.0 || row.open(a, 1, i) > 0.0;
            if (!anyOpen) continue;
            mark[i] = 0;
            ++count;
            first = std::min(first, i);
            last = i;
          }
        });
    sys.lineBegin[line] = last >= 0 ? first : 0;
    sys.lineEnd[line] = last + 1;
    planeRows[static_cast<std::size_t>(k) + 1] += count;  // rows of one plane: one task
  });
  for (std::size_t k = 0; k < static_cast<std::size_t>(n.z()); ++k)
    planeRows[k + 1] += planeRows[k];

  const std::size_t rows = planeRows.back();
  resizeWithHeadroom(sys.cellOfUnknown, rows);
  resizeWithHeadroom(sys.diag, rows);
  resizeWithHeadroom(sys.offX, rows);
  resizeWithHeadroom(sys.offY, rows);
  resizeWithHeadroom(sys.offZ, rows);
  resizeWithHeadroom(sys.rhs, rows);
  std::vector<char>& anchored = sys.scratch.anchored;
  resizeWithHeadroom(anchored, rows);
  const std::array<double*, 3> off = {sys.offX.data(), sys.offY.data(), sys.offZ.data()};
  const double scale = in.dt / (in.density * h * h);

  // Row numbers and coefficients, plane by plane (each plane's rows are its own).
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& planes) {
    ChunkSums sums;  // on the stack: a few kB
    for (int k = planes.begin(); k < planes.end(); ++k) {
      std::size_t r = planeRows[static_cast<std::size_t>(k)];
      for (int j = 0; j < n.y(); ++j) {
        const std::size_t line = static_cast<std::size_t>(j) + static_cast<std::size_t>(n.y()) * k;
        if (sys.lineBegin[line] >= sys.lineEnd[line]) continue;
        const CellRow row(velocity, in, j, k);
        const std::size_t first = in.liquidPhi.index(0, j, k);
        // Every cell of the line's span in chunks, then the unknowns among them take rows.
        for (int c0 = sys.lineBegin[line]; c0 < sys.lineEnd[line]; c0 += kAssemblyChunk) {
          const int c1 = std::min(c0 + kAssemblyChunk, sys.lineEnd[line]);
          chunkSums(row, c0, c1, scale, sums);
          for (int i = c0; i < c1; ++i) {
            if (sys.unknownOfCell[first + i] < 0) continue;
            const std::size_t t = static_cast<std::size_t>(i - c0);
            sys.unknownOfCell[first + i] = static_cast<std::int32_t>(r);
            sys.cellOfUnknown[r] = static_cast<std::int32_t>(first + i);
            for (int a = 0; a < 3; ++a)
              off[a][r] = sums.off[static_cast<std::size_t>(a)][t];
            sys.diag[r] = sums.dirichlet[t] ? dirichletDiagonal(row, i, scale) : sums.diag[t];
            // A p = b with b = -div u* + s leaves div u = s after the update (s = 0:
            // incompressible).
            sys.rhs[r] = -sums.netFlux[t] / h + in.divergenceSource;
            anchored[r] = sums.dirichlet[t] ? 1 : 0;
            ++r;
          }
        }
      }
    }
  });
  makeFloatingComponentsCompatible(sys, anchored);
}

}  // namespace nbflip
