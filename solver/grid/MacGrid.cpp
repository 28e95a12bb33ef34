#include "solver/grid/MacGrid.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

namespace nbflip {

double MacGrid::maxAbsComponent() const {
  double m = 0.0;
  for (const auto& f : face) {
    const auto& vals = f.array().values();
    m = std::max(m, tbb::parallel_reduce(
                        tbb::blocked_range<std::size_t>(0, vals.size(), 1 << 14), 0.0,
                        [&](const tbb::blocked_range<std::size_t>& r, double acc) {
                          for (std::size_t n = r.begin(); n < r.end(); ++n)
                            acc = std::max(acc, static_cast<double>(std::fabs(vals[n])));
                          return acc;
                        },
                        [](double a, double b) { return std::max(a, b); }));
  }
  return m;
}

}  // namespace nbflip
