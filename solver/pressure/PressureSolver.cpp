#include "solver/pressure/PressureSolver.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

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

}  // namespace

PressureResult projectPressure(MacGrid& velocity, const PressureInput& in, CellField& pressure,
                               FaceMask& valid) {
  const PoissonSystem sys = assemblePoisson(velocity, in);
  std::vector<double> p(sys.size(), 0.0);
  const PcgResult pcg = solvePcg(sys, p, in.settings);

  const GridGeometry& g = in.liquidPhi.geometry();
  pressure = makeCellField(g, 0.0f);
  for (std::size_t r = 0; r < sys.size(); ++r)
    pressure[static_cast<std::size_t>(sys.cellOfUnknown[r])] = static_cast<float>(p[r]);
  valid.reset(g, 0);

  const PressureStencil st(in);
  const double gradScale = in.dt / (in.density * st.h());
  const auto pressureAt = [&](const Vec3i& c) {
    // A cell field's index() is the cell order unknownOfCell is keyed by.
    const std::int32_t row = sys.unknownOfCell[in.liquidPhi.index(c.x(), c.y(), c.z())];
    return row >= 0 ? p[row] : 0.0;
  };
  for (int a = 0; a < 3; ++a) {
    Field3<float>& u = velocity[a];
    Field3<unsigned char>& mask = valid[a];
    forEachIndexInParallel(u.dims(), [&](const Vec3i& face) {
      const int i = face.x(), j = face.y(), k = face.z();
      if (st.open(a, face) <= 0.0) {
        u(i, j, k) = in.solidVelocity[a](i, j, k);
        mask(i, j, k) = 1;
        return;
      }
      Vec3i lo = face;
      lo[a] -= 1;
      const Vec3i& hi = face;
      const bool loLiquid = st.inside(lo) && st.phi(lo) < 0.0;
      const bool hiLiquid = st.inside(hi) && st.phi(hi) < 0.0;
      if (!loLiquid && !hiLiquid) return;
      // Ghost fluid: the non-liquid side's pressure is the value that puts p = 0 at the
      // interface, theta cells from the liquid centre.
      double dp;
      if (loLiquid && hiLiquid) {
        dp = pressureAt(hi) - pressureAt(lo);
      } else if (loLiquid) {
        dp = -pressureAt(lo) / st.theta(lo, hi);
      } else {
        dp = pressureAt(hi) / st.theta(hi, lo);
      }
      u(i, j, k) = static_cast<float>(u(i, j, k) - gradScale * dp);
      mask(i, j, k) = 1;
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
    forEachIndexInParallel(f.dims(), [&](const Vec3i& face) {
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
