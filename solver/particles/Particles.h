#pragma once
// Liquid marker particles, one array per attribute (structure of arrays).
#include <cstddef>
#include <vector>

#include "solver/grid/Vec.h"

namespace nbflip {

struct Particles {
  std::vector<Vec3f> position;  ///< world position, m
  std::vector<Vec3f> velocity;  ///< m/s
  std::vector<Mat3f> affine;    ///< APIC affine velocity matrix C (only when withAffine)
  bool withAffine = false;      ///< APIC: every particle carries an affine matrix

  std::size_t size() const { return position.size(); }
  bool empty() const { return position.empty(); }
  bool hasAffine() const { return withAffine; }
  void clear() {
    position.clear();
    velocity.clear();
    affine.clear();
  }
  void reserve(std::size_t n) {
    position.reserve(n);
    velocity.reserve(n);
    if (hasAffine()) affine.reserve(n);
  }
  void add(const Vec3f& x, const Vec3f& v) {
    position.push_back(x);
    velocity.push_back(v);
    if (hasAffine()) affine.push_back(Mat3f::Zero());
  }
  /// Keep the particles whose keep[n] is true, preserving order.
  void compact(const std::vector<unsigned char>& keep);
};

}  // namespace nbflip
