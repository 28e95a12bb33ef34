#include "solver/levelset/LiquidVolume.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nbflip {
namespace {

using Point = std::array<double, 3>;

/// |det(b - a, c - a, d - a)|: six times the volume of the tetrahedron abcd.
double sixVolume(const Point& a, const Point& b, const Point& c, const Point& d) {
  const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const double w[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
  return std::fabs(u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
                   u[2] * (v[0] * w[1] - v[1] * w[0]));
}

/// The zero of the linear function on the edge from vertex i (value vi < 0) to j (vj >= 0) of the
/// reference tetrahedron (0,0,0), e_x, e_y, e_z.
Point edgeZero(int i, double vi, int j, double vj) {
  static constexpr Point kVertex[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const double t = vi / (vi - vj);  // vi - vj < 0 strictly: no division by zero
  Point p;
  for (int a = 0; a < 3; ++a)
    p[a] = (1.0 - t) * kVertex[i][a] + t * kVertex[j][a];
  return p;
}

/// Fraction of the tetrahedron where the function is >= 0 when exactly one vertex (i) is, or
/// negative when exactly one vertex is: the corner tetrahedron cut off at the three edges.
double cornerFraction(const double v[4], int i) {
  double f = 1.0;
  for (int j = 0; j < 4; ++j)
    if (j != i) f *= v[i] / (v[i] - v[j]);  // each ratio in [0, 1]
  return f;
}

/// Sums over the bricks [lo, hi] (inclusive brick indices, brick a spanning the centres of cells
/// a - 1 and a): per z-plane partial sums added in order, so the result does not depend on the
/// number of threads.
double sumBricks(const CellField& phi, const Vec3i& lo, const Vec3i& hi, double offset,
                 const CellFlags* frozen) {
  if (phi.location() != Location::CellCenter)
    throw std::invalid_argument("enclosedVolume: phi must be cell-centred");
  const Vec3i n = phi.dims();
  const double h = phi.geometry().h;
  if ((hi.array() < lo.array()).any()) return 0.0;
  // Kuhn's six tetrahedra: from corner 0 to corner 7 along the three axes in each order. Corner c
  // has offset (c & 1, c >> 1 & 1, c >> 2 & 1).
  static constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                                      {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
  std::vector<double> planes(static_cast<std::size_t>(hi.z() - lo.z() + 1), 0.0);
  const auto width = [&](int a, int axis) { return a == 0 || a == n[axis] ? 0.5 * h : h; };
  tbb::parallel_for(tbb::blocked_range<int>(lo.z(), hi.z() + 1), [&](const auto& r) {
    for (int bz = r.begin(); bz < r.end(); ++bz) {
      double plane = 0.0;
      const int z0 = std::max(bz - 1, 0), z1 = std::min(bz, n.z() - 1);
      for (int by = lo.y(); by <= hi.y(); ++by) {
        const int y0 = std::max(by - 1, 0), y1 = std::min(by, n.y() - 1);
        for (int bx = lo.x(); bx <= hi.x(); ++bx) {
          const int x0 = std::max(bx - 1, 0), x1 = std::min(bx, n.x() - 1);
          double v[8];
          for (int c = 0; c < 8; ++c) {
            const int x = c & 1 ? x1 : x0, y = c & 2 ? y1 : y0, z = c & 4 ? z1 : z0;
            v[c] = phi(x, y, z) + (frozen && (*frozen)(x, y, z) ? 0.0 : offset);
          }
          const auto [mn, mx] = std::minmax_element(v, v + 8);
          double fraction = 0.0;
          if (*mx < 0.0) {
            fraction = 1.0;
          } else if (*mn < 0.0) {
            for (const auto& t : kTets) {
              const double tv[4] = {v[t[0]], v[t[1]], v[t[2]], v[t[3]]};
              fraction += tetrahedronNegativeFraction(tv);
            }
            fraction /= 6.0;
          }
          if (fraction > 0.0) plane += fraction * width(bx, 0) * width(by, 1);
        }
      }
      planes[static_cast<std::size_t>(bz - lo.z())] = plane * width(bz, 2);
    }
  });
  return std::accumulate(planes.begin(), planes.end(), 0.0);
}

}  // namespace

double tetrahedronNegativeFraction(const double v[4]) {
  int negative[4], positive[4], nn = 0, np = 0;
  for (int i = 0; i < 4; ++i)
    (v[i] < 0.0 ? negative[nn++] : positive[np++]) = i;
  switch (nn) {
    case 0:
      return 0.0;
    case 1:
      return cornerFraction(v, negative[0]);
    case 3:
      return 1.0 - cornerFraction(v, positive[0]);
    case 4:
      return 1.0;
    default:
      break;
  }
  // Two on each side: the negative part is a prism between the triangle at vertex a (a, its
  // zeros towards c and d) and the one at b; three tetrahedra fill it. The reference
  // tetrahedron's volume is 1/6, so the fraction is the sum of the |det|s.
  const int a = negative[0], b = negative[1], c = positive[0], d = positive[1];
  static constexpr Point kVertex[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const Point A = kVertex[a], B = edgeZero(a, v[a], c, v[c]), C = edgeZero(a, v[a], d, v[d]);
  const Point D = kVertex[b], E = edgeZero(b, v[b], c, v[c]), F = edgeZero(b, v[b], d, v[d]);
  return std::min(1.0, sixVolume(A, B, C, F) + sixVolume(A, B, E, F) + sixVolume(A, D, E, F));
}

double enclosedVolume(const CellField& phi, double offset, const CellFlags* frozen) {
  return sumBricks(phi, Vec3i::Zero(), phi.dims(), offset, frozen);
}

double enclosedVolumeNear(const CellField& phi, const Vec3i& lo, const Vec3i& hi) {
  // Bricks lo .. hi + 1 are the ones with a corner in cells lo .. hi.
  const Vec3i n = phi.dims();
  if ((hi.array() < lo.array()).any()) return 0.0;
  const Vec3i blo = lo.cwiseMax(0), bhi = (hi + Vec3i::Ones()).cwiseMin(n);
  return sumBricks(phi, blo, bhi, 0.0, nullptr);
}

}  // namespace nbflip

namespace nbflip {

double offsetForVolume(const CellField& phi, double volume, double target, double maxOffset,
                       double tolerance, const CellFlags* frozen, double& area) {
  // Secant iterations on V(d) = enclosedVolume(phi, d), which falls monotonically in d at the
  // rate of the surface area: the first step with the caller's area (the last call's, which
  // changes little from one substep to the next; a probe of a hundredth of a cell without one).
  const double h = phi.geometry().h;
  double d0 = 0.0, v0 = volume;
  if (!(target > 0.0) || std::fabs(v0 - target) <= tolerance * target) return 0.0;
  double d1 = area > 0.0 ? std::clamp((v0 - target) / area, -maxOffset, maxOffset)
                         : (v0 > target ? 1.0 : -1.0) * 0.01 * h;
  if (d1 == 0.0) return 0.0;
  double v1 = enclosedVolume(phi, d1, frozen);
  for (int iter = 0; iter < 6 && std::fabs(v1 - target) > tolerance * target; ++iter) {
    if (v1 == v0) break;  // no surface to move (all liquid or all air within reach)
    area = (v0 - v1) / (d1 - d0);
    const double d2 = std::clamp(d1 + (target - v1) * (d1 - d0) / (v1 - v0), -maxOffset, maxOffset);
    d0 = d1;
    v0 = v1;
    d1 = d2;
    v1 = enclosedVolume(phi, d1, frozen);
    if (std::fabs(d1) == maxOffset) break;
  }
  if (v1 != v0 && d1 != d0) area = (v0 - v1) / (d1 - d0);
  return d1;
}

}  // namespace nbflip
