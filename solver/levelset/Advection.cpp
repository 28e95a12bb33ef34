// Semi-Lagrangian advection (Stam 1999) of grid fields with a midpoint (RK2) backtrace, and
// Ralston's third-order Runge-Kutta trace (Ralston 1962, the RK3 Bridson 2015 ch. 3 recommends)
// for points such as particles.
#include "solver/levelset/Advection.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

#include "solver/levelset/GridLoops.h"

namespace nbflip {
namespace {

// Trilinear sampling of one Field3<float> with Field3::interpolate's semantics (constant
// extension past the border), with the per-sample index arithmetic hoisted: advection samples
// the velocity nine times per point, and this is the inner loop of the step.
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
    int lo[3], hi[3];
    double w[3];
    for (int a = 0; a < 3; ++a) {
      const double q = std::clamp(world[a] * invH_ - shift_[a], 0.0, double(n_[a] - 1));
      lo[a] = std::min(static_cast<int>(q), n_[a] - 1);
      hi[a] = std::min(lo[a] + 1, n_[a] - 1);
      w[a] = q - lo[a];
    }
    const std::size_t x0 = lo[0], x1 = hi[0];
    const std::size_t y0 = sy_ * lo[1], y1 = sy_ * hi[1];
    const std::size_t z0 = sz_ * lo[2], z1 = sz_ * hi[2];
    auto edge = [&](std::size_t y, std::size_t z) {
      const double a = data_[x0 + y + z], b = data_[x1 + y + z];
      return a + (b - a) * w[0];
    };
    const double c0 = edge(y0, z0) + (edge(y1, z0) - edge(y0, z0)) * w[1];
    const double c1 = edge(y0, z1) + (edge(y1, z1) - edge(y0, z1)) * w[1];
    return c0 + (c1 - c0) * w[2];
  }

 private:
  const float* data_;
  Vec3i n_;
  std::size_t sy_, sz_;
  double invH_;
  Vec3d shift_;
};

class VelocitySampler {
 public:
  explicit VelocitySampler(const MacGrid& v) : u_(v.u()), v_(v.v()), w_(v.w()) {}
  Vec3d operator()(const Vec3d& x) const { return Vec3d(u_(x), v_(x), w_(x)); }

 private:
  Sampler u_, v_, w_;
};

Vec3d ralston3(const VelocitySampler& velocity, const Vec3d& x, double dt) {
  const Vec3d k1 = velocity(x);
  const Vec3d k2 = velocity(x - 0.5 * dt * k1);
  const Vec3d k3 = velocity(x - 0.75 * dt * k2);
  return x - dt * ((2.0 / 9.0) * k1 + (3.0 / 9.0) * k2 + (4.0 / 9.0) * k3);
}

// The midpoint (RK2) backtrace for grid advection: two velocity samples instead of Ralston's
// three. The grid fields NB-FLIP advects are smooth (the deep interior's velocity, a signed
// distance), where second order is as accurate as the trilinear sampling that follows, and this
// is the largest cost of advect_grid; particles keep the third-order trace.
Vec3d midpoint2(const VelocitySampler& velocity, const Vec3d& x, double dt) {
  const Vec3d k1 = velocity(x);
  return x - dt * velocity(x - 0.5 * dt * k1);
}

void advectOne(const Field3<float>& src, const VelocitySampler& velocity, double dt,
               Field3<float>& dst, const AdvectionRegion* region) {
  if (&src == &dst) throw std::runtime_error("advect: src and dst must be different fields");
  if (dst.dims() != src.dims() || dst.location() != src.location() ||
      dst.geometry().h != src.geometry().h || dst.geometry().origin != src.geometry().origin)
    dst = Field3<float>(src.geometry(), src.location());
  const Sampler sample(src);
  // The region's phi at a sample: on the cell centres and faces of phi's own grid it is the cell
  // value or the mean of two (exactly the trilinear value, far cheaper); anywhere else trilinear.
  const int faceAxis = dst.location() == Location::FaceX   ? 0
                       : dst.location() == Location::FaceY ? 1
                       : dst.location() == Location::FaceZ ? 2
                                                           : -1;
  const bool sameGrid = region && region->phi.location() == Location::CellCenter &&
                        region->phi.geometry().h == dst.geometry().h &&
                        region->phi.geometry().origin == dst.geometry().origin &&
                        region->phi.geometry().cells == dst.geometry().cells &&
                        (faceAxis >= 0 || dst.location() == Location::CellCenter);
  auto regionPhi = [&](int i, int j, int k, const Vec3d& x) -> float {
    if (!sameGrid) return region->phi.interpolate(x);
    return faceAxis >= 0 ? cellFieldAtFace(region->phi, faceAxis, i, j, k) : region->phi(i, j, k);
  };
  parallelForRows(dst.dims(), [&](int j, int k) {
    for (int i = 0; i < dst.dims().x(); ++i) {
      const Vec3d x = dst.position(i, j, k);
      if (region && regionPhi(i, j, k, x) >= region->maxPhi) {
        dst(i, j, k) = src(i, j, k);
        continue;
      }
      dst(i, j, k) = static_cast<float>(sample(midpoint2(velocity, x, dt)));
    }
  });
}

void requireFinite(double dt, const char* who) {
  if (!std::isfinite(dt))
    throw std::runtime_error(std::string(who) + ": dt must be finite, got " + std::to_string(dt));
}

}  // namespace

Vec3d backtrace(const MacGrid& velocity, const Vec3d& x, double dt) {
  return ralston3(VelocitySampler(velocity), x, dt);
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
