// Semi-Lagrangian advection (Stam 1999) with Ralston's third-order Runge-Kutta backtrace
// (Ralston 1962, the RK3 Bridson 2015 sec. 3.1 recommends for tracing through grid velocities).
#include "solver/levelset/Advection.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "solver/levelset/GridLoops.h"

namespace nbflip {

Vec3d backtrace(const MacGrid& velocity, const Vec3d& x, double dt) {
  const Vec3d k1 = velocity.velocity(x);
  const Vec3d k2 = velocity.velocity(x - 0.5 * dt * k1);
  const Vec3d k3 = velocity.velocity(x - 0.75 * dt * k2);
  return x - dt * ((2.0 / 9.0) * k1 + (3.0 / 9.0) * k2 + (4.0 / 9.0) * k3);
}

void advectScalar(const Field3<float>& src, const MacGrid& velocity, double dt,
                  Field3<float>& dst) {
  if (!std::isfinite(dt))
    throw std::runtime_error("advectScalar: dt must be finite, got " + std::to_string(dt));
  if (&src == &dst) throw std::runtime_error("advectScalar: src and dst must be different fields");
  if (dst.dims() != src.dims() || dst.location() != src.location() ||
      dst.geometry().h != src.geometry().h || dst.geometry().origin != src.geometry().origin)
    dst = Field3<float>(src.geometry(), src.location());
  parallelForRows(dst.dims(), [&](int j, int k) {
    for (int i = 0; i < dst.dims().x(); ++i)
      dst(i, j, k) = src.interpolate(backtrace(velocity, dst.position(i, j, k), dt));
  });
}

void advectVelocity(const MacGrid& src, const MacGrid& velocity, double dt, MacGrid& dst) {
  if (&src == &dst) throw std::runtime_error("advectVelocity: src and dst must be different grids");
  for (int a = 0; a < 3; ++a)
    advectScalar(src[a], velocity, dt, dst[a]);
}

}  // namespace nbflip
