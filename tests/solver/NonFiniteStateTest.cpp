// A state that turns NaN or infinite fails the run with the phase and frame named, instead of
// indexing the grid with a NaN (issue 13, problem 1: SIGSEGV in trilinear() during particle
// advection). The scene parser keeps such numbers out; these scenes are built in code past it.
#include <gtest/gtest.h>

#include <iostream>
#include <limits>
#include <stdexcept>
#include <string>

#include "solver/LiquidSolver.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip {
namespace {

/// The message of what f throws; "" when it does not.
template <class F>
std::string failureOf(F&& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

/// What advancing `solver` from `state` to frameEnd throws ("" when nothing).
std::string failureFrom(LiquidSolver& solver, SolverSnapshot state, double frameEnd) {
  solver.restore(std::move(state));
  return failureOf([&] { solver.advanceTo(frameEnd); });
}

TEST(NonFiniteState, AFluidFasterThanFloatFailsAtInitialize) {
  for (const double speed : {4e38, 1e100}) {
    Scene s = testing::damBreak(8, Method::NbFlip);
    s.fluids[0].velocity = Vec3d(speed, 0, 0);
    LiquidSolver solver(s, {});
    const std::string m = failureOf([&] { solver.initialize(); });
    EXPECT_NE(m.find("NaN or infinite after phase initialize at t = 0 s (frame 1)"),
              std::string::npos)
        << m;
  }
}

TEST(NonFiniteState, ANaNGridVelocityFailsTheSubstepByName) {
  for (const Method method : {Method::Flip, Method::NbFlip}) {
    SCOPED_TRACE(toString(method));
    Scene s = testing::damBreak(8, method);
    LiquidSolver solver(s, {});
    solver.initialize();
    solver.advanceTo(1.0 / 30);
    SolverSnapshot state = solver.snapshot();
    state.velocity[1].fill(std::numeric_limits<float>::quiet_NaN());
    const std::string m = failureFrom(solver, std::move(state), 2.0 / 30);
    EXPECT_NE(m.find("the grid velocity near the liquid is NaN or infinite at t = 0.0333333 s "
                     "(frame 2)"),
              std::string::npos)
        << m;
  }
}

TEST(NonFiniteState, OneParticleVelocityComponentNonFiniteFailsTheSubstepByName) {
  // Any one float of the particle state is looked at: each component of the first, a middle and
  // the last particle's velocity (the last also ends the check's range), NaN and infinite.
  Scene s = testing::damBreak(8, Method::NbFlip);
  LiquidSolver solver(s, {});
  solver.initialize();
  const SolverSnapshot start = solver.snapshot();
  const std::size_t n = start.particles.size();
  ASSERT_GT(n, 100u);
  for (const float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()})
    for (const std::size_t p : {std::size_t{0}, n / 2, n - 1})
      for (int c = 0; c < 3; ++c) {
        SCOPED_TRACE("particle " + std::to_string(p) + " component " + std::to_string(c));
        SolverSnapshot state = start;  // restore() replaces the whole state, failed or not
        state.particles.velocity[p][c] = bad;
        const std::string m = failureFrom(solver, std::move(state), 1.0 / 30);
        EXPECT_NE(m.find("a particle's position or velocity is NaN or infinite after phase "
                         "advect_particles at t = 0 s (frame 1)"),
                  std::string::npos)
            << m;
      }
}

TEST(NonFiniteState, NaNFarFromTheLiquidNeverIndexesOutsideTheGrid) {
  // Only the faces in air are NaN: the CFL scan does not see them, the grid advection samples
  // them; the run goes on or fails by name, and never reads outside an array.
  Scene s = testing::damBreak(8, Method::NbFlip);
  LiquidSolver solver(s, {});
  solver.initialize();
  SolverSnapshot state = solver.snapshot();
  const CellField& phi = state.liquidPhi;
  auto& u = state.velocity[0];
  const double h = phi.geometry().h;
  for (int k = 0; k < phi.dims().z(); ++k)
    for (int j = 0; j < phi.dims().y(); ++j)
      for (int i = 1; i < phi.dims().x(); ++i)
        if (phi(i - 1, j, k) > 3 * h && phi(i, j, k) > 3 * h)
          u(i, j, k) = std::numeric_limits<float>::quiet_NaN();
  solver.restore(std::move(state));
  const std::string m = failureOf([&] { solver.advanceTo(3.0 / 30); });
  std::cout << "outcome: " << (m.empty() ? "ran to the end" : m) << "\n";
  if (!m.empty()) {
    EXPECT_NE(m.find("NaN or infinite"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace nbflip
