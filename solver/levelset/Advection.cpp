// Semi-Lagrangian advection (Stam 1999) of grid fields with a midpoint (RK2) backtrace, and
// Ralston's third-order Runge-Kutta trace (Ralston 1962, the RK3 Bridson 2015 ch. 3 recommends)
// for points such as particles.
#include "solver/levelset/Advection.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver/grid/MacStencil.h"
#include "solver/grid/ParallelLoops.h"
#include "solver/grid/PointBatch.h"

namespace nbflip {
namespace {

// Trilinear sampling of one Field3<float> with Field3::interpolate's semantics, with the index
// arithmetic hoisted out of the per-sample work.
class Sampler {
 public:
  explicit Sampler(const Field3<float>& f)
      : data_(f.array().data()),
        n_(f.dims()),
        sy_(static_cast<std::size_t>(n_.x())),
        sz_(sy_ * n_.y()),
        invH_(1.0 / f.geometry().h),
        shift_(f.geometry().origin * invH_ + sampleOffset(f.location())) {}

  double operator()(const Vec3d& world) const {
    AxisStencil s[3];
    for (int a = 0; a < 3; ++a)
      s[a] = axisStencil(world[a] * invH_ - shift_[a], n_[a]);
    return trilinear(data_, sy_, sz_, s[0], s[1], s[2]);
  }
  /// The same at every lane's point, into out.
  void operator()(const PointLanes& world, double* out) const {
    AxisLanes s[3];
    for (int a = 0; a < 3; ++a) {
      double q[kLanes];
      for (int l = 0; l < kLanes; ++l)
        q[l] = world.x[a][l] * invH_ - shift_[a];
      axisLanes(q, n_[a], s[a]);
    }
    trilinearLanes(data_, sy_, sz_, s[0], s[1], s[2], out);
  }

 private:
  const float* data_;
  Vec3i n_;
  std::size_t sy_, sz_;
  double invH_;
  Vec3d shift_;
};

// The MAC velocity at a point; advection samples it up to nine times per point.
class VelocitySampler {
 public:
  explicit VelocitySampler(const MacGrid& v) : grid_(v), layout_(v.geometry()) {}
  Vec3d operator()(const Vec3d& x) const { return MacStencil(layout_, x).sample(layout_, grid_); }
  void operator()(const PointLanes& x, PointLanes& out) const {
    sampleMacLanes(layout_, grid_, x, out);
  }
  /// The velocity at the samples of row (j, k) of a field at `loc` on the velocity's own grid.
  RowOfSamplesVelocity atRowSamples(Location loc, int j, int k) const {
    return RowOfSamplesVelocity(layout_, grid_, loc, j, k);
  }
  const GridGeometry& geometry() const { return grid_.geometry(); }

 private:
  const MacGrid& grid_;
  MacLayout layout_;
};

Vec3d ralston3(const VelocitySampler& velocity, const Vec3d& x, double dt) {
  const Vec3d k1 = velocity(x);
  const Vec3d k2 = velocity(x - 0.5 * dt * k1);
  const Vec3d k3 = velocity(x - 0.75 * dt * k2);
  return x - dt * ((2.0 / 9.0) * k1 + (3.0 / 9.0) * k2 + (4.0 / 9.0) * k3);
}

/// The feet of the midpoint traces from points x with midpoints mid, and src sampled there
/// (NBFLIP_BATCH_KERNEL: the stencils' lane loops run 4 doubles per instruction where the CPU
/// has AVX2, 2 where it has only the baseline's SSE2).
NBFLIP_BATCH_KERNEL void traceFeet(const VelocitySampler& velocity, const Sampler& sample,
                                   const PointLanes& x, const PointLanes& mid, double dt,
                                   double* value) {
  PointLanes k2, foot;
  velocity(mid, k2);
  for (int a = 0; a < 3; ++a)
    for (int l = 0; l < kLanes; ++l)
      foot.x[a][l] = x.x[a][l] - dt * k2.x[a][l];
  sample(foot, value);
}

void advectOne(const Field3<float>& src, const VelocitySampler& velocity, double dt,
               Field3<float>& dst, const AdvectionRegion* region) {
  if (&src == &dst) throw std::runtime_error("advect: src and dst must be different fields");
  if (dst.geometry() != src.geometry() || dst.location() != src.location())
    dst = Field3<float>(src.geometry(), src.location());
  const Sampler sample(src);
  // The region's phi at a sample: on the cell centres and faces of phi's own grid it is the cell
  // value or the mean of two (exactly the trilinear value, far cheaper); anywhere else trilinear.
  const int faceAxis = dst.location() == Location::FaceX   ? 0
                       : dst.location() == Location::FaceY ? 1
                       : dst.location() == Location::FaceZ ? 2
                                                           : -1;
  const bool sameGrid = region && region->phi.location() == Location::CellCenter &&
                        region->phi.geometry() == dst.geometry() &&
                        (faceAxis >= 0 || dst.location() == Location::CellCenter);
  auto regionPhi = [&](int i, int j, int k, const Vec3d& x) -> float {
    if (!sameGrid) return region->phi.interpolate(x);
    return faceAxis >= 0 ? cellFieldAtFace(region->phi, faceAxis, i, j, k) : region->phi(i, j, k);
  };
  // The first velocity sample of the trace is at the sample itself; on the velocity's own grid
  // it comes from RowOfSamplesVelocity, without the general point's index arithmetic.
  const bool onVelocityGrid = velocity.geometry() == dst.geometry();
  const Location loc = dst.location();
  const ActiveTiles* tiles = sameGrid ? region->tiles : nullptr;
  if (tiles && tiles->cells() != region->phi.dims())
    throw std::runtime_error("advect: the region's tiles were built on another grid");
  // The midpoint (RK2) backtrace: two velocity samples instead of Ralston's three. The grid
  // fields NB-FLIP advects are smooth (the deep interior's velocity, a signed distance), where
  // second order is as accurate as the trilinear sampling that follows, and this is the largest
  // cost of advect_grid; particles keep the third-order trace. Samples to trace are collected
  // along a row and traced kLanes at a time (PointBatch.h): per lane the scalar arithmetic.
  const double halfDt = 0.5 * dt;
  const auto traceLanes = [&](const int* is, int count, int j, int k,
                              const RowOfSamplesVelocity* rowVelocity) {
    PointLanes x, mid;
    for (int l = 0; l < kLanes; ++l) {
      const int i = is[l < count ? l : 0];
      const Vec3d p = dst.position(i, j, k);
      const Vec3d k1 = rowVelocity ? (*rowVelocity)(i) : velocity(p);
      for (int a = 0; a < 3; ++a) {
        x.x[a][l] = p[a];
        mid.x[a][l] = p[a] - halfDt * k1[a];
      }
    }
    double value[kLanes];
    traceFeet(velocity, sample, x, mid, dt, value);
    for (int l = 0; l < count; ++l)
      dst(is[l], j, k) = static_cast<float>(value[l]);
  };
  // With tiles, a row's stretch of air tiles is a plain copy.
  forEachStretchByTile(
      dst.dims(), tiles,
      [&](int i0, int i1, int j, int k) {
        std::copy(&src(i0, j, k), &src(i0, j, k) + (i1 - i0), &dst(i0, j, k));
      },
      [&](int i0, int i1, int j, int k) {
        int pending[kLanes];
        int count = 0;
        const std::optional<RowOfSamplesVelocity> rowVelocity =
            onVelocityGrid ? std::optional(velocity.atRowSamples(loc, j, k)) : std::nullopt;
        const RowOfSamplesVelocity* firstSample = rowVelocity ? &*rowVelocity : nullptr;
        const auto queue = [&](int i) {
          pending[count++] = i;
          if (count == kLanes) {
            traceLanes(pending, count, j, k, firstSample);
            count = 0;
          }
        };
        if (!sameGrid) {
          for (int i = i0; i < i1; ++i) {
            if (region && regionPhi(i, j, k, dst.position(i, j, k)) >= region->maxPhi)
              dst(i, j, k) = src(i, j, k);
            else
              queue(i);
          }
        } else {
          // The stretch starts as a copy of src and the samples within the region are traced
          // over it. Their region phi is regionPhi's, read along the row (CellFieldAlongFaceRow)
          // with no per-sample index arithmetic: that arithmetic made the scan of every non-air
          // sample of four fields cost as much as the traces of the phi band (basin_dam 64^3,
          // advect_grid 13.2-13.5 -> 10.2-11.4 ms per substep, the same bits).
          std::copy(&src(i0, j, k), &src(i0, j, k) + (i1 - i0), &dst(i0, j, k));
          const Field3<float>& phi = region->phi;
          const float maxPhi = region->maxPhi;
          if (faceAxis >= 0) {
            const CellFieldAlongFaceRow faceRow(phi, faceAxis, j, k);
            for (int i = i0; i < i1; ++i)
              if (faceRow(i) < maxPhi) queue(i);
          } else {
            const float* cellRow = &phi(0, j, k);  // (j, k) is a row of cells here
            for (int i = i0; i < i1; ++i)
              if (cellRow[i] < maxPhi) queue(i);
          }
        }
        if (count > 0) traceLanes(pending, count, j, k, firstSample);
      });
}

/// ralston3 at every lane's point, into out (an NBFLIP_BATCH_KERNEL, as traceFeet), its first
/// stage k1 (the velocity at x) given by the caller or, when k1Given is null, sampled.
NBFLIP_BATCH_KERNEL void ralston3Lanes(const VelocitySampler& velocity, const PointLanes& x,
                                       const PointLanes* k1Given, double dt, PointLanes& out) {
  PointLanes k1, k2, k3, p;
  if (k1Given)
    k1 = *k1Given;
  else
    velocity(x, k1);
  const double half = 0.5 * dt, threeQuarters = 0.75 * dt;
  for (int a = 0; a < 3; ++a)
    for (int l = 0; l < kLanes; ++l)
      p.x[a][l] = x.x[a][l] - half * k1.x[a][l];
  velocity(p, k2);
  for (int a = 0; a < 3; ++a)
    for (int l = 0; l < kLanes; ++l)
      p.x[a][l] = x.x[a][l] - threeQuarters * k2.x[a][l];
  velocity(p, k3);
  for (int a = 0; a < 3; ++a)
    for (int l = 0; l < kLanes; ++l)
      out.x[a][l] = x.x[a][l] - dt * ((2.0 / 9.0) * k1.x[a][l] + (3.0 / 9.0) * k2.x[a][l] +
                                      (4.0 / 9.0) * k3.x[a][l]);
}

void requireFinite(double dt, const char* who) {
  if (!std::isfinite(dt))
    throw std::runtime_error(std::string(who) + ": dt must be finite, got " + std::to_string(dt));
}

}  // namespace

Vec3d backtrace(const MacGrid& velocity, const Vec3d& x, double dt) {
  return ralston3(VelocitySampler(velocity), x, dt);
}

void tracePoints(const MacGrid& velocity, double dt, std::vector<Vec3f>& points,
                 const std::vector<Vec3f>* startVelocity) {
  requireFinite(dt, "tracePoints");
  const VelocitySampler sampler(velocity);
  const std::size_t n = points.size();
  const std::size_t given = startVelocity ? startVelocity->size() : 0;
  if (given > n)
    throw std::runtime_error("tracePoints: " + std::to_string(given) + " start velocities for " +
                             std::to_string(n) + " points");
  const std::size_t batches = (n + kLanes - 1) / kLanes;
  // 256 batches (2048 points) per task, as forEachIndex's particle grain.
  forEachIndex(
      batches,
      [&](std::size_t b) {
        const std::size_t first = b * kLanes;
        const int count = static_cast<int>(std::min<std::size_t>(kLanes, n - first));
        const PointLanes x = loadLanes(points.data(), first, count);
        PointLanes out;
        if (first + static_cast<std::size_t>(count) <= given) {
          const PointLanes k1 = loadLanes(startVelocity->data(), first, count);
          ralston3Lanes(sampler, x, &k1, -dt, out);
        } else {
          ralston3Lanes(sampler, x, nullptr, -dt, out);
        }
        for (int l = 0; l < count; ++l)
          points[first + static_cast<std::size_t>(l)] =
              Vec3f(static_cast<float>(out.x[0][l]), static_cast<float>(out.x[1][l]),
                    static_cast<float>(out.x[2][l]));
      },
      256);
}

void advectScalar(const Field3<float>& src, const MacGrid& velocity, double dt, Field3<float>& dst,
                  const AdvectionRegion* region) {
  requireFinite(dt, "advectScalar");
  advectOne(src, VelocitySampler(velocity), dt, dst, region);
}

void advectVelocity(const MacGrid& src, const MacGrid& velocity, double dt, MacGrid& dst,
                    const AdvectionRegion* region) {
  requireFinite(dt, "advectVelocity");
  if (&src == &dst) throw std::runtime_error("advectVelocity: src and dst must be different grids");
  const VelocitySampler sampler(velocity);
  for (int a = 0; a < 3; ++a)
    advectOne(src[a], sampler, dt, dst[a], region);
}

}  // namespace nbflip
