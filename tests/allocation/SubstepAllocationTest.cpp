// A substep in steady state allocates nothing: every buffer a phase needs lives in the solver
// (or its workspaces) and keeps its capacity from the last substep. Counted by replacing the
// global operator new of this test binary, which is why it is a binary of its own (every std
// container of the solver goes through it; TBB's task memory does not, and is not the solver's).
// Every form that pairs with the replaced delete is replaced, the nothrow ones included
// (std::stable_sort's temporary buffer): under ASan a new of the runtime's freed by ours is an
// alloc-dealloc mismatch.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "solver/LiquidSolver.h"
#include "tests/solver/SolverTestScenes.h"

namespace {

std::atomic<bool> counting{false};
std::atomic<std::size_t> allocations{0};
std::atomic<std::size_t> allocatedBytes{0};

void* allocate(std::size_t size) {
  if (counting.load(std::memory_order_relaxed)) {
    allocations.fetch_add(1, std::memory_order_relaxed);
    allocatedBytes.fetch_add(size, std::memory_order_relaxed);
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}

}  // namespace

void* operator new(std::size_t size) {
  return allocate(size);
}
void* operator new[](std::size_t size) {
  return allocate(size);
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return allocate(size);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return allocate(size);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

namespace nbflip {
namespace {

struct Count {
  std::size_t allocations = 0, bytes = 0;
};

/// Heap allocations of `counted` substeps of 1/240 s after `warmUp` of them, on one thread.
Count allocationsOfSteadySubsteps(const Scene& scene, int warmUp, int counted) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  LiquidSolver solver(scene, {});
  solver.initialize();
  // The liquid spreads during the warm-up, so the buffers sized by particles, band cells and
  // pressure unknowns reach a capacity that holds the next few substeps' counts. A buffer still
  // grows when its count passes its capacity (over 24 substeps of NB-FLIP here, the particle
  // arrays grow once), a few times in a run, not at every substep.
  for (int i = 0; i < warmUp; ++i)
    solver.substep(1.0 / 240.0);
  Count c;
  for (int i = 0; i < counted; ++i) {
    allocations = 0;
    allocatedBytes = 0;
    counting = true;
    solver.substep(1.0 / 240.0);
    counting = false;
    c.allocations += allocations;
    c.bytes += allocatedBytes;
  }
  return c;
}

// Before the buffers kept their capacity: 27 allocations (92.9 kB) in 4 NB-FLIP substeps of this
// dam break, 23 (85 kB) in FLIP's (keepParticlesInDomain's mask, the phase timer's names,
// extrapolation's and the Poisson assembly's buffers).
TEST(SubstepAllocations, ASteadySubstepAllocatesNothing) {
  for (Method m : {Method::NbFlip, Method::Flip, Method::Apic}) {
    const Count c = allocationsOfSteadySubsteps(testing::damBreak(24, m), 12, 4);
    EXPECT_EQ(c.allocations, 0u) << toString(m) << ": " << c.bytes << " bytes in 4 substeps";
  }
}

// A static obstacle adds the solid push (it reads the positions before the step) and the
// solid-aware extrapolation and Poisson rows.
TEST(SubstepAllocations, ASteadySubstepBesideAnObstacleAllocatesNothing) {
  Scene s = testing::damBreak(24, Method::NbFlip);
  ObstacleSettings post;
  post.shape = testing::sphere(Vec3d(0.45, 0.1, 0.125), 0.08);
  s.obstacles.push_back(post);
  const Count c = allocationsOfSteadySubsteps(s, 12, 4);
  EXPECT_EQ(c.allocations, 0u) << c.bytes << " bytes in 4 substeps";
}

// A sealed tank full of liquid has no air cell: its pressure is defined up to a constant, and the
// solve removes the mean of every such floating component (which allocated its sums each time).
TEST(SubstepAllocations, ASteadySubstepOfASealedFullTankAllocatesNothing) {
  Scene s = testing::tank(Vec3d(0.5, 0.5, 0.25), 16, Method::NbFlip);
  s.domain.boundary.fill(Boundary::Wall);
  s.fluids.push_back({testing::box(Vec3d(0, 0, 0), Vec3d(0.5, 0.5, 0.25)), Vec3d::Zero()});
  const Count c = allocationsOfSteadySubsteps(s, 6, 4);
  EXPECT_EQ(c.allocations, 0u) << c.bytes << " bytes in 4 substeps";
}

}  // namespace
}  // namespace nbflip
