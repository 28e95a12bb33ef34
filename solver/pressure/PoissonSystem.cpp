#include "solver/pressure/PoissonSystem.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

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

Vec3i cellCoords(std::size_t c, const Vec3i& n) {
  const std::size_t nx = static_cast<std::size_t>(n.x());
  const std::size_t ny = static_cast<std::size_t>(n.y());
  return Vec3i(static_cast<int>(c % nx), static_cast<int>((c / nx) % ny),
               static_cast<int>(c / (nx * ny)));
}

/// Labels the connected components (through nonzero couplings) that contain no Dirichlet row
/// and removes the rhs mean on each: A is symmetric with null vector 1 there, so b must be
/// orthogonal to 1 for A p = b to have a solution (a closed, completely full container).
void makeFloatingComponentsCompatible(PoissonSystem& sys, const std::vector<char>& anchored) {
  const std::size_t n = sys.size();
  std::vector<std::int32_t> label(n, -1);
  std::vector<std::int32_t> stack;
  std::vector<std::size_t> members;
  sys.floatingComponent.assign(n, -1);
  sys.floatingComponentCount = 0;
  std::int32_t next = 0;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (label[seed] >= 0) continue;
    const std::int32_t id = next++;
    bool hasDirichlet = false;
    members.clear();
    stack.assign(1, static_cast<std::int32_t>(seed));
    label[seed] = id;
    while (!stack.empty()) {
      const std::size_t r = static_cast<std::size_t>(stack.back());
      stack.pop_back();
      members.push_back(r);
      hasDirichlet = hasDirichlet || anchored[r];
      for (int a = 0; a < 3; ++a) {
        const std::int32_t lo = sys.lowerRow(r, a);
        const std::int32_t hi = sys.off(a)[r] != 0.0 ? sys.upperRow(r, a) : -1;
        for (const std::int32_t m : {lo, hi}) {
          if (m < 0 || label[m] >= 0) continue;
          if (m == lo && sys.off(a)[m] == 0.0) continue;  // uncoupled (or wrapped) neighbour
          label[m] = id;
          stack.push_back(m);
        }
      }
    }
    if (hasDirichlet) continue;
    double mean = 0.0;
    for (const std::size_t r : members)
      mean += sys.rhs[r];
    mean /= static_cast<double>(members.size());
    const std::int32_t floating = sys.floatingComponentCount++;
    for (const std::size_t r : members) {
      sys.rhs[r] -= mean;
      sys.floatingComponent[r] = floating;
    }
  }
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
    const auto bad =
        std::find_if(w.begin(), w.end(), [](float f) { return !(f >= 0.0f && f <= 1.0f); });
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
  y.resize(size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t r = range.begin(); r < range.end(); ++r) {
                        double s = diag[r] * x[r];
                        for (int a = 0; a < 3; ++a) {
                          const std::vector<double>& o = off(a);
                          if (const std::int32_t lo = lowerRow(r, a); lo >= 0) s += o[lo] * x[lo];
                          if (o[r] != 0.0) s += o[r] * x[upperRow(r, a)];
                        }
                        y[r] = s;
                      }
                    });
}

void PoissonSystem::removeFloatingMeans(std::vector<double>& x) const {
  if (floatingComponentCount == 0) return;
  // Serial sums in row order: the same result on any number of threads.
  std::vector<double> sum(floatingComponentCount, 0.0);
  std::vector<double> count(floatingComponentCount, 0.0);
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
  PressureStencil::validate(velocity, in);
  const PressureStencil st(in);
  const Vec3i& n = st.cells();
  const std::size_t cellCount = in.liquidPhi.geometry().cellCount();

  PoissonSystem sys;
  sys.cells = n;
  sys.unknownOfCell.assign(cellCount, -1);
  // Which cells are unknowns: liquid with some open face (in parallel; the test is the costly
  // part). Rows then follow the cell order (x fastest), which the MIC(0) sweeps and lowerRow()
  // rely on.
  std::vector<char> isUnknown(cellCount, 0);
  forEachIndexInParallel(n, [&](const Vec3i& ijk) {
    if (!(st.phi(ijk) < 0.0)) return;
    bool anyOpen = false;
    for (int a = 0; a < 3 && !anyOpen; ++a) {
      Vec3i up = ijk;
      up[a] += 1;
      anyOpen = st.open(a, ijk) > 0.0 || st.open(a, up) > 0.0;
    }
    isUnknown[in.liquidPhi.index(ijk.x(), ijk.y(), ijk.z())] = anyOpen ? 1 : 0;
  });
  for (std::size_t c = 0; c < cellCount; ++c) {
    if (!isUnknown[c]) continue;
    sys.unknownOfCell[c] = static_cast<std::int32_t>(sys.cellOfUnknown.size());
    sys.cellOfUnknown.push_back(static_cast<std::int32_t>(c));
  }

  const std::size_t rows = sys.cellOfUnknown.size();
  sys.diag.assign(rows, 0.0);
  sys.offX.assign(rows, 0.0);
  sys.offY.assign(rows, 0.0);
  sys.offZ.assign(rows, 0.0);
  sys.rhs.assign(rows, 0.0);
  std::array<std::vector<double>*, 3> off = {&sys.offX, &sys.offY, &sys.offZ};
  std::vector<char> anchored(rows, 0);
  const double scale = in.dt / (in.density * st.h() * st.h());

  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 1024),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t r = range.begin(); r < range.end(); ++r) {
                        const Vec3i ijk =
                            cellCoords(static_cast<std::size_t>(sys.cellOfUnknown[r]), n);
                        double diag = 0.0;
                        double netFlux = 0.0;
                        for (int a = 0; a < 3; ++a) {
                          for (const int dir : {-1, 1}) {
                            Vec3i face = ijk;
                            Vec3i nb = ijk;
                            if (dir > 0) face[a] += 1;
                            nb[a] += dir;
                            netFlux += dir * st.flux(velocity, a, face);
                            const double open = st.open(a, face);
                            if (open <= 0.0) continue;
                            const double c = open * scale;
                            if (st.inside(nb) && st.phi(nb) < 0.0) {
                              diag += c;
                              if (dir > 0) (*off[a])[r] = -c;
                            } else {
                              diag += c / st.theta(ijk, nb);
                              anchored[r] = 1;
                            }
                          }
                        }
                        sys.diag[r] = diag;
                        sys.rhs[r] = -netFlux / st.h();
                      }
                    });

  makeFloatingComponentsCompatible(sys, anchored);
  return sys;
}

}  // namespace nbflip
