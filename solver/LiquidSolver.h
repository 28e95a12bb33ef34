#pragma once
// The liquid solver: one substep is a list of named, timed phases (LiquidSolver::substep), for the
// four methods PIC, FLIP, APIC and Narrow Band FLIP (Ferstl, Ando, Wojtan, Westermann, Thuerey,
// "Narrow Band FLIP for Liquid Simulations", CGF 35(2) 2016).
//
// Reading order for a newcomer: substep() below, then each phase's function in LiquidSolver.cpp,
// which calls into the concept folders: transfer/ (P2G, G2P), levelset/ (advection, particle level
// set, redistancing, extrapolation), pressure/ (Poisson + PCG), shapes/ (placed shapes: SDFs,
// motion, the obstacle union).
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "solver/grid/ActiveTiles.h"
#include "solver/grid/MacGrid.h"
#include "solver/levelset/LevelSet.h"
#include "solver/levelset/LiquidVolume.h"
#include "solver/particles/ParticleBins.h"
#include "solver/particles/Particles.h"
#include "solver/pressure/PressureSolver.h"
#include "solver/pressure/VolumeCorrection.h"
#include "solver/scene/Scene.h"
#include "solver/shapes/ObstacleSet.h"
#include "solver/sim/PhaseTimer.h"
#include "solver/transfer/ParticleToGrid.h"

namespace nbflip {

/// What one substep did.
struct SubstepResult {
  double dt = 0.0;
  PressureResult pressure;
};

/// What advancing to a frame time did.
struct FrameAdvance {
  int substeps = 0;
  int maxPcgIterations = 0;
  double maxPcgResidual = 0.0;
  bool stopped = false;  ///< the stop callback asked to stop before the frame time was reached
};

/// Serialisable solver state (a checkpoint holds exactly this plus the scene).
struct SolverSnapshot {
  double time = 0.0;
  std::uint64_t substepCount = 0;
  Particles particles;
  MacGrid velocity;
  CellField liquidPhi;
  CellField pressure;
  VolumeAccount volume;
};

class LiquidSolver {
 public:
  LiquidSolver(const Scene& scene, const ShapeBuildOptions& shapeOptions);
  /// The options the scene's shapes are built with (cell size, SDF band), from `base`'s locator
  /// and limits: the constructor's, and nbflip validate's to check meshes as a run would.
  static ShapeBuildOptions shapeOptions(const Scene& scene, ShapeBuildOptions base);

  /// Seeds the liquid of the scene's `fluids` at t = 0.
  void initialize();
  /// Replaces the state (resume from a checkpoint).
  void restore(SolverSnapshot snapshot);
  SolverSnapshot snapshot() const;

  /// CFL-limited substeps until time() == frameEnd exactly. `shouldStop` is polled before every
  /// substep; when it returns true the advance ends early (time() < frameEnd).
  FrameAdvance advanceTo(double frameEnd, const std::function<bool()>& shouldStop = {});
  /// One substep of length dt: the phases of the method, in order.
  SubstepResult substep(double dt);
  /// The substep length the CFL condition allows now, before clamping to the frame: cfl cells
  /// at the fastest grid velocity where the liquid and its particles are.
  double cflTimeStep() const;

  double time() const { return time_; }
  const Scene& scene() const { return scene_; }
  const GridGeometry& geometry() const { return geometry_; }
  const Particles& particles() const { return particles_; }
  const MacGrid& velocity() const { return velocity_; }
  /// The faces the last P2G cleared and normalised (bench_roofline's byte model reads it).
  const P2gFootprint& p2gFootprint() const { return p2gFootprint_; }
  const CellField& liquidPhi() const { return liquidPhi_; }
  const CellField& pressure() const { return pressure_; }
  const NodeField& solidPhi() const { return solidPhiNodes_; }
  const ObstacleSet& obstacles() const { return obstacles_; }
  /// Narrow band R and combination band r in metres.
  double bandWidth() const { return scene_.solver.narrowBand.width * geometry_.h; }
  double combinationWidth() const { return scene_.solver.narrowBand.combination * geometry_.h; }
  /// NB-FLIP resampling cuts a cell of the resampling band to this many particles.
  int resampleMaxPerCell() const;

  /// Liquid volume (m^3): the volume the level set encloses, sub-cell accurate (enclosedVolume in
  /// levelset/LiquidVolume.h).
  double liquidVolume() const;
  /// What the liquid volume should be (initial + emitted - outflow), term by term.
  const VolumeAccount& volumeAccount() const { return volume_; }
  /// Starts the account afresh from the current volume (a state restored without one).
  void resetVolumeTarget() { volume_ = VolumeAccount{liquidVolume()}; }
  /// The divergence source (1/s) the last pressure solve applied (0 without volume correction).
  double lastDivergenceSource() const { return divergenceSource_; }
  /// 1/2 rho |u|^2 integrated over liquid cells (J).
  double kineticEnergy() const;
  /// Number of particles whose position is inside a solid obstacle (exact SDF < 0).
  std::size_t particlesInsideSolids() const;

  PhaseTimer& timer() { return timer_; }

  /// The tiles of the grid the liquid's neighbourhood occupies (rebuilt after every substep from
  /// phi): air tiles are skipped by the CFL measure and copied by grid advection.
  const ActiveTiles& activeTiles() const { return tiles_; }
  /// false: the dense loops the active set replaces, for comparing the two (tests, benchmarks).
  void setActiveSet(bool enabled) { activeSet_ = enabled; }
  /// How far phi is a distance on each side of the surface (cells: redistancing's band), and
  /// how far the velocity is extrapolated into the air.
  RedistanceBand levelSetReach() const;
  int velocityReachCells() const;

 private:
  bool narrowBand() const { return scene_.solver.method == Method::NbFlip; }
  /// Grid advection advects phi^0 where phi is below this (and the active set's air starts here).
  float phiAdvectionLimit() const;

  // The phases of a substep, in order.
  void updateObstacles(double t);
  void advectParticles(double dt);
  void advectGrid(double dt);
  void advectGridVelocity(double dt);
  void emitLiquid(double t);
  void imposeEmitterVelocity(double t);
  void transferParticlesToGrid();
  void updateLevelSet();
  void combineVelocities();
  void applyForces(double dt);
  PressureResult solvePressure(double dt);
  void extrapolateVelocity();
  void transferGridToParticles();
  /// NB-FLIP resampling, in two parts around G2P: the deletions, and the new particles staged in
  /// scratch_; then addResampledParticles() appends those.
  void resampleParticles(double t);
  void addResampledParticles();
  // The volume account, measured beside the phases (timed as "volume").
  void accountOutflow(double dt);
  /// Liquid volume inside the union of the emitters active at t (phi as it is, or carried along
  /// dt first).
  double liquidInEmitters(double t, double dt, const CellField& phi, bool advect,
                          CellField& scratch);
  void holdSurfaceVolume();

  // Helpers.
  /// f(settings, shape, lo, hi) for every emitter active at t, with the cells its bounds overlap.
  template <class F>
  void forEachActiveEmitter(double t, F&& f) const;
  bool emitterActive(std::size_t e, double t) const;
  void closeThinSolids(double t);
  void pushParticlesOutOfSolids(double t);
  /// Whether x may be near a solid: the node samples of the solid distance are within sqrt(3) h
  /// of the exact distance, so beyond two cells the exact one (slow for a mesh) is not needed.
  bool nearSolid(const Vec3d& x) const;
  /// Whether a new particle at x keeps kSeedClearanceCells (ParticleSeeder.h) from every solid.
  bool clearOfSolids(const Vec3d& x, double t) const;
  void keepParticlesInDomain();
  void buildPressurePhi();
  /// liquidPhi = closing of min(gridPhi + gridShift, particle phi); gridPhi may be null.
  void combineWithParticlePhi(const CellField* gridPhi, float gridShift);
  double particleRadius() const;
  double surfaceErosion() const;
  /// How deep below phi = 0 NB-FLIP keeps particles (metres): R from the particles' surface.
  double particleBandDepth() const;
  /// Throws a Failure naming `phase` and the frame when a particle's position or velocity is
  /// NaN or infinite: caught where it arises, before anything indexes the grid with it.
  void checkFinite(const char* phase) const;
  /// "at t = 0.0333 s (frame 1)": where a failing substep stands.
  std::string whereNow() const;
  void updateActiveTiles();

  Scene scene_;
  GridGeometry geometry_;
  ObstacleSet obstacles_;
  std::vector<PlacedShape> fluidShapes_;
  std::vector<PlacedShape> emitterShapes_;
  std::vector<std::size_t> earlierOverlapping_;  ///< liquidInEmitters: one slot per emitter
  PhaseTimer timer_;

  double time_ = 0.0;
  std::uint64_t substepCount_ = 0;
  bool staticSolidsSampled_ = false;
  bool activeSet_ = true;
  ActiveTiles tiles_;
  VolumeAccount volume_;
  double divergenceSource_ = 0.0;
  double rawVolume_ = 0.0;
  double emitterLiquidBefore_ = 0.0;
  double substepEnd_ = 0.0;
  CellFlags emitterCells_;       ///< cells the surface hold leaves to the emitters
  ShiftedVolume shiftedVolume_;  ///< the surface hold's measure, its buffers kept

  // State carried between substeps.
  Particles particles_;
  MacGrid velocity_;     ///< u^n, extrapolated into air and solids
  CellField liquidPhi_;  ///< phi^n, signed distance, negative in liquid
  CellField pressure_;   ///< Pa, of the last solve (output; each solve starts from zero)

  // Obstacles sampled for the current substep.
  NodeField solidPhiNodes_;
  CellField solidPhiCells_;
  MacGrid solidVelocity_;
  FaceWeights faceOpen_;

  // Per-substep work arrays, allocated once.
  ParticleBins bins_;
  MacGrid gridAdvected_;      ///< u^0
  CellField phiAdvected_;     ///< phi^0
  MacGrid particleVelocity_;  ///< u^p
  FaceWeights particleWeight_;
  FaceMask particleMask_;
  P2gFootprint p2gFootprint_;     ///< the faces of u^p, its weights and mask P2G last wrote
  CellField phiScratch_;          ///< scratch for the level-set smoothing
  CellField pressurePhi_;         ///< phi extended into solid cells for the Poisson system
  MacGrid intermediateVelocity_;  ///< u* before forces and pressure (FLIP delta reference)
  FaceMask validFaces_;
  PressureWorkspace pressureWorkspace_;   ///< the Poisson system and PCG memory, reused
  LevelSetWorkspace levelSetWorkspace_;   ///< redistancing and extrapolation memory, reused
  std::vector<Vec3f> previousPositions_;  ///< positions before this substep's advection (solids)
  NodeField closedSolidPhi_;              ///< closeThinSolids' output, swapped in
  /// The particle phases' per-substep vectors, kept so that their storage is reused.
  struct ParticleScratch {
    std::vector<unsigned char> keep, newKeep;
    std::vector<int> toAdd;  ///< per cell of a non-air tile: particles the resampling adds
    std::vector<std::size_t> rowFirstSlot;  ///< per row of cells: its first new particle's slot
    std::vector<Vec3f> newPositions, newVelocities;
  } scratch_;
};

}  // namespace nbflip
