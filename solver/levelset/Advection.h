#pragma once
// Semi-Lagrangian advection of grid quantities (NB-FLIP's u^0 and phi^0) with a second-order
// backtrace through the velocity field, and the third-order trace particles move with.
#include <vector>

#include "solver/grid/ActiveTiles.h"
#include "solver/grid/MacGrid.h"

namespace nbflip {

/// Position at time t - dt of the point that is at x at time t (Ralston's RK3 through
/// `velocity`, trilinear on each face component, constant past the grid border).
Vec3d backtrace(const MacGrid& velocity, const Vec3d& x, double dt);

/// points[p] = backtrace(velocity, points[p], -dt) for every p (forward by dt), bit for bit, in
/// batches of points traced together (PointBatch.h). Parallel over batches. startVelocity, if
/// given, holds the velocity at the first startVelocity->size() points as MacStencil::sample
/// gives it (the last grid-to-particle transfer's Particles::sampledVelocity): the trace's first
/// stage is read from it there instead of sampled, the same bits for a third fewer samples.
void tracePoints(const MacGrid& velocity, double dt, std::vector<Vec3f>& points,
                 const std::vector<Vec3f>* startVelocity = nullptr);

/// Where advection is needed: samples where `phi` (cell-centred, interpolated) is below maxPhi.
/// NB-FLIP reads u^0 and phi^0 only in and near the liquid, so the air far from it is skipped.
struct AdvectionRegion {
  const Field3<float>& phi;
  float maxPhi;
  /// Optional, built from this phi with airFrom >= maxPhi: samples in its air tiles are copied
  /// without testing each (the same values as the test gives, since every cell there and in the
  /// neighbouring tiles is at or above maxPhi).
  const ActiveTiles* tiles = nullptr;
};

/// dst(x) = src(x traced back by dt) at every sample of dst, trilinear, clamped to the grid; the
/// trace is the midpoint rule (second order; `backtrace` is third order, for particles). dst takes
/// src's geometry and location if it has another; it must not be src. Parallel over samples.
/// With a region, samples outside it copy src unchanged.
void advectScalar(const Field3<float>& src, const MacGrid& velocity, double dt, Field3<float>& dst,
                  const AdvectionRegion* region = nullptr);
/// dst = the MAC field `src` advected by `velocity` (component-wise, each at its faces).
void advectVelocity(const MacGrid& src, const MacGrid& velocity, double dt, MacGrid& dst,
                    const AdvectionRegion* region = nullptr);

}  // namespace nbflip
