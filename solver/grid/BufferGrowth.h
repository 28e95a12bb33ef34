#pragma once
// Sizing of the buffers a substep reuses. Their sizes follow counts that creep up step after
// step (particles, band cells, pressure unknowns), and std::vector's assign(), copy-assignment
// and reserve() grow it to exactly the size asked: such a buffer would reallocate at nearly
// every substep while the liquid spreads. These grow a quarter beyond the request instead, so a
// run reallocates each buffer a few times (tests/allocation/SubstepAllocationTest.cpp counts a
// steady substep's allocations: none).
#include <cstddef>
#include <vector>

namespace nbflip {

template <class T, class A>
void reserveWithHeadroom(std::vector<T, A>& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(n + n / 4);
}

/// v.resize(n), growing the capacity with headroom.
template <class T, class A>
void resizeWithHeadroom(std::vector<T, A>& v, std::size_t n) {
  reserveWithHeadroom(v, n);
  v.resize(n);
}

/// v.assign(n, value), growing the capacity with headroom.
template <class T, class A>
void assignWithHeadroom(std::vector<T, A>& v, std::size_t n, const T& value) {
  reserveWithHeadroom(v, n);
  v.assign(n, value);
}

/// v = source (a copy that reuses v's capacity), growing it with headroom.
template <class T, class A>
void copyWithHeadroom(std::vector<T, A>& v, const std::vector<T, A>& source) {
  reserveWithHeadroom(v, source.size());
  v.assign(source.begin(), source.end());
}

}  // namespace nbflip
