// Preconditioned conjugate gradients on the 7-point pressure system with the MIC(0)
// preconditioner (Bridson, "Fluid Simulation for Computer Graphics", 2nd ed., ch. 5) or a
// multigrid V-cycle (Multigrid.h).
#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/pressure/Multigrid.h"
#include "solver/pressure/PcgWorkspace.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip {
namespace {

// Fixed leaf size for every parallel reduction: parallel_deterministic_reduce splits a range the
// same way on any number of threads, so the sums (and thus the iterates) do not depend on it.
constexpr std::size_t kGrain = 4096;
using Range = tbb::blocked_range<std::size_t>;

template <class Body>
double deterministicSum(std::size_t n, const Body& body) {
  return tbb::parallel_deterministic_reduce(
      Range(0, n, kGrain), 0.0,
      [&](const Range& r, double acc) {
        for (std::size_t i = r.begin(); i < r.end(); ++i)
          acc += body(i);
        return acc;
      },
      [](double a, double b) { return a + b; });
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  return deterministicSum(a.size(), [&](std::size_t i) { return a[i] * b[i]; });
}

/// Modified incomplete Cholesky with zero fill-in: A ~ L L^T, L on A's lower 7-point pattern,
/// stored as the inverse square roots of its pivots (Bridson). tau = 0.97 moves most of the
/// dropped fill onto the diagonal, so row sums are nearly preserved and the smooth error modes
/// plain IC(0) leaves behind are damped; sigma = 0.25 falls back to the plain diagonal where a
/// pivot collapses (e.g. the last row of a singular, floating component).
class Mic0 {
 public:
  static constexpr double kTau = 0.97;
  static constexpr double kSigma = 0.25;

  /// Factorises `sys` into `pivots` and keeps `scratch` for the sweeps (both resized).
  Mic0(const PoissonSystem& sys, std::vector<double>& pivots, std::vector<double>& scratch)
      : sys_(sys), precon_(pivots), q_(scratch) {
    resizeWithHeadroom(precon_, sys.size());
    resizeWithHeadroom(q_, sys.size());
    // Each pivot needs the finished pivots of its lower neighbours: sequential by nature.
    for (std::size_t r = 0; r < sys.size(); ++r) {
      double e = sys.diag[r];
      for (int a = 0; a < 3; ++a) {
        const std::int32_t m = sys.lowerRow(r, a);
        if (m < 0) continue;
        const double am = sys.off(a)[m];
        if (am == 0.0) continue;
        const double pm = precon_[m];
        const double otherAxes = sys.off((a + 1) % 3)[m] + sys.off((a + 2) % 3)[m];
        e -= (am * pm) * (am * pm) + kTau * am * otherAxes * pm * pm;
      }
      if (e < kSigma * sys.diag[r]) e = sys.diag[r];
      precon_[r] = 1.0 / std::sqrt(e);
    }
  }

  /// z = (L L^T)^-1 r by a forward and a backward sweep; both are recurrences over the cell
  /// order, so they run sequentially.
  void apply(const std::vector<double>& r, std::vector<double>& z) {
    const std::size_t n = sys_.size();
    for (std::size_t i = 0; i < n; ++i) {
      double t = r[i];
      for (int a = 0; a < 3; ++a) {
        const std::int32_t m = sys_.lowerRow(i, a);
        if (m >= 0) t -= sys_.off(a)[m] * precon_[m] * q_[m];
      }
      q_[i] = t * precon_[i];
    }
    for (std::size_t i = n; i-- > 0;) {
      double t = q_[i];
      for (int a = 0; a < 3; ++a) {
        const double o = sys_.off(a)[i];
        if (o != 0.0) t -= o * precon_[i] * z[sys_.upperRow(i, a)];
      }
      z[i] = t * precon_[i];
    }
  }

 private:
  const PoissonSystem& sys_;
  std::vector<double>& precon_;
  std::vector<double>& q_;
};

double trueResidualNorm(const PoissonSystem& sys, const std::vector<double>& x,
                        std::vector<double>& scratch) {
  sys.multiply(x, scratch);
  return std::sqrt(deterministicSum(sys.size(), [&](std::size_t i) {
    const double d = sys.rhs[i] - scratch[i];
    return d * d;
  }));
}

}  // namespace

PcgResult solvePcg(const PoissonSystem& sys, std::vector<double>& x, const PressureSettings& s) {
  // One workspace per calling thread: the multigrid hierarchy alone took longer to fault in
  // fresh than its setup's arithmetic and several V-cycles (bench_pressure BM_MultigridSetup).
  thread_local PcgWorkspace workspace;
  return solvePcg(sys, x, s, workspace);
}

PcgResult solvePcg(const PoissonSystem& sys, std::vector<double>& x, const PressureSettings& s,
                   PcgWorkspace& ws) {
  const std::size_t n = sys.size();
  if (x.size() != n)
    throw std::runtime_error("solvePcg: start vector has " + std::to_string(x.size()) +
                             " entries, the system " + std::to_string(n));
  if (!(s.tolerance > 0.0))
    throw std::runtime_error("pressure.tolerance must be positive, got " +
                             std::to_string(s.tolerance));
  if (s.maxIterations < 0)
    throw std::runtime_error("pressure.max_iterations must be >= 0, got " +
                             std::to_string(s.maxIterations));

  PcgResult result;
  const double bNorm = std::sqrt(dot(sys.rhs, sys.rhs));
  if (!std::isfinite(bNorm))
    throw std::runtime_error(
        "pressure solve: the divergence is not finite (NaN or infinite velocity on a liquid face)");
  if (n == 0 || bNorm == 0.0) {
    // A is nonsingular off the floating components and b = 0 on them after compatibility, so
    // the (zero-mean) solution is exactly 0.
    assignWithHeadroom(x, n, 0.0);
    result.converged = true;
    return result;
  }

  // Every entry of r, z, p and t is written before it is read, so no clearing.
  std::vector<double>& r = ws.r;
  std::vector<double>& z = ws.z;
  std::vector<double>& p = ws.p;
  std::vector<double>& t = ws.t;
  resizeWithHeadroom(r, n);
  resizeWithHeadroom(z, n);
  if (std::all_of(x.begin(), x.end(), [](double v) { return v == 0.0; })) {
    // The usual zero start (projectPressure's): r = b exactly, without the product.
    copyWithHeadroom(r, sys.rhs);
  } else {
    sys.multiply(x, t);
    tbb::parallel_for(Range(0, n, kGrain), [&](const Range& range) {
      for (std::size_t i = range.begin(); i < range.end(); ++i)
        r[i] = sys.rhs[i] - t[i];
    });
  }
  double rel = std::sqrt(dot(r, r)) / bNorm;

  if (rel > s.tolerance) {
    std::optional<Mic0> mic;
    MultigridPreconditioner* multigrid = nullptr;
    if (s.preconditioner == Preconditioner::Mic0) mic.emplace(sys, ws.micPivots, ws.micScratch);
    if (s.preconditioner == Preconditioner::Multigrid) {
      // Rebuilt for every system in the memory of the last (~40 bytes per cell).
      ws.multigrid.build(sys);
      multigrid = &ws.multigrid;
    }
    const auto precondition = [&] {
      if (mic) {
        mic->apply(r, z);
      } else if (multigrid) {
        multigrid->apply(r, z);
      } else {
        copyWithHeadroom(z, r);
      }
    };
    precondition();
    copyWithHeadroom(p, z);
    double rz = dot(r, z);
    for (int it = 1; it <= s.maxIterations; ++it) {
      sys.multiply(p, t);
      const double pt = dot(p, t);
      if (!(pt > 0.0)) break;  // not positive definite along p: no further progress possible
      const double alpha = rz / pt;
      // x and r updated in the same pass that sums |r|^2 (one sweep over memory, not three).
      const double rr = deterministicSum(n, [&](std::size_t i) {
        x[i] += alpha * p[i];
        r[i] -= alpha * t[i];
        return r[i] * r[i];
      });
      result.iterations = it;
      rel = std::sqrt(rr) / bNorm;
      if (rel <= s.tolerance) break;
      precondition();
      const double rzNew = dot(r, z);
      const double beta = rzNew / rz;
      rz = rzNew;
      tbb::parallel_for(Range(0, n, kGrain), [&](const Range& range) {
        for (std::size_t i = range.begin(); i < range.end(); ++i)
          p[i] = z[i] + beta * p[i];
      });
    }
  }
  result.converged = rel <= s.tolerance;
  sys.removeFloatingMeans(x);
  result.residual = trueResidualNorm(sys, x, t) / bNorm;
  return result;
}

}  // namespace nbflip
