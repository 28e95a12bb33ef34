#include "solver/pressure/PressureSolver.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "solver/grid/ActiveTiles.h"
#include "solver/grid/BufferGrowth.h"
#include "solver/grid/ParallelLoops.h"
#include "solver/pressure/PcgWorkspace.h"
#include "solver/pressure/PoissonSystem.h"
#include "solver/pressure/PressureStencil.h"

namespace nbflip {
namespace {

/// Open fractions below this become 0. A face with a sliver of open area couples its cells with
/// a tiny coefficient; a cell left with only such faces has a near-zero diagonal, which blows up
/// the condition number (and the CG iteration count) while moving almost no liquid.
constexpr double kMinOpenFraction = 0.01;

/// Length fraction, from corner a, of the edge a-b on a's side of the zero crossing (a and b of
/// opposite sign, or b == 0).
double edgeFraction(double a, double b) {
  return a / (a - b);
}

/// Area of the triangle cut off at corner k of the square (corners c[0..3] counter-clockwise)
/// by the zero line, in units of the square: legs along both edges through k.
double cornerTriangle(const std::array<double, 4>& c, int k) {
  const double prev = c[(k + 3) % 4];
  const double next = c[(k + 1) % 4];
  return 0.5 * edgeFraction(c[k], prev) * edgeFraction(c[k], next);
}

/// Fraction of the unit square where the interpolated SDF is > 0, from its corner values in
/// counter-clockwise order. Marching-squares areas (triangle, trapezoid, complement), exact when
/// phi is planar across the square, as in Batty, Bertails & Bridson 2007.
double openAreaFraction(const std::array<double, 4>& c) {
  std::array<bool, 4> pos{};
  int count = 0;
  for (int k = 0; k < 4; ++k)
    count += (pos[k] = c[k] > 0.0) ? 1 : 0;
  if (count == 0) return 0.0;
  if (count == 4) return 1.0;
  if (count == 1 || count == 3) {
    // The lone corner (open or solid) is cut off by a triangle.
    int k = 0;
    while (pos[k] != (count == 1))
      ++k;
    const double tri = cornerTriangle(c, k);
    return count == 1 ? tri : 1.0 - tri;
  }
  int k = 0;
  while (!(pos[k] && pos[(k + 1) % 4])) {
    if (++k == 4) break;
  }
  if (k < 4) {
    // Adjacent open corners k, k+1: a trapezoid with parallel sides along the two edges that
    // leave them towards the solid corners.
    const int kn = (k + 1) % 4;
    return 0.5 * (edgeFraction(c[k], c[(k + 3) % 4]) + edgeFraction(c[kn], c[(kn + 1) % 4]));
  }
  // Diagonal (saddle) case, never planar: the sign of the bilinear centre value decides whether
  // the open corners are joined through the middle or are two separate triangles.
  const double centre = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  const int firstOpen = pos[0] ? 0 : 1;
  if (centre > 0.0)
    return 1.0 - cornerTriangle(c, (firstOpen + 1) % 4) - cornerTriangle(c, (firstOpen + 3) % 4);
  return cornerTriangle(c, firstOpen) + cornerTriangle(c, (firstOpen + 2) % 4);
}

/// One row of faces of an axis (fixed j, k of the face grid; i along x) and the rows of the cells
/// on its two sides, as indices into the cell arrays: cell lo + i is below face i, hi + i above.
struct FaceRow {
  const float* open;
  const float* solidVelocity;
  float* velocity;
  unsigned char* valid;
  std::ptrdiff_t lo, hi;
};

/// A face without open area takes the solid velocity: known, but a boundary value, from which
/// the velocity's extrapolation starts no ring (kKnownBoundary).
void closeFace(const FaceRow& f, int i) {
  f.velocity[i] = f.solidVelocity[i];
  f.valid[i] = kKnownBoundary;
}

void closeFaces(const FaceRow& f, int begin, int end) {
  for (int i = begin; i < end; ++i)
    closeFace(f, i);
}

/// Subtracts the pressure gradient on faces [begin, end) of a row and marks them, in one pass.
/// LoInside / HiInside: whether the cells below / above these faces are in the grid (the others'
/// values are never read). Same arithmetic as the assembly's ghost-fluid coefficients.
template <bool LoInside, bool HiInside>
void projectFaces(const FaceRow& f, int begin, int end, const float* phi, const double* p,
                  double gradScale) {
  for (int i = begin; i < end; ++i) {
    if (f.open[i] <= 0.0f) {
      closeFace(f, i);
      continue;
    }
    const bool loLiquid = LoInside && phi[f.lo + i] < 0.0f;
    const bool hiLiquid = HiInside && phi[f.hi + i] < 0.0f;
    if (!loLiquid && !hiLiquid) {
      f.valid[i] = 0;
      continue;
    }
    // Ghost fluid: the non-liquid side's pressure is the value that puts p = 0 at the
    // interface, theta cells from the liquid centre (p is 0 off the unknowns).
    double dp;
    if (loLiquid && hiLiquid) {
      dp = p[f.hi + i] - p[f.lo + i];
    } else if (loLiquid) {
      dp = -p[f.lo + i] / (HiInside
                               ? PressureStencil::interfaceFraction(phi[f.lo + i], phi[f.hi + i])
                               : PressureStencil::kOpenSideTheta);
    } else {
      dp =
          p[f.hi + i] / (LoInside ? PressureStencil::interfaceFraction(phi[f.hi + i], phi[f.lo + i])
                                  : PressureStencil::kOpenSideTheta);
    }
    f.velocity[i] = static_cast<float>(f.velocity[i] - gradScale * dp);
    f.valid[i] = 1;
  }
}

/// valid[t] for `count` faces with no liquid on either side: kKnownBoundary where the face has no
/// open area, 0 elsewhere; returns whether any face was closed. Branch-free over restrict
/// pointers in a call of its own, so that it vectorises: most faces of a large box lie in air
/// tiles.
[[gnu::noinline]] bool markAirFaces(const float* __restrict open, unsigned char* __restrict valid,
                                    int count) {
  unsigned closed = 0;
  for (int t = 0; t < count; ++t) {
    const unsigned shut = open[t] <= 0.0f ? 1u : 0u;
    valid[t] = static_cast<unsigned char>(shut * kKnownBoundary);
    closed |= shut;
  }
  return closed != 0;
}

/// projectFaces on faces with no liquid on either side (both cells in air tiles): a closed face
/// takes the solid velocity, an open one is left to the extrapolation.
void projectAirFaces(const FaceRow& f, int begin, int end) {
  if (end <= begin || !markAirFaces(f.open + begin, f.valid + begin, end - begin)) return;
  for (int i = begin; i < end; ++i)
    if (f.valid[i] == kKnownBoundary) f.velocity[i] = f.solidVelocity[i];
}

void projectFaces(bool loInside, bool hiInside, const FaceRow& f, int begin, int end,
                  const float* phi, const double* p, double gradScale) {
  if (loInside && hiInside) {
    projectFaces<true, true>(f, begin, end, phi, p, gradScale);
  } else if (loInside) {
    projectFaces<true, false>(f, begin, end, phi, p, gradScale);
  } else if (hiInside) {
    projectFaces<false, true>(f, begin, end, phi, p, gradScale);
  } else {
    projectFaces<false, false>(f, begin, end, phi, p, gradScale);
  }
}

template <class T>
bool hasGrid(const Field3<T>& f, const GridGeometry& g, Location where) {
  return f.location() == where && f.geometry() == g && f.dims() == storageDims(where, g.cells);
}

}  // namespace

struct PressureWorkspace::Buffers {
  PoissonSystem system;
  std::vector<double> solution;      ///< p in row order
  std::vector<double> cellPressure;  ///< p in cell order, 0 off the unknowns
  PcgWorkspace pcg;
};

PressureWorkspace::PressureWorkspace() : buffers_(std::make_unique<Buffers>()) {}
PressureWorkspace::~PressureWorkspace() = default;
PressureWorkspace::PressureWorkspace(PressureWorkspace&&) noexcept = default;
PressureWorkspace& PressureWorkspace::operator=(PressureWorkspace&&) noexcept = default;

PressureResult projectPressure(MacGrid& velocity, const PressureInput& in, CellField& pressure,
                               FaceMask& valid) {
  thread_local PressureWorkspace workspace;
  return projectPressure(velocity, in, pressure, valid, workspace);
}

PressureResult projectPressure(MacGrid& velocity, const PressureInput& in, CellField& pressure,
                               FaceMask& valid, PressureWorkspace& workspace) {
  PressureWorkspace::Buffers& ws = workspace.buffers();
  PoissonSystem& sys = ws.system;
  assemblePoisson(velocity, in, sys);
  const GridGeometry& g = in.liquidPhi.geometry();
  if (in.initialGuess && hasGrid(*in.initialGuess, g, Location::CellCenter)) {
    resizeWithHeadroom(ws.solution, sys.size());
    const CellField& guess = *in.initialGuess;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sys.size(), 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t row = range.begin(); row < range.end(); ++row) {
                          const double v = guess[static_cast<std::size_t>(sys.cellOfUnknown[row])];
                          ws.solution[row] = std::isfinite(v) ? v : 0.0;
                        }
                      });
  } else {
    assignWithHeadroom(ws.solution, sys.size(), 0.0);
  }
  const PcgResult pcg = solvePcg(sys, ws.solution, in.settings, ws.pcg);

  if (!hasGrid(pressure, g, Location::CellCenter)) pressure = makeCellField(g, 0.0f);
  bool validFits = true;
  for (int a = 0; a < 3; ++a)
    validFits = validFits && hasGrid(valid[a], g, faceLocation(a));
  if (!validFits) valid.reset(g, 0);

  // The pressure in cell order, once, so that the face pass below reads it contiguously. An air
  // tile holds no unknown: its pressure is 0, and the face pass reads no cell pressure there.
  const std::size_t cellCount = g.cellCount();
  ws.cellPressure.resize(cellCount);
  const Vec3i& n = g.cells;
  forEachStretchByTile(
      n, in.tiles,
      [&](int i0, int i1, int j, int k) {
        std::fill(&pressure(i0, j, k), &pressure(i0, j, k) + (i1 - i0), 0.0f);
      },
      [&](int i0, int i1, int j, int k) {
        const std::size_t first = pressure.index(i0, j, k);
        for (std::size_t c = first; c < first + static_cast<std::size_t>(i1 - i0); ++c) {
          const std::int32_t row = sys.unknownOfCell[c];
          const double value = row >= 0 ? ws.solution[row] : 0.0;
          ws.cellPressure[c] = value;
          pressure[c] = static_cast<float>(value);
        }
      });

  const double gradScale = in.dt / (in.density * g.h);
  const float* phi = in.liquidPhi.array().data();
  const double* p = ws.cellPressure.data();
  const auto cellRow = [&](int j, int k) {
    return static_cast<std::ptrdiff_t>(n.x()) * (j + static_cast<std::ptrdiff_t>(n.y()) * k);
  };
  // A face with both cells in air tiles has no liquid on either side (in.tiles): it is closed or
  // left invalid (projectAirFaces). On a tile's lowest plane its lower cell lies in the tile
  // below, which may hold liquid right against the air tile.
  for (int a = 0; a < 3; ++a) {
    const Vec3i dims = velocity[a].dims();
    const bool wallLo = in.boundary[2 * a] == Boundary::Wall;
    const bool wallHi = in.boundary[2 * a + 1] == Boundary::Wall;
    tbb::parallel_for(tbb::blocked_range<int>(0, dims.z()), [&](const tbb::blocked_range<int>& r) {
      for (int k = r.begin(); k < r.end(); ++k)
        for (int j = 0; j < dims.y(); ++j) {
          FaceRow f{&in.faceOpen[a](0, j, k),
                    &in.solidVelocity[a](0, j, k),
                    &velocity[a](0, j, k),
                    &valid[a](0, j, k),
                    0,
                    0};
          if (a == 0) {
            // Along x the row's end faces are the domain sides.
            f.lo = cellRow(j, k) - 1;
            f.hi = cellRow(j, k);
            forEachStretchOfRow(
                in.tiles, n.x(), j, k,
                [&](int i0, int i1) {
                  // The stretch's first face has its lower cell in the tile before.
                  const int first = std::max(i0, 1);
                  projectFaces<true, true>(f, first, std::min(first + 1, i1), phi, p, gradScale);
                  projectAirFaces(f, first + 1, i1);
                },
                [&](int i0, int i1) {
                  projectFaces<true, true>(f, std::max(i0, 1), i1, phi, p, gradScale);
                });
            if (wallLo) {
              closeFaces(f, 0, 1);
            } else {
              projectFaces<false, true>(f, 0, 1, phi, p, gradScale);
            }
            if (wallHi) {
              closeFaces(f, n.x(), n.x() + 1);
            } else {
              projectFaces<true, false>(f, n.x(), n.x() + 1, phi, p, gradScale);
            }
            continue;
          }
          // Along y and z a whole row of faces lies on one plane: a domain side or inside.
          const int layer = a == 1 ? j : k;
          const bool loInside = layer > 0, hiInside = layer < n[a];
          if ((!loInside && wallLo) || (!hiInside && wallHi)) {
            closeFaces(f, 0, n.x());
            continue;
          }
          f.lo = a == 1 ? cellRow(j - 1, k) : cellRow(j, k - 1);
          f.hi = cellRow(j, k);
          const bool onTileBase = layer % ActiveTiles::kTile == 0;
          forEachStretchOfRows(
              loInside && hiInside ? in.tiles : nullptr, n.x(), j, k,
              onTileBase && a == 1 ? j - 1 : j, onTileBase && a == 2 ? k - 1 : k,
              [&](int i0, int i1) { projectAirFaces(f, i0, i1); },
              [&](int i0, int i1) {
                projectFaces(loInside, hiInside, f, i0, i1, phi, p, gradScale);
              });
        }
    });
  }

  PressureResult result;
  result.iterations = pcg.iterations;
  result.residual = pcg.residual;
  result.converged = pcg.converged;
  result.unknowns = sys.size();
  return result;
}

void computeFaceOpenFractions(const NodeField& solidPhi, const std::array<Boundary, 6>& boundary,
                              FaceWeights& faceOpen) {
  if (solidPhi.location() != Location::Node)
    throw std::runtime_error("computeFaceOpenFractions: solidPhi must be sampled on nodes");
  const GridGeometry& g = solidPhi.geometry();
  if (solidPhi.dims() != storageDims(Location::Node, g.cells))
    throw std::runtime_error("computeFaceOpenFractions: solidPhi does not match its grid");
  faceOpen.reset(g, 0.0f);
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3;
    const int c = (a + 2) % 3;
    Field3<float>& f = faceOpen[a];
    forEachSample(f.dims(), [&](int i, int j, int k) {
      const Vec3i face(i, j, k);
      const bool atLow = face[a] == 0 && boundary[2 * a] == Boundary::Wall;
      const bool atHigh = face[a] == g.cells[a] && boundary[2 * a + 1] == Boundary::Wall;
      if (atLow || atHigh) return;
      // The face square's corners counter-clockwise in its (b, c) plane.
      Vec3i n1 = face, n2 = face, n3 = face;
      n1[b] += 1;
      n2[b] += 1;
      n2[c] += 1;
      n3[c] += 1;
      const auto at = [&](const Vec3i& n) { return double(solidPhi(n.x(), n.y(), n.z())); };
      const double open = std::min(openAreaFraction({at(face), at(n1), at(n2), at(n3)}), 1.0);
      f(face.x(), face.y(), face.z()) = open < kMinOpenFraction ? 0.0f : static_cast<float>(open);
    });
  }
}

}  // namespace nbflip
