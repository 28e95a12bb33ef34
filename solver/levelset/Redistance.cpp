// Redistancing of a level set to a signed distance within a narrow band, by closest-point
// propagation (Tsai 2002, "Rapid and accurate computation of the distance function using grids";
// Bridson 2015, ch. 4). Cells next to a sign change get the closest point and normal of the
// linearised zero crossing. Every other band cell adopts, among the interface points its 26
// neighbours carry, the nearest one, and measures its distance to that point's tangent plane.
// Unlike a first-order eikonal solver the error does not grow away from the interface.
#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/ParallelLoops.h"
#include "solver/levelset/LevelSet.h"
#include "solver/levelset/LevelSetWorkspace.h"

namespace nbflip {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kHuge = 1e30;

bool inside(float v) {
  return v < 0.0f;
}

bool hasSignChange(const CellField& phi, int i, int j, int k) {
  const float v = phi(i, j, k);
  const bool in = inside(v);
  const Vec3i& n = phi.dims();
  const std::size_t c = phi.index(i, j, k);
  const std::size_t sy = static_cast<std::size_t>(n.x()), sz = sy * n.y();
  return (i > 0 && inside(phi[c - 1]) != in) || (i + 1 < n.x() && inside(phi[c + 1]) != in) ||
         (j > 0 && inside(phi[c - sy]) != in) || (j + 1 < n.y() && inside(phi[c + sy]) != in) ||
         (k > 0 && inside(phi[c - sz]) != in) || (k + 1 < n.z() && inside(phi[c + sz]) != in) ||
         v == 0.0f;
}

// Closest point (in cell units, cell (i,j,k) centred at (i,j,k) + 1/2) of an interface cell on
// the zero crossing, from two distance estimates that are both exact for a plane whatever the
// slope of phi: |phi| / |grad phi| (central differences), and the distance to the plane through
// the linear-interpolation crossings found along the axes, which stays sane where the gradient
// vanishes (thin sheets, kinks). Neither can undershoot a plane's distance, so the smaller wins.
using SurfacePoint = LevelSetWorkspace::Buffers::SurfacePoint;

SurfacePoint interfacePoint(const CellField& phi, int i, int j, int k) {
  const Vec3d centre = Vec3d(i, j, k).array() + 0.5;
  // Infinite values (an unknown "far" side) act as very large ones: a crossing next to them
  // sits at the finite cell.
  auto value = [&](int x, int y, int z) {
    return std::clamp(static_cast<double>(phi(x, y, z)), -kHuge, kHuge);
  };
  const double a = value(i, j, k);
  const double h = phi.geometry().h;
  Vec3d toPlane = Vec3d::Zero();  // sum_a sigma_a / t_a e_a over axes with a crossing
  Vec3d grad = Vec3d::Zero();     // per cell
  const Vec3i c(i, j, k);
  for (int axis = 0; axis < 3; ++axis) {
    double side[2] = {a, a}, span = 0.0, nearest = kInf;
    int dir = 0;
    for (int s = 0; s < 2; ++s) {
      Vec3i q = c;
      q[axis] += s == 0 ? -1 : 1;
      if (!phi.inBounds(q.x(), q.y(), q.z())) continue;
      const double b = value(q.x(), q.y(), q.z());
      side[s] = b;
      span += 1.0;
      if (inside(static_cast<float>(a)) != inside(static_cast<float>(b))) {
        const double t = a / (a - b);
        if (t < nearest) {
          nearest = t;
          dir = s == 0 ? -1 : 1;
        }
      }
    }
    if (dir != 0) toPlane[axis] = dir / nearest;
    if (span > 0.0) grad[axis] = (side[1] - side[0]) / (span * h);
  }
  const double g2 = grad.squaredNorm();
  const Vec3d gradNormal = g2 > 0.0 ? Vec3d(grad / std::sqrt(g2)) : Vec3d::Zero();
  if (a == 0.0) return {centre.cast<float>(), gradNormal.cast<float>()};
  // toPlane points from the centre to the crossing plane, i.e. towards the other sign.
  const double p2 = toPlane.squaredNorm();
  const Vec3d planeNormal = (a > 0.0 ? -1.0 : 1.0) * toPlane / std::sqrt(p2);
  const double byPlane = 1.0 / std::sqrt(p2);
  const double byGradient = g2 > 0.0 ? std::fabs(a) / (h * std::sqrt(g2)) : kInf;
  // The plane through the axis crossings misses the normal components of the axes without a
  // crossing; the gradient has them all, unless it disagrees with the plane (a kink or a sheet
  // thinner than a cell, where central differences average opposite slopes).
  const Vec3d nrm = gradNormal.dot(planeNormal) > 0.5 ? gradNormal : planeNormal;
  const double d = std::min(byPlane, byGradient);
  return {(centre - (a > 0.0 ? d : -d) * nrm).cast<float>(), nrm.cast<float>()};
}

// Distance (cell units) from x to the surface near interface point p: to p's tangent plane,
// exact for a plane and off by (lateral offset)^2 / 2R on a sphere of radius R, while the
// distance to p itself would be off by (lateral offset)^2 / 2d. Past kLateral cells of lateral
// offset (farther than the interface points' own spacing) the tangent plane no longer stands for
// the nearest surface (an edge or a corner does), and the offset beyond it counts in full.
constexpr float kLateral = 0.75f;

float surfaceDistance(const Vec3f& x, const SurfacePoint& p) {
  const Vec3f r = x - p.x;
  const float t = std::fabs(r.dot(p.normal));
  const float lateral = std::sqrt(std::max(0.0f, r.squaredNorm() - t * t));
  const float excess = std::max(0.0f, lateral - kLateral);
  return std::sqrt(t * t + excess * excess);
}

Vec3f cellCentre(const Vec3i& q) {
  return (q.cast<float>().array() + 0.5f).matrix();
}

// The 26 neighbours of a cell on a grid of given dims: linear index steps and centre offsets,
// in the order of forEach26's loops.
struct Neighbours26 {
  std::array<std::ptrdiff_t, 26> step{};
  std::array<Vec3f, 26> offset{};

  explicit Neighbours26(const Vec3i& n) {
    const std::ptrdiff_t sy = n.x(), sz = static_cast<std::ptrdiff_t>(n.x()) * n.y();
    int m = 0;
    for (int dk = -1; dk <= 1; ++dk)
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          if ((di | dj | dk) == 0) continue;
          step[m] = di + sy * dj + sz * dk;
          offset[m] = Vec3f(float(di), float(dj), float(dk));
          ++m;
        }
  }
};

// Calls visit(m, x) for every in-grid 26-neighbour of cell q (linear index c): its linear
// index m and its centre x. Cells off the grid's sides (the usual case) need no bounds tests.
template <class Visit>
void forEach26(const Vec3i& q, std::size_t c, const Vec3i& n, const Neighbours26& nb,
               const Visit& visit) {
  if (q.x() > 0 && q.y() > 0 && q.z() > 0 && q.x() + 1 < n.x() && q.y() + 1 < n.y() &&
      q.z() + 1 < n.z()) {
    const Vec3f centre = cellCentre(q);
    for (int m = 0; m < 26; ++m)
      visit(static_cast<std::size_t>(static_cast<std::ptrdiff_t>(c) + nb.step[m]),
            Vec3f(centre + nb.offset[m]));
    return;
  }
  const std::ptrdiff_t sy = n.x(), sz = static_cast<std::ptrdiff_t>(n.x()) * n.y();
  for (int dk = -1; dk <= 1; ++dk) {
    if (q.z() + dk < 0 || q.z() + dk >= n.z()) continue;
    for (int dj = -1; dj <= 1; ++dj) {
      if (q.y() + dj < 0 || q.y() + dj >= n.y()) continue;
      for (int di = -1; di <= 1; ++di) {
        if ((di | dj | dk) == 0 || q.x() + di < 0 || q.x() + di >= n.x()) continue;
        visit(static_cast<std::size_t>(static_cast<std::ptrdiff_t>(c) + di + sy * dj + sz * dk),
              cellCentre(Vec3i(q.x() + di, q.y() + dj, q.z() + dk)));
      }
    }
  }
}

// A band cell's choice packed so that the nearer point, then the lower index, compares smaller:
// the squared distance (>= 0, whose float bits order like the values) above the point index.
// Choosing the nearest is then an atomic minimum, which gives the same result in any order.
using Choice = std::uint64_t;
constexpr Choice kUnreached = ~Choice{0};

Choice makeChoice(float reach2, std::int32_t point) {
  return (Choice{std::bit_cast<std::uint32_t>(reach2)} << 32) | static_cast<std::uint32_t>(point);
}
std::int32_t pointOf(Choice c) {
  return static_cast<std::int32_t>(c & 0xffffffffu);
}

using Offer = LevelSetWorkspace::Buffers::Offer;

// Keeps `offered` as cell m's choice if it is nearer than the one held and, the first time m's
// choice changes in this sweep, lists m in `mine`. With Shared (other threads offer at the same
// time) keeping the minimum is an atomic compare-exchange, while the claim is a relaxed load and
// store that two threads may both pass: m is then listed twice, and its second offer in the
// next sweep changes nothing (keeping the nearer point is idempotent), so the result is the same.
// On one thread plain loads and stores do it: the locked instructions were a quarter of a
// sweep's time.
template <bool Shared>
void offer(Choice& held, std::int32_t& stamp, Choice current, Choice offered, std::int32_t now,
           std::size_t m, std::vector<std::size_t>& mine) {
  if constexpr (Shared) {
    std::atomic_ref<Choice> slot(held);
    bool stored = false;
    while (!stored && offered < current)
      stored = slot.compare_exchange_weak(current, offered, std::memory_order_relaxed);
    if (!stored) return;  // held already, or a nearer point got there first
    std::atomic_ref<std::int32_t> claim(stamp);
    if (claim.load(std::memory_order_relaxed) == now) return;
    claim.store(now, std::memory_order_relaxed);
  } else {
    if (!(offered < current)) return;
    held = offered;
    if (stamp == now) return;
    stamp = now;
  }
  mine.push_back(m);
}

// One Jacobi sweep of closest-point propagation: every cell that changed in the previous sweep
// offers its point to its 26 neighbours, which keep it if it is nearer than theirs. The offers
// carry the points of the previous sweep, so the sweep reads only old choices. Returns the cells
// whose choice changed, with their new points. A cell no point reached yet accepts one only while
// growing: propagation reaches ring L (L-infinity distance L from the interface) at sweep L, so
// this bounds the band; each side of the surface (phi's sign, which redistancing never changes)
// grows for its own number of sweeps.
void sweep(const std::vector<Offer>& offers, const CellField& phi,
           const std::vector<SurfacePoint>& points, const std::vector<unsigned char>& fixed,
           std::vector<Choice>& choice, std::vector<std::int32_t>& stamp, std::int32_t now,
           bool growingInside, bool growingOutside,
           tbb::enumerable_thread_specific<std::vector<std::size_t>>& claimed,
           std::vector<Offer>& changed) {
  const Vec3i& n = phi.dims();
  const Neighbours26 neighbours(n);
  for (auto& mine : claimed)
    mine.clear();
  const auto offersOf = [&]<bool Shared>(std::size_t begin, std::size_t end,
                                         std::vector<std::size_t>& mine) {
    for (std::size_t f = begin; f < end; ++f) {
      const Offer& o = offers[f];
      const Vec3f& p = points[o.point].x;
      forEach26(unflatten(o.cell, n), o.cell, n, neighbours, [&](std::size_t m, const Vec3f& x) {
        if (fixed[m]) return;
        Choice current;
        if constexpr (Shared)
          current = std::atomic_ref<Choice>(choice[m]).load(std::memory_order_relaxed);
        else
          current = choice[m];
        if (current == kUnreached && !(inside(phi[m]) ? growingInside : growingOutside)) return;
        const Choice offered = makeChoice((p - x).squaredNorm(), o.point);
        offer<Shared>(choice[m], stamp[m], current, offered, now, m, mine);
      });
    }
  };
  if (availableThreads() == 1) {
    offersOf.template operator()<false>(0, offers.size(), claimed.local());
  } else {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, offers.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        offersOf.template operator()<true>(r.begin(), r.end(), claimed.local());
                      });
  }
  changed.clear();
  for (const auto& mine : claimed)
    for (std::size_t c : mine)
      changed.push_back({c, pointOf(choice[c])});
}

// What a row of cells holds, from one pass over its values: which signs (inside() or not), a
// zero or a NaN, and whether every value is already its side's clamp. A row that cannot hold a
// sign change (one sign, no zero, and its four neighbouring rows not of the other sign) needs no
// look for interface cells, and a row at the clamp that no sweep reached is left as it is by the
// final pass: in the air far from the liquid, most of the box.
enum RowSummary : unsigned char {
  kHasInside = 1,
  kHasOutside = 2,
  kHasZero = 4,
  kHasNaN = 8,
  kAllClamped = 16,
};

/// The summary of one row of nx values. Integer flags combined bitwise, not bools through ||
/// and &&, in a call of its own: so the loop vectorises (it runs over every row of the box,
/// 3 ms per substep at 128^3 as scalar code, which it was inside summariseRows' lambda).
[[gnu::noinline]] unsigned char summariseRow(const float* __restrict v, int nx, float insideLimit,
                                             float outsideLimit) {
  unsigned in = 0, out = 0, zero = 0, nan = 0, clamped = 1;
  for (int i = 0; i < nx; ++i) {
    const float x = v[i];
    const unsigned cellInside = inside(x);
    const float clamp = cellInside ? -insideLimit : outsideLimit;
    in |= cellInside;
    out |= cellInside ^ 1u;
    zero |= static_cast<unsigned>(x == 0.0f);
    nan |= static_cast<unsigned>(x != x);
    clamped &= static_cast<unsigned>(x == clamp);
  }
  return static_cast<unsigned char>((in ? kHasInside : 0) | (out ? kHasOutside : 0) |
                                    (zero ? kHasZero : 0) | (nan ? kHasNaN : 0) |
                                    (clamped ? kAllClamped : 0));
}

void summariseRows(const CellField& phi, float insideLimit, float outsideLimit,
                   std::vector<unsigned char>& summary) {
  const Vec3i n = phi.dims();
  summary.resize(static_cast<std::size_t>(n.y()) * n.z());
  parallelForRows(n, [&](int j, int k) {
    summary[static_cast<std::size_t>(j + n.y() * k)] =
        summariseRow(&phi(0, j, k), n.x(), insideLimit, outsideLimit);
  });
}

// Whether row (j, k) can hold a cell with a sign change (hasSignChange), from the summaries.
bool mayHoldSignChange(const std::vector<unsigned char>& summary, const Vec3i& n, int j, int k) {
  const unsigned char own = summary[static_cast<std::size_t>(j + n.y() * k)];
  if ((own & kHasZero) || ((own & kHasInside) && (own & kHasOutside))) return true;
  // One sign: a neighbouring row holding the other one.
  const unsigned char other = (own & kHasInside) ? kHasOutside : kHasInside;
  const auto differs = [&](int jj, int kk) {
    return jj >= 0 && jj < n.y() && kk >= 0 && kk < n.z() &&
           (summary[static_cast<std::size_t>(jj + n.y() * kk)] & other);
  };
  return differs(j - 1, k) || differs(j + 1, k) || differs(j, k - 1) || differs(j, k + 1);
}

}  // namespace

RedistanceResult redistance(CellField& phi, int bandCells, LevelSetWorkspace& workspace) {
  if (bandCells < 1)
    throw std::runtime_error("redistance: bandCells must be >= 1, got " +
                             std::to_string(bandCells));
  return redistance(phi, RedistanceBand{bandCells, bandCells}, workspace);
}

RedistanceResult redistance(CellField& phi, RedistanceBand band, LevelSetWorkspace& workspace) {
  if (phi.location() != Location::CellCenter)
    throw std::runtime_error("redistance: phi must be a cell-centred field");
  if (band.inside < 1 || band.outside < 1)
    throw std::runtime_error("redistance: the band must be >= 1 cell on each side, got " +
                             std::to_string(band.inside) + " inside and " +
                             std::to_string(band.outside) + " outside");
  const Vec3i n = phi.dims();
  const std::size_t cellCount = phi.size();
  const double h = phi.geometry().h;
  const float insideLimit = static_cast<float>(band.inside * h);
  const float outsideLimit = static_cast<float>(band.outside * h);
  if (cellCount >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::runtime_error("redistance: more than 2^31 cells");
  RedistanceResult result;
  LevelSetWorkspace::Buffers& ws = workspace.buffers();

  std::vector<unsigned char>& summary = ws.rowSummary;
  summariseRows(phi, insideLimit, outsideLimit, summary);
  const std::size_t rowCount = summary.size();
  for (std::size_t row = 0; row < rowCount; ++row) {
    if (!(summary[row] & kHasNaN)) continue;
    const int j = static_cast<int>(row % static_cast<std::size_t>(n.y()));
    const int k = static_cast<int>(row / static_cast<std::size_t>(n.y()));
    int i = 0;
    while (!std::isnan(phi(i, j, k)))
      ++i;
    throw std::runtime_error("redistance: phi is NaN at cell (" + std::to_string(i) + ", " +
                             std::to_string(j) + ", " + std::to_string(k) + ")");
  }
  std::vector<unsigned char>& reached = ws.rowReached;
  if (reached.size() != rowCount) reached.assign(rowCount, 0);

  // choice and fixed hold "unreached" and 0 between calls (the final pass restores them); a grid
  // of another size starts them afresh.
  std::vector<Choice>& choice = ws.choice;
  std::vector<unsigned char>& fixed = ws.fixed;
  std::vector<std::int32_t>& stamp = ws.stamp;
  if (choice.size() != cellCount) {
    choice.assign(cellCount, kUnreached);
    fixed.assign(cellCount, 0);
    stamp.assign(cellCount, 0);
    ws.lastStamp = 0;
  }
  // Stamps only grow, so those of earlier calls never equal this call's; restart long before
  // they could overflow (a call takes tens of sweeps).
  if (ws.lastStamp > std::numeric_limits<std::int32_t>::max() / 2) {
    std::fill(stamp.begin(), stamp.end(), 0);
    ws.lastStamp = 0;
  }

  std::vector<std::size_t>& surface = ws.surface;
  gatherSamplesAmong(
      n,
      [&](int j, int k, const auto& test) {
        if (!mayHoldSignChange(summary, n, j, k)) return;
        for (int i = 0; i < n.x(); ++i)
          test(i);
      },
      [&](int i, int j, int k, std::size_t) { return hasSignChange(phi, i, j, k); }, ws.rowOffset,
      surface);
  std::vector<SurfacePoint>& points = ws.points;
  std::vector<Offer>& offers = ws.offers;
  points.resize(surface.size());
  offers.resize(surface.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, surface.size()),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t m = r.begin(); m < r.end(); ++m) {
                        const Vec3i q = unflatten(surface[m], n);
                        const auto id = static_cast<std::int32_t>(m);
                        points[m] = interfacePoint(phi, q.x(), q.y(), q.z());
                        choice[surface[m]] = makeChoice(0.0f, id);
                        fixed[surface[m]] = 1;
                        offers[m] = {surface[m], id};
                      }
                    });
  result.interfaceCells = surface.size();

  // Sweeps until no choice changes: first the front growing one ring per sweep, then the cells
  // still finding nearer points. Only changed cells do work, so a cell costs a few visits.
  const std::size_t nx = static_cast<std::size_t>(n.x());
  while (!offers.empty()) {
    // Every cell a sweep reaches offers its point in the next one (the interface cells in the
    // first), so these are all the rows the final pass must compute.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, offers.size(), 4096),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t f = r.begin(); f < r.end(); ++f)
                          std::atomic_ref<unsigned char>(reached[offers[f].cell / nx])
                              .store(1, std::memory_order_relaxed);
                      });
    ++result.sweeps;
    sweep(offers, phi, points, fixed, choice, stamp, ws.lastStamp + result.sweeps,
          result.sweeps <= band.inside, result.sweeps <= band.outside, ws.claimed, ws.changed);
    offers.swap(ws.changed);
  }
  ws.lastStamp += result.sweeps;

  result.solvedCells = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, n.y() * n.z()), std::size_t{0},
      [&](const tbb::blocked_range<int>& rows, std::size_t count) {
        for (int row = rows.begin(); row < rows.end(); ++row) {
          // A row no sweep reached ends at the clamps; one holding them already stays.
          const std::size_t r = static_cast<std::size_t>(row);
          const bool wasReached = reached[r] != 0;
          reached[r] = 0;
          if (!wasReached && (summary[r] & kAllClamped)) continue;
          const int j = row % n.y(), k = row / n.y();
          for (int i = 0; i < n.x(); ++i) {
            const std::size_t c = phi.index(i, j, k);
            const float limit = inside(phi[c]) ? insideLimit : outsideLimit;
            float d = limit;
            if (choice[c] != kUnreached) {
              const SurfacePoint& p = points[pointOf(choice[c])];
              d = std::min(limit,
                           static_cast<float>(h * surfaceDistance(cellCentre(Vec3i(i, j, k)), p)));
              count += !fixed[c];
              choice[c] = kUnreached;
              fixed[c] = 0;
            }
            phi[c] = inside(phi[c]) ? -d : d;
          }
        }
        return count;
      },
      [](std::size_t a, std::size_t b) { return a + b; });
  return result;
}

RedistanceResult redistance(CellField& phi, int bandCells) {
  LevelSetWorkspace workspace;
  return redistance(phi, bandCells, workspace);
}

}  // namespace nbflip
