#include "solver/levelset/LiquidVolume.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "solver/grid/ParallelLoops.h"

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

/// Kuhn's six tetrahedra: from corner 0 to corner 7 along the three axes in each order. Corner c
/// has offset (c & 1, c >> 1 & 1, c >> 2 & 1).
constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                             {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};

/// Fraction (0..1) of a brick where the piecewise linear function with these corner values is
/// negative.
double brickNegativeFraction(const double v[8]) {
  const auto [mn, mx] = std::minmax_element(v, v + 8);
  if (*mx < 0.0) return 1.0;
  if (*mn >= 0.0) return 0.0;
  double fraction = 0.0;
  for (const auto& t : kTets) {
    const double tv[4] = {v[t[0]], v[t[1]], v[t[2]], v[t[3]]};
    fraction += tetrahedronNegativeFraction(tv);
  }
  return fraction / 6.0;
}

/// Brick b along one axis spans the centres of cells b - 1 and b (clamped to the grid, so the
/// first and last bricks are half bricks reaching the domain's faces).
struct BrickAxis {
  int n;
  double h;
  int lowCell(int b) const { return std::max(b - 1, 0); }
  int highCell(int b) const { return std::min(b, n - 1); }
  double width(int b) const { return b == 0 || b == n ? 0.5 * h : h; }
};

/// lowest and highest of v[x0 .. x1], both NaN if one is. Four running minima and maxima and a
/// bitwise NaN flag: one of each was a chain of dependent, branchy instructions. Without a NaN
/// the extremes are the same in any order.
void rowRange(const float* v, int x0, int x1, float& lowest, float& highest) {
  std::array<float, 4> lo, hi;
  lo.fill(v[x0]);
  hi.fill(v[x0]);
  unsigned nan = 0;
  int i = x0;
  for (; i + 3 <= x1; i += 4)
    for (int l = 0; l < 4; ++l) {
      const float x = v[i + l];
      lo[static_cast<std::size_t>(l)] = std::min(lo[static_cast<std::size_t>(l)], x);
      hi[static_cast<std::size_t>(l)] = std::max(hi[static_cast<std::size_t>(l)], x);
      nan |= static_cast<unsigned>(x != x);
    }
  for (; i <= x1; ++i) {
    lo[0] = std::min(lo[0], v[i]);
    hi[0] = std::max(hi[0], v[i]);
    nan |= static_cast<unsigned>(v[i] != v[i]);
  }
  lowest = nan ? std::numeric_limits<float>::quiet_NaN()
               : std::min(std::min(lo[0], lo[1]), std::min(lo[2], lo[3]));
  highest = nan ? std::numeric_limits<float>::quiet_NaN()
                : std::max(std::max(hi[0], hi[1]), std::max(hi[2], hi[3]));
}

/// The lowest and highest phi of each row of cells (j, k) in [y0, y1] x [z0, z1] over cells
/// x0 .. x1, at (j - y0) + (y1 - y0 + 1)(k - z0); a row holding a NaN gets NaN in both, which
/// fails every comparison, so the screens that read these (a row of bricks all empty or all
/// full) never pass a row with a NaN and its bricks are read one by one.
void rowRanges(const CellField& phi, int x0, int x1, int y0, int y1, int z0, int z1,
               std::vector<float>& lowest, std::vector<float>& highest) {
  const std::size_t rowsY = static_cast<std::size_t>(y1 - y0 + 1);
  lowest.resize(rowsY * static_cast<std::size_t>(z1 - z0 + 1));
  highest.resize(lowest.size());
  tbb::parallel_for(tbb::blocked_range<int>(z0, z1 + 1), [&](const auto& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = y0; j <= y1; ++j) {
        const std::size_t row = static_cast<std::size_t>(j - y0) + rowsY * (k - z0);
        rowRange(&phi(0, j, k), x0, x1, lowest[row], highest[row]);
      }
  });
}

/// Sums over the bricks [lo, hi] (inclusive brick indices): per z-plane partial sums added in
/// order, so the result does not depend on the number of threads. A row of bricks that the
/// rows of its corners show empty adds nothing and is skipped, and one they show full adds each
/// brick's whole volume in the same order as the brick loop: the same sum, without reading eight
/// corners per brick of the air and the deep liquid (2.4 ms per frame's stats on basin_dam 64^3).
double sumBricks(const CellField& phi, const Vec3i& lo, const Vec3i& hi) {
  if (phi.location() != Location::CellCenter)
    throw std::invalid_argument("enclosedVolume: phi must be cell-centred");
  if ((hi.array() < lo.array()).any()) return 0.0;
  const Vec3i n = phi.dims();
  const double h = phi.geometry().h;
  const BrickAxis ax{n.x(), h}, ay{n.y(), h}, az{n.z(), h};
  // The cell rows and x range the bricks' corners read.
  const int x0 = ax.lowCell(lo.x()), x1 = ax.highCell(hi.x());
  const int y0 = ay.lowCell(lo.y()), y1 = ay.highCell(hi.y());
  const int z0 = az.lowCell(lo.z()), z1 = az.highCell(hi.z());
  std::vector<float> lowest, highest;
  rowRanges(phi, x0, x1, y0, y1, z0, z1, lowest, highest);
  const auto row = [&](int j, int k) {
    return static_cast<std::size_t>(j - y0) + static_cast<std::size_t>(y1 - y0 + 1) * (k - z0);
  };
  std::vector<double> planes(static_cast<std::size_t>(hi.z() - lo.z() + 1), 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(lo.z(), hi.z() + 1), [&](const auto& r) {
    for (int bz = r.begin(); bz < r.end(); ++bz) {
      const int cz0 = az.lowCell(bz), cz1 = az.highCell(bz);
      double plane = 0.0;
      for (int by = lo.y(); by <= hi.y(); ++by) {
        const int cy0 = ay.lowCell(by), cy1 = ay.highCell(by);
        const std::size_t corners[4] = {row(cy0, cz0), row(cy1, cz0), row(cy0, cz1), row(cy1, cz1)};
        bool empty = true, full = true;
        for (const std::size_t c : corners) {
          empty = empty && lowest[c] >= 0.0f;
          full = full && highest[c] < 0.0f;
        }
        if (empty) continue;  // every brick's fraction is 0
        for (int bx = lo.x(); bx <= hi.x(); ++bx) {
          const double weight = ax.width(bx) * ay.width(by) * az.width(bz);
          if (full) {
            plane += 1.0 * weight;  // fraction 1, as brickNegativeFraction gives it
            continue;
          }
          const int cx0 = ax.lowCell(bx), cx1 = ax.highCell(bx);
          double v[8];
          for (int c = 0; c < 8; ++c)
            v[c] = phi(c & 1 ? cx1 : cx0, c & 2 ? cy1 : cy0, c & 4 ? cz1 : cz0);
          const double fraction = brickNegativeFraction(v);
          if (fraction > 0.0) plane += fraction * weight;
        }
      }
      planes[static_cast<std::size_t>(bz - lo.z())] = plane;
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

double enclosedVolume(const CellField& phi) {
  return sumBricks(phi, Vec3i::Zero(), phi.dims());
}

double enclosedVolumeNear(const CellField& phi, const Vec3i& lo, const Vec3i& hi) {
  // Bricks lo .. hi + 1 are the ones with a corner in cells lo .. hi.
  const Vec3i n = phi.dims();
  if ((hi.array() < lo.array()).any()) return 0.0;
  const Vec3i blo = lo.cwiseMax(0), bhi = (hi + Vec3i::Ones()).cwiseMin(n);
  return sumBricks(phi, blo, bhi);
}

}  // namespace nbflip

namespace nbflip {

double ShiftedVolume::measure(const CellField& phi, double reach, const CellFlags* frozen) {
  if (phi.location() != Location::CellCenter)
    throw std::invalid_argument("ShiftedVolume: phi must be cell-centred");
  reach_ = std::max(reach, 0.0);
  const Vec3i n = phi.dims();
  const double h = phi.geometry().h;
  const BrickAxis ax{n.x(), h}, ay{n.y(), h}, az{n.z(), h};
  const std::size_t planeCount = static_cast<std::size_t>(n.z() + 1);
  const std::size_t nx = static_cast<std::size_t>(n.x());
  fixedPlanes_.assign(planeCount, 0.0);
  planes_.resize(planeCount);
  sums_.assign(planeCount, 0.0);
  columns_.resize(2 * nx * planeCount);
  const float r = static_cast<float>(reach_);
  // Each row of cells' min and max (NaN rows get NaN, which no screen below passes): a row of
  // bricks whose four rows of corners are all beyond the reach is empty, or full, as a whole,
  // without its columns being looked at. Far from the surface that is most of the box.
  rowRanges(phi, 0, n.x() - 1, 0, n.y() - 1, 0, n.z() - 1, rowMin_, rowMax_);
  // A full row of bricks adds the widths in the order the brick loop does.
  double fullRowWidth = 0.0;
  for (int bx = 0; bx <= n.x(); ++bx)
    fullRowWidth += ax.width(bx);
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z() + 1), [&](const auto& range) {
    for (int bz = range.begin(); bz < range.end(); ++bz) {
      const auto z = static_cast<std::size_t>(bz);
      std::vector<Brick>& kept = planes_[z];
      kept.clear();
      // Most bricks are far from the surface: screen them by the min and max over each column
      // of four cells (x fixed) before reading any brick's corners one by one.
      float* colMin = columns_.data() + 2 * nx * z;
      float* colMax = colMin + nx;
      const int z0 = az.lowCell(bz), z1 = az.highCell(bz);
      double fixed = 0.0, surface = 0.0;
      for (int by = 0; by <= n.y(); ++by) {
        const int y0 = ay.lowCell(by), y1 = ay.highCell(by);
        const double rowWeight = ay.width(by) * az.width(bz);
        const auto row = [&](int y, int zc) {
          return static_cast<std::size_t>(y) + static_cast<std::size_t>(n.y()) * zc;
        };
        const float lowest = std::min(std::min(rowMin_[row(y0, z0)], rowMin_[row(y1, z0)]),
                                      std::min(rowMin_[row(y0, z1)], rowMin_[row(y1, z1)]));
        const float highest = std::max(std::max(rowMax_[row(y0, z0)], rowMax_[row(y1, z0)]),
                                       std::max(rowMax_[row(y0, z1)], rowMax_[row(y1, z1)]));
        const bool known = !std::isnan(rowMin_[row(y0, z0)]) && !std::isnan(rowMin_[row(y1, z0)]) &&
                           !std::isnan(rowMin_[row(y0, z1)]) && !std::isnan(rowMin_[row(y1, z1)]);
        if (known && lowest > r) continue;  // every brick empty under every shift
        if (known && highest < -r) {        // every brick full under every shift
          fixed += fullRowWidth * rowWeight;
          continue;
        }
        for (int x = 0; x < n.x(); ++x) {
          const float a = phi(x, y0, z0), b = phi(x, y1, z0), c = phi(x, y0, z1),
                      d = phi(x, y1, z1);
          colMin[x] = std::min(std::min(a, b), std::min(c, d));
          colMax[x] = std::max(std::max(a, b), std::max(c, d));
        }
        double fullWidth = 0.0;
        for (int bx = 0; bx <= n.x(); ++bx) {
          const int x0 = ax.lowCell(bx), x1 = ax.highCell(bx);
          const float mx = std::max(colMax[x0], colMax[x1]);
          if (mx < -r) {  // full under every shift (frozen corners are inside as well)
            fullWidth += ax.width(bx);
            continue;
          }
          if (std::min(colMin[x0], colMin[x1]) > r) continue;  // empty under every shift
          Brick brick;
          double v[8];
          for (int k = 0; k < 8; ++k) {
            const int cx = k & 1 ? x1 : x0, cy = k & 2 ? y1 : y0, cz = k & 4 ? z1 : z0;
            brick.corner[k] = phi(cx, cy, cz);
            v[k] = brick.corner[k];
            if (frozen && (*frozen)(cx, cy, cz)) brick.frozen |= 1u << k;
          }
          const double weight = ax.width(bx) * rowWeight;
          brick.weight = static_cast<float>(weight);
          kept.push_back(brick);
          surface += brickNegativeFraction(v) * weight;
        }
        fixed += fullWidth * rowWeight;
      }
      fixedPlanes_[z] = fixed;
      sums_[z] = fixed + surface;
    }
  });
  measured_ = std::accumulate(sums_.begin(), sums_.end(), 0.0);
  return measured_;
}

double ShiftedVolume::at(double d) const {
  d = std::clamp(d, -reach_, reach_);
  std::vector<double>& sums = sums_;
  sums.assign(planes_.size(), 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, planes_.size()), [&](const auto& range) {
    for (std::size_t z = range.begin(); z < range.end(); ++z) {
      double sum = fixedPlanes_[z];
      for (const Brick& b : planes_[z]) {
        double v[8];
        for (int c = 0; c < 8; ++c)
          v[c] = b.corner[c] + (b.frozen >> c & 1 ? 0.0 : d);
        sum += brickNegativeFraction(v) * b.weight;
      }
      sums[z] = sum;
    }
  });
  return std::accumulate(sums.begin(), sums.end(), 0.0);
}

std::size_t ShiftedVolume::surfaceBricks() const {
  std::size_t count = 0;
  for (const auto& plane : planes_)
    count += plane.size();
  return count;
}

double offsetForVolume(const ShiftedVolume& volume, double target, double maxOffset,
                       double tolerance, double& area) {
  // Secant iterations on V(d), which falls monotonically in d at the rate of the surface area:
  // the first step with the caller's area (the last call's, which changes little from one
  // substep to the next; without one, a probe of a fiftieth of the reach, which is a hundredth of
  // a cell at the solver's half-cell reach).
  maxOffset = std::min(maxOffset, volume.reach());
  double d0 = 0.0, v0 = volume.measured();
  if (!(target > 0.0) || std::fabs(v0 - target) <= tolerance * target) return 0.0;
  double d1 = area > 0.0 ? std::clamp((v0 - target) / area, -maxOffset, maxOffset)
                         : (v0 > target ? 1.0 : -1.0) * 0.02 * maxOffset;
  if (d1 == 0.0) return 0.0;
  double v1 = volume.at(d1);
  for (int iter = 0; iter < 6 && std::fabs(v1 - target) > tolerance * target; ++iter) {
    if (v1 == v0) break;  // no surface to move (all liquid or all air within reach)
    area = (v0 - v1) / (d1 - d0);
    const double d2 = std::clamp(d1 + (target - v1) * (d1 - d0) / (v1 - v0), -maxOffset, maxOffset);
    d0 = d1;
    v0 = v1;
    d1 = d2;
    v1 = volume.at(d1);
    if (std::fabs(d1) == maxOffset) break;
  }
  if (v1 != v0 && d1 != d0) area = (v0 - v1) / (d1 - d0);
  return d1;
}

}  // namespace nbflip
