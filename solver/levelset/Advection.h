#pragma once
// Semi-Lagrangian advection of grid quantities (NB-FLIP's u^0 and phi^0) with a third-order
// Runge-Kutta backtrace through the velocity field.
#include "solver/grid/MacGrid.h"

namespace nbflip {

/// Position at time t - dt of the point that is at x at time t (Ralston's RK3 through
/// `velocity`, trilinear on each face component, constant past the grid border).
Vec3d backtrace(const MacGrid& velocity, const Vec3d& x, double dt);

/// dst(x) = src(backtrace(x)) at every sample of dst, trilinear, clamped to the grid. dst takes
/// src's geometry and location if it has another; it must not be src. Parallel over samples.
void advectScalar(const Field3<float>& src, const MacGrid& velocity, double dt, Field3<float>& dst);
/// dst = the MAC field `src` advected by `velocity` (component-wise, each at its faces).
void advectVelocity(const MacGrid& src, const MacGrid& velocity, double dt, MacGrid& dst);

}  // namespace nbflip
