#pragma once
// Liquid marker particles, one array per attribute (structure of arrays).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/grid/Vec.h"

namespace nbflip {

struct Particles {
  std::vector<Vec3f> position;  ///< world position, m
  std::vector<Vec3f> velocity;  ///< m/s
  std::vector<Mat3f> affine;    ///< APIC affine velocity matrix C (only when withAffine)
  bool withAffine = false;      ///< APIC: every particle carries an affine matrix
  /// Stable number of each particle, unique over the run (particles_NNNN.h5 /id: renderers key
  /// motion blur and trails on it). Carried while id.size() == size(): add() and compact() keep
  /// it; a copy that only fills positions (a scratch set) has none.
  std::vector<std::uint64_t> id;
  std::uint64_t nextId = 0;  ///< the id the next new particle gets (checkpointed)
  /// The grid velocity at the first sampledVelocity.size() particles as the last
  /// grid-to-particle transfer sampled it (the new velocity u^{n+1}; trilinear values are floats,
  /// so stored exactly), which the next substep's trace starts from instead of sampling it
  /// again. compact() keeps it for the particles it keeps, the sort by cell permutes it if every
  /// particle has one and drops it otherwise, add() leaves it (the new particles have none).
  /// Whatever moves particles or changes the grid velocity after the transfer must clear it
  /// (LiquidSolver: the trace uses it, then clears it). Not checkpointed: a resumed run samples
  /// afresh, to the same bits.
  std::vector<Vec3f> sampledVelocity;

  std::size_t size() const { return position.size(); }
  bool empty() const { return position.empty(); }
  bool hasAffine() const { return withAffine; }
  bool hasIds() const { return id.size() == position.size(); }
  /// Removes every particle; ids already handed out are not reused.
  void clear() {
    position.clear();
    velocity.clear();
    affine.clear();
    id.clear();
    sampledVelocity.clear();
  }
  void reserve(std::size_t n) {
    position.reserve(n);
    velocity.reserve(n);
    if (hasAffine()) affine.reserve(n);
    id.reserve(n);
  }
  void add(const Vec3f& x, const Vec3f& v) {
    if (hasIds()) id.push_back(nextId++);
    position.push_back(x);
    velocity.push_back(v);
    if (hasAffine()) affine.push_back(Mat3f::Zero());
  }
  /// Numbers the particles appended to position/velocity directly (bulk seeding), in order.
  void numberNew() {
    while (id.size() < position.size())
      id.push_back(nextId++);
  }
  /// Keep the particles whose keep[n] is true, preserving order.
  void compact(const std::vector<unsigned char>& keep);
};

}  // namespace nbflip
