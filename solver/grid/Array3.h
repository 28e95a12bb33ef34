#pragma once
// Dense 3D array, x fastest (index = i + nx*(j + ny*k)), the storage under every grid.
#include <algorithm>
#include <cassert>
#include <cstddef>
#include <vector>

#include "solver/grid/Vec.h"

namespace nbflip {

template <class T>
class Array3 {
 public:
  Array3() = default;
  explicit Array3(const Vec3i& dims, const T& value = T()) { resize(dims, value); }

  void resize(const Vec3i& dims, const T& value = T()) {
    dims_ = dims;
    data_.assign(static_cast<std::size_t>(dims.x()) * dims.y() * dims.z(), value);
  }
  void fill(const T& value) { std::fill(data_.begin(), data_.end(), value); }

  const Vec3i& dims() const { return dims_; }
  int nx() const { return dims_.x(); }
  int ny() const { return dims_.y(); }
  int nz() const { return dims_.z(); }
  std::size_t size() const { return data_.size(); }

  std::size_t index(int i, int j, int k) const {
    assert(inBounds(i, j, k));
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(dims_.x()) *
               (static_cast<std::size_t>(j) + static_cast<std::size_t>(dims_.y()) * k);
  }
  bool inBounds(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims_.x() && j < dims_.y() && k < dims_.z();
  }
  T& operator()(int i, int j, int k) { return data_[index(i, j, k)]; }
  const T& operator()(int i, int j, int k) const { return data_[index(i, j, k)]; }
  /// Value with indices clamped to the array: constant extension past the border.
  const T& clamped(int i, int j, int k) const {
    return (*this)(std::clamp(i, 0, dims_.x() - 1), std::clamp(j, 0, dims_.y() - 1),
                   std::clamp(k, 0, dims_.z() - 1));
  }
  T& operator[](std::size_t n) { return data_[n]; }
  const T& operator[](std::size_t n) const { return data_[n]; }
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  std::vector<T>& values() { return data_; }
  const std::vector<T>& values() const { return data_; }

 private:
  Vec3i dims_ = Vec3i::Zero();
  std::vector<T> data_;
};

}  // namespace nbflip
