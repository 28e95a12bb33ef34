// The liquid keeps its volume: the target account (initial + emitted - outflow) and the
// correction that holds the level set's volume to it, on small grids.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/LiquidSolver.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip {
namespace {

using testing::box;

struct DamBreakRun {
  double maxAbsError = 0.0;  ///< max over frames of |liquid volume / target - 1|
  double finalError = 0.0;
  double frontAtHalfSecond = 0.0;  ///< m: the farthest particle x at t = 0.5 s
};

double front(const Particles& p) {
  float x = 0.0f;
  for (const auto& q : p.position)
    x = std::max(x, q.x());
  return x;
}

DamBreakRun runDamBreak(Method m, bool correction) {
  Scene s = testing::damBreak(32, m);
  s.time.duration = 2.0;
  s.solver.volumeCorrection = correction;
  LiquidSolver solver(s, {});
  solver.initialize();
  DamBreakRun r;
  for (int frame = 1; frame <= 60; ++frame) {
    solver.advanceTo(frame / 30.0);
    const double err = solver.liquidVolume() / solver.volumeAccount().target() - 1.0;
    r.maxAbsError = std::max(r.maxAbsError, std::fabs(err));
    r.finalError = err;
    if (frame == 15) r.frontAtHalfSecond = front(solver.particles());
  }
  return r;
}

TEST(VolumeCorrection, DamBreakHoldsTheVolumeToOnePercentAtEveryFrame) {
  // The 32-cell dam break for 2 s (the surge runs up the far wall at 0.8 s and falls back): the
  // level set alone gains volume in the spray (it is what the correction is for, so the run
  // without it must drift beyond 1%, else this test could not fail); with it every frame is
  // within 1% of the initial volume (closed tank but the top, nothing emitted or lost).
  for (Method m : {Method::Flip, Method::NbFlip}) {
    const DamBreakRun on = runDamBreak(m, true);
    const DamBreakRun off = runDamBreak(m, false);
    EXPECT_LE(on.maxAbsError, 0.01) << toString(m);
    EXPECT_GT(off.maxAbsError, 0.01) << toString(m);
    // The correction does not slow the collapse: the front at 0.5 s is where it was without it,
    // to a cell (h = 1/32 m).
    EXPECT_NEAR(on.frontAtHalfSecond, off.frontAtHalfSecond, 1.0 / 32) << toString(m);
  }
}

TEST(VolumeCorrection, OffChangesNothingButTheAccount) {
  // volume_correction false is the solver as it was: no divergence source reaches the pressure
  // solve, whatever the volume error.
  Scene s = testing::damBreak(16, Method::NbFlip);
  s.solver.volumeCorrection = false;
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(0.5);
  EXPECT_EQ(solver.lastDivergenceSource(), 0.0);
  EXPECT_DOUBLE_EQ(solver.volumeAccount().target(), solver.volumeAccount().initial);
}

TEST(VolumeCorrection, StillTankStaysStillWithTheCorrectionOn) {
  // The still pool of StillWater.StaysStillWithHydrostaticPressure with the correction on (the
  // default): the same bounds (0.05 m/s after 1 s; volume to 0.5%), and the divergence it asks
  // stays small (a pool at rest has little error to correct: |s| * depth below 5 mm/s).
  Scene s = testing::tank(Vec3d(0.5, 0.5, 0.25), 16, Method::NbFlip);
  ASSERT_TRUE(s.solver.volumeCorrection);
  s.fluids.push_back({box(Vec3d(0, 0, 0), Vec3d(0.5, 0.25, 0.25)), Vec3d::Zero()});
  LiquidSolver solver(s, {});
  solver.initialize();
  double maxSource = 0.0;
  for (int frame = 1; frame <= 30; ++frame) {
    solver.advanceTo(frame / 30.0);
    maxSource = std::max(maxSource, std::fabs(solver.lastDivergenceSource()));
  }
  double speed = 0.0;
  for (const auto& v : solver.particles().velocity)
    speed = std::max(speed, static_cast<double>(v.norm()));
  EXPECT_LT(speed, 0.05);
  EXPECT_LT(solver.velocity().maxAbsComponent(), 0.05);
  EXPECT_NEAR(solver.liquidVolume(), solver.volumeAccount().target(),
              0.005 * solver.volumeAccount().target());
  EXPECT_LT(maxSource * 0.25, 5e-3);
}

double emitterRun(bool correction, double* maxError, double* rate, int copies = 1) {
  // A 0.1 m x 0.1 m jet at 1 m/s falling 0.45 m into an empty, narrow tank (0.2 m x 0.2 m), where
  // it splashes and builds a pool: 0.01 m^3/s at the nominal velocity. `copies` gives the same
  // emitter that many times (they overlap exactly, so they emit what one does).
  Scene s = testing::tank(Vec3d(0.2, 0.6, 0.2), 24, Method::NbFlip);
  s.solver.volumeCorrection = correction;
  for (int c = 0; c < copies; ++c)
    s.emitters.push_back(
        testing::boxEmitter(Vec3d(0.05, 0.45, 0.05), Vec3d(0.15, 0.55, 0.15), Vec3d(0, -1, 0)));
  LiquidSolver solver(s, {});
  solver.initialize();
  EXPECT_EQ(solver.volumeAccount().initial, 0.0);
  double emittedAt02 = 0.0;
  *maxError = 0.0;
  for (int frame = 1; frame <= 24; ++frame) {
    solver.advanceTo(frame / 30.0);
    const VolumeAccount& a = solver.volumeAccount();
    if (frame == 6) emittedAt02 = a.emitted;
    if (frame >= 6)
      *maxError = std::max(*maxError, std::fabs(solver.liquidVolume() / a.target() - 1.0));
  }
  *rate = (solver.volumeAccount().emitted - emittedAt02) / 0.6;
  return solver.volumeAccount().emitted;
}

TEST(VolumeCorrection, EmitterOnlySceneFollowsTheEmittedVolume) {
  // Without the correction the splash inflates the level set far beyond what was emitted; with
  // it the volume follows the emitted volume within 2% at every frame once the emitter has run
  // for 0.2 s. The account itself measures the jet: 0.2 s .. 0.8 s at about the nominal rate
  // (the liquid inside the emitter also falls under gravity before it is reset, so a little
  // more), and the correction changes that rate by less than 10%.
  double errOn = 0.0, errOff = 0.0, rateOn = 0.0, rateOff = 0.0;
  emitterRun(true, &errOn, &rateOn);
  emitterRun(false, &errOff, &rateOff);
  EXPECT_LE(errOn, 0.02);
  EXPECT_GT(errOff, 0.02);
  EXPECT_NEAR(rateOff, 0.01, 0.002);
  EXPECT_NEAR(rateOn, rateOff, 0.1 * rateOff);
}

TEST(VolumeCorrection, OverlappingEmittersCountTheirCommonLiquidOnce) {
  // Two copies of one emitter put exactly the particles and grid values one does; the account
  // must say so too (counted per emitter, the overlap was emitted twice: about double).
  double errOne = 0.0, errTwo = 0.0, rateOne = 0.0, rateTwo = 0.0;
  const double one = emitterRun(false, &errOne, &rateOne, 1);
  const double two = emitterRun(false, &errTwo, &rateTwo, 2);
  EXPECT_GT(one, 0.005);
  EXPECT_NEAR(two, one, 1e-3 * one);
}

TEST(VolumeCorrection, OutflowThroughAnOpenFaceIsTheFluxThroughIt) {
  // Without gravity a block of liquid 0.2 m long moving at 1 m/s towards the open x+ side of an
  // otherwise closed box: once its front has crossed the side, the liquid leaves through the
  // face's 0.0625 m^2 at 1 m/s, and the account must see that rate. (The front is counted at the
  // face up to a cell early: the level set's closing snaps a surface that near the domain's end
  // onto it, at an open side as at a wall.)
  Scene s = testing::tank(Vec3d(0.5, 0.25, 0.25), 16, Method::Flip);
  s.gravity = Vec3d::Zero();
  s.domain.boundary = {Boundary::Wall, Boundary::Open, Boundary::Wall,
                       Boundary::Wall, Boundary::Wall, Boundary::Wall};
  s.solver.volumeCorrection = false;  // the account alone
  s.fluids.push_back({box(Vec3d(0.2, 0, 0), Vec3d(0.4, 0.25, 0.25)), Vec3d(1, 0, 0)});
  LiquidSolver solver(s, {});
  solver.initialize();
  solver.advanceTo(1.0 / 60.0);
  EXPECT_EQ(solver.volumeAccount().outflow, 0.0);  // the front is 2.5 cells from the side
  solver.advanceTo(8.0 / 60.0);
  const double before = solver.volumeAccount().outflow;
  EXPECT_GT(before, 0.0);
  solver.advanceTo(12.0 / 60.0);  // 0.133 s .. 0.2 s: the front has crossed, the back has not
  const double rate = (solver.volumeAccount().outflow - before) / (4.0 / 60.0);
  EXPECT_NEAR(rate, 0.0625, 0.03 * 0.0625);
}

TEST(VolumeCorrection, LiquidPouringOutOfAnOpenSideFollowsTheTarget) {
  // The dam break with its far side (x+) open: most of the liquid pours out within 2 s, and the
  // volume left follows initial - outflow within 1% at every frame.
  for (Method m : {Method::Flip, Method::NbFlip}) {
    Scene s = testing::damBreak(32, m);
    s.domain.boundary[1] = Boundary::Open;
    LiquidSolver solver(s, {});
    solver.initialize();
    const double v0 = solver.liquidVolume();
    double maxError = 0.0;
    for (int frame = 1; frame <= 60; ++frame) {
      solver.advanceTo(frame / 30.0);
      const VolumeAccount& a = solver.volumeAccount();
      maxError = std::max(maxError, std::fabs(solver.liquidVolume() / a.target() - 1.0));
    }
    EXPECT_GT(solver.volumeAccount().outflow, 0.5 * v0) << toString(m);
    EXPECT_LE(maxError, 0.01) << toString(m);
  }
}

}  // namespace
}  // namespace nbflip
