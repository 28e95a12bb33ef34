#pragma once
// Internal to solver/pressure: the face-level pieces of the discrete pressure operator. The
// assembly (PoissonSystem.cpp) and the velocity update (PressureSolver.cpp) both use them, so the
// matrix and the subtracted gradient are one operator; that consistency is what makes the
// projected field discretely divergence-free.
#include <algorithm>
#include <cstddef>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "solver/pressure/PressureSolver.h"

namespace nbflip {

/// Calls f(Vec3i(i, j, k)) for every sample of a `dims` box, z-slabs in parallel; f must write
/// only to sample (i, j, k), so the result does not depend on the thread count.
template <class F>
void forEachIndexInParallel(const Vec3i& dims, const F& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, dims.z()), [&](const tbb::blocked_range<int>& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i)
          f(Vec3i(i, j, k));
  });
}

class PressureStencil {
 public:
  /// Smallest interface fraction: a liquid cell whose surface nearly touches its centre would
  /// otherwise get a diagonal of order 1/theta -> infinity (Gibou et al. 2002 clamp).
  static constexpr double kMinTheta = 0.01;
  /// An open domain side is air with p = 0 on the boundary face, half a cell from the centre.
  static constexpr double kOpenSideTheta = 0.5;

  explicit PressureStencil(const PressureInput& in)
      : in_(in), cells_(in.liquidPhi.geometry().cells), h_(in.liquidPhi.geometry().h) {}

  /// Throws std::runtime_error unless every field matches the liquid level set's grid and dt,
  /// density and the settings are usable.
  static void validate(const MacGrid& velocity, const PressureInput& in);

  const Vec3i& cells() const { return cells_; }
  double h() const { return h_; }

  /// Open area fraction of a face, with faces on wall sides of the domain forced shut whatever
  /// the caller's weights say (a wall has no open area).
  double open(int axis, const Vec3i& face) const {
    if (face[axis] == 0 && in_.boundary[2 * axis] == Boundary::Wall) return 0.0;
    if (face[axis] == cells_[axis] && in_.boundary[2 * axis + 1] == Boundary::Wall) return 0.0;
    return in_.faceOpen[axis](face.x(), face.y(), face.z());
  }
  /// Volume flux density through a face: liquid velocity on the open part, the solid's on the
  /// covered part (paper Algorithm 2 `Usolid`, fractional per Batty, Bertails, Bridson 2007).
  double flux(const MacGrid& u, int axis, const Vec3i& face) const {
    const double a = open(axis, face);
    const double uf = u[axis](face.x(), face.y(), face.z());
    const double us = in_.solidVelocity[axis](face.x(), face.y(), face.z());
    return a * uf + (1.0 - a) * us;
  }
  bool inside(const Vec3i& c) const {
    return c.x() >= 0 && c.y() >= 0 && c.z() >= 0 && c.x() < cells_.x() && c.y() < cells_.y() &&
           c.z() < cells_.z();
  }
  double phi(const Vec3i& c) const { return in_.liquidPhi(c.x(), c.y(), c.z()); }
  /// Distance, in cells, from the centre of liquid cell `c` to the p = 0 interface towards the
  /// non-liquid neighbour `n` (ghost fluid, Gibou et al. 2002; Enright et al. 2003).
  double theta(const Vec3i& c, const Vec3i& n) const {
    return inside(n) ? interfaceFraction(phi(c), phi(n)) : kOpenSideTheta;
  }
  /// theta from the level set at a liquid centre (pc < 0) and at its non-liquid neighbour.
  static double interfaceFraction(double pc, double pn) {
    return std::clamp(pc / (pc - pn), kMinTheta, 1.0);
  }

 private:
  const PressureInput& in_;
  Vec3i cells_;
  double h_;
};

}  // namespace nbflip
