#pragma once
// Small pressure scenes for the tests: a grid, a liquid level set, a solid SDF on nodes (turned
// into open face fractions by the code under test) and the fields PressureInput refers to.
#include <array>
#include <cmath>
#include <functional>
#include <random>

#include "solver/pressure/PressureSolver.h"

namespace nbflip::test {

constexpr double kGravity = 9.81;

struct PressureScene {
  GridGeometry g;
  std::array<Boundary, 6> boundary{};
  CellField phi;
  NodeField solidPhi;
  FaceWeights open;
  MacGrid solidVelocity;
  MacGrid velocity;
  PressureSettings settings;
  double dt = 0.01;
  double density = 1000.0;

  /// n^3-ish grid of `cells` with cell size h, walls on every side but `openTop`.
  PressureScene(const Vec3i& cells, double h, bool openTop) {
    g.cells = cells;
    g.h = h;
    boundary.fill(Boundary::Wall);
    if (openTop) boundary[3] = Boundary::Open;
    phi = makeCellField(g, 1.0f);
    solidPhi = makeNodeField(g, 1.0f);
    solidVelocity.reset(g, 0.0f);
    velocity.reset(g, 0.0f);
    updateOpen();
  }

  void setLiquid(const std::function<double(const Vec3d&)>& sdf) {
    for (int k = 0; k < g.cells.z(); ++k)
      for (int j = 0; j < g.cells.y(); ++j)
        for (int i = 0; i < g.cells.x(); ++i)
          phi(i, j, k) = static_cast<float>(sdf(g.cellCenter(i, j, k)));
  }
  void setSolid(const std::function<double(const Vec3d&)>& sdf) {
    const Vec3i d = solidPhi.dims();
    for (int k = 0; k < d.z(); ++k)
      for (int j = 0; j < d.y(); ++j)
        for (int i = 0; i < d.x(); ++i)
          solidPhi(i, j, k) = static_cast<float>(sdf(g.node(i, j, k)));
    updateOpen();
  }
  void updateOpen() { computeFaceOpenFractions(solidPhi, boundary, open); }
  void randomVelocity(unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> uni(-1.0f, 1.0f);
    for (int a = 0; a < 3; ++a)
      for (std::size_t n = 0; n < velocity[a].size(); ++n)
        velocity[a][n] = uni(rng);
  }
  /// One explicit gravity step on still liquid: v = -g dt on every y-face with liquid on a side.
  void applyGravityStep() {
    const Vec3i d = velocity.v().dims();
    for (int k = 0; k < d.z(); ++k)
      for (int j = 0; j < d.y(); ++j)
        for (int i = 0; i < d.x(); ++i) {
          const bool liquidBelow = j > 0 && phi(i, j - 1, k) < 0.0f;
          const bool liquidAbove = j < g.cells.y() && phi(i, j, k) < 0.0f;
          if (liquidBelow || liquidAbove)
            velocity.v()(i, j, k) = static_cast<float>(-kGravity * dt);
        }
  }
  PressureInput input() const {
    return PressureInput{phi, open, solidVelocity, boundary, dt, density, settings};
  }

  /// The divergence the projection must cancel, written out independently of the solver: open
  /// part of each face carries the liquid velocity, the covered part the solid's (1/s).
  double divergence(const MacGrid& u, int i, int j, int k) const {
    double sum = 0.0;
    for (int a = 0; a < 3; ++a) {
      Vec3i lo(i, j, k);
      Vec3i hi = lo;
      hi[a] += 1;
      for (const auto& [f, sign] : {std::pair{lo, -1.0}, std::pair{hi, 1.0}}) {
        const double w = open[a](f.x(), f.y(), f.z());
        sum += sign *
               (w * u[a](f.x(), f.y(), f.z()) + (1.0 - w) * solidVelocity[a](f.x(), f.y(), f.z()));
      }
    }
    return sum / g.h;
  }
};

/// For failure messages (the scene library's toString is not linked into this test).
inline const char* preconditionerName(Preconditioner p) {
  return p == Preconditioner::Mic0 ? "mic0" : (p == Preconditioner::None ? "none" : "multigrid");
}

inline double sphereSdf(const Vec3d& x, const Vec3d& c, double r) {
  return (x - c).norm() - r;
}

inline double boxSdf(const Vec3d& x, const Vec3d& lo, const Vec3d& hi) {
  const Vec3d c = 0.5 * (lo + hi);
  const Vec3d half = 0.5 * (hi - lo);
  const Vec3d q = (x - c).cwiseAbs() - half;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

/// A dam-break-like system on n^3 cells of the unit cube: a liquid box filling the corner
/// x < 0.5, y < 0.5 over the full depth, walls but an open top, dt = 1/120 s, right after one
/// gravity step (the rhs of the first projection) or with a random velocity (every frequency).
inline PressureScene damBreakScene(int n, bool randomVelocity) {
  PressureScene s(Vec3i(n, n, n), 1.0 / n, true);
  s.dt = 1.0 / 120;
  s.setLiquid(
      [](const Vec3d& x) { return boxSdf(x, Vec3d(-1.0, -1.0, -1.0), Vec3d(0.5, 0.5, 2.0)); });
  if (randomVelocity) {
    s.randomVelocity(1);
  } else {
    s.applyGravityStep();
  }
  return s;
}

}  // namespace nbflip::test
