#include "solver/LiquidSolver.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range3d.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "solver/grid/BufferGrowth.h"
#include "solver/grid/ParallelLoops.h"
#include "solver/grid/PointBatch.h"
#include "solver/levelset/Advection.h"
#include "solver/levelset/LevelSet.h"
#include "solver/levelset/LiquidVolume.h"
#include "solver/particles/ParticleSeeder.h"
#include "solver/transfer/GridToParticle.h"
#include "solver/transfer/ParticleToGrid.h"

namespace nbflip {

namespace {

/// The shapes of scene items (obstacles, fluids, emitters), each with its motion.
template <class Item, class MotionOf>
std::vector<PlacedShape> placeShapes(const std::vector<Item>& items, const MotionOf& motionOf,
                                     const ShapeBuildOptions& opt) {
  std::vector<PlacedShape> placed;
  for (const Item& item : items)
    placed.push_back(makePlacedShape(item.shape, motionOf(item), opt));
  return placed;
}

double minDistance(const std::vector<PlacedShape>& shapes, const Vec3d& x, double t,
                   std::size_t* which = nullptr) {
  double best = kFarDistance;
  for (std::size_t n = 0; n < shapes.size(); ++n) {
    const double d = shapes[n].signedDistance(x, t);
    if (d < best) {
      best = d;
      if (which) *which = n;
    }
  }
  return best;
}

/// The cells a box overlaps, clamped to the grid.
void cellsOverlapping(const GridGeometry& g, const Aabb& box, Vec3i& lo, Vec3i& hi) {
  // Clamped in double: a shape far from a fine grid lies more cells away than an int holds.
  const auto cell = [&g](double x, int a) {
    return static_cast<int>(
        std::clamp(std::floor((x - g.origin[a]) / g.h), 0.0, double(g.cells[a] - 1)));
  };
  for (int a = 0; a < 3; ++a) {
    lo[a] = cell(box.min[a], a);
    hi[a] = cell(box.max[a], a);
  }
}

/// phi.interpolate(points[first + l]) for l < count (<= kLanes), into out (an
/// NBFLIP_BATCH_KERNEL: built for AVX2 and the baseline).
NBFLIP_BATCH_KERNEL void interpolateAtPoints(const CellField& phi, const Vec3f* points,
                                             std::size_t first, int count, double* out) {
  interpolateLanes(phi, loadLanes(points, first, count), out);
}

}  // namespace

ShapeBuildOptions LiquidSolver::shapeOptions(const Scene& scene, ShapeBuildOptions base) {
  const double h = scene.domain.geometry().h;
  base.cellSize = h;
  // A mesh SDF must be accurate wherever the solver looks: the narrow band plus what a substep
  // can move (cfl cells) plus the redistancing band.
  base.bandWidth = (scene.solver.narrowBand.width + scene.solver.cfl + 4.0) * h;
  return base;
}

LiquidSolver::LiquidSolver(const Scene& scene, const ShapeBuildOptions& shapeOptions)
    : scene_(scene), geometry_(scene.domain.geometry()) {
  const ShapeBuildOptions opt = LiquidSolver::shapeOptions(scene, shapeOptions);

  const auto motionOf = [](const auto& item) { return item.motion; };
  obstacles_ = ObstacleSet(placeShapes(scene.obstacles, motionOf, opt));
  fluidShapes_ = placeShapes(
      scene.fluids, [](const FluidSettings&) { return MotionSettings{}; }, opt);
  emitterShapes_ = placeShapes(scene.emitters, motionOf, opt);
  earlierOverlapping_.resize(emitterShapes_.size());

  const GridGeometry& g = geometry_;
  velocity_ = MacGrid(g);
  liquidPhi_ = makeCellField(g, kFarDistance);
  pressure_ = makeCellField(g);
  solidPhiNodes_ = makeNodeField(g, kFarDistance);
  solidPhiCells_ = makeCellField(g, kFarDistance);
  solidVelocity_ = MacGrid(g);
  faceOpen_ = FaceWeights(g, 1.0f);
  gridAdvected_ = MacGrid(g);
  phiAdvected_ = makeCellField(g);
  particleVelocity_ = MacGrid(g);
  particleWeight_ = FaceWeights(g);
  particleMask_ = FaceMask(g);
  p2gFootprint_ = P2gFootprint{};
  phiScratch_ = makeCellField(g);
  pressurePhi_ = makeCellField(g);
  intermediateVelocity_ = MacGrid(g);
  validFaces_ = FaceMask(g);
  particles_.withAffine = scene.solver.method == Method::Apic;
}

RedistanceBand LiquidSolver::levelSetReach() const {
  // In the liquid, what reads phi deepest is the particle band: R, plus a cell so that "deeper
  // than R" is still told apart after phi^0 + h. (A further cell, for the active set's deep
  // tiles, went: no phase reads them, and the 8-cell tiles with all their neighbours at the clamp
  // are nearly absent at these depths; one ring fewer took the level set of basin_dam 64^3 from
  // 14.2 to 13.4 ms per substep, 128^3 from 67 to 64.) In the air,
  // three cells, as the reference NB-FLIP extrapolates its level set (extrapolateLsSimple with
  // distance 3): the readers there are the CFL measure (phi < h), the outflow (dry beyond 2h),
  // the union of spheres (0.875 h), the smoothing (one cell) and grid advection, which advects
  // phi^0 only within this band. Farther into the air phi^0 cannot decide the surface: the new
  // phi is min(phi^0 + h, phi^p), and wherever the liquid moves into the air the band's
  // particles arrive with it and phi^p places the surface. Before, the air side reached cfl + 3
  // cells (8 at cfl 5) for grid advection's region alone, and redistancing 16 rings cost twice
  // what the 8 rings of this band do.
  const double width = scene_.solver.narrowBand.width;
  return RedistanceBand{static_cast<int>(std::ceil(width + 1.0)), 3};
}

int LiquidSolver::velocityReachCells() const {
  // Particles and grid samples are traced at most cfl cells through the grid velocity, from
  // anywhere phi < h, and the trilinear stencil reads one face farther (plus a cell of margin).
  const double width = scene_.solver.narrowBand.width, cfl = scene_.solver.cfl;
  return static_cast<int>(std::ceil(std::max(width + 2.0, cfl + 3.0)));
}

// ---------------------------------------------------------------------------------------------
// Initial state

void LiquidSolver::initialize() {
  const GridGeometry& g = geometry_;
  const double h = g.h;
  time_ = 0.0;
  substepCount_ = 0;
  updateObstacles(0.0);

  // Liquid level set: union of the fluid shapes minus the solids.
  forEachSample(liquidPhi_.dims(), [&](int i, int j, int k) {
    const Vec3d x = liquidPhi_.position(i, j, k);
    const double fluid = minDistance(fluidShapes_, x, 0.0);
    liquidPhi_(i, j, k) = static_cast<float>(std::max(fluid, -double(solidPhiCells_(i, j, k))));
  });
  redistance(liquidPhi_, levelSetReach(), levelSetWorkspace_);

  // Grid velocity: the velocity of the fluid shape each face lies in. A component that every
  // fluid starts with at +0 is +0 on every face whichever shape holds it, so its distances are
  // not computed: they were most of the start-up (basin_dam 128^3: 0.40 of 0.95 s).
  for (int a = 0; a < 3; ++a) {
    auto& f = velocity_[a];
    const bool allAtRest =
        std::all_of(scene_.fluids.begin(), scene_.fluids.end(), [&](const FluidSettings& fl) {
          const float v = static_cast<float>(fl.velocity[a]);
          return v == 0.0f && !std::signbit(v);
        });
    if (allAtRest) {
      f.fill(0.0f);
      continue;
    }
    forEachSample(f.dims(), [&](int i, int j, int k) {
      std::size_t which = 0;
      const double d = minDistance(fluidShapes_, f.position(i, j, k), 0.0, &which);
      f(i, j, k) = d < h ? static_cast<float>(scene_.fluids[which].velocity[a]) : 0.0f;
    });
  }

  // Particles: particles_per_cell jittered samples per cell (stratified on a 2x2x2 lattice when
  // the count allows), kept where the exact fluid SDF is negative. NB-FLIP only seeds the band.
  const int ppc = scene_.solver.particlesPerCell;
  const double band = particleBandDepth();
  const bool nb = narrowBand();
  const ParticleSeeder seeder(g, scene_.solver.seed);
  const bool stratified = ppc % 8 == 0;  // a 2x2x2 lattice of jittered samples
  std::vector<std::vector<Vec3f>> perSlabPos(g.cells.z());
  std::vector<std::vector<Vec3f>> perSlabVel(g.cells.z());
  tbb::parallel_for(0, g.cells.z(), [&](int k) {
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i) {
        const float phi = liquidPhi_(i, j, k);
        if (phi > 0.9 * h) continue;            // no liquid can be in this cell
        if (nb && phi < -(band + h)) continue;  // deep inside: NB-FLIP keeps no particles
        for (int s = 0; s < ppc; ++s) {
          const Vec3d x = seeder.position(SeedPurpose::Initial, 0, Vec3i(i, j, k), s, stratified);
          std::size_t which = 0;
          if (minDistance(fluidShapes_, x, 0.0, &which) >= 0.0) continue;
          if (!clearOfSolids(x, 0.0)) continue;
          if (nb && liquidPhi_.interpolate(x) < -band) continue;
          perSlabPos[k].push_back(x.cast<float>());
          perSlabVel[k].push_back(scene_.fluids[which].velocity.cast<float>());
        }
      }
  });
  particles_.clear();
  particles_.withAffine = scene_.solver.method == Method::Apic;
  for (int k = 0; k < g.cells.z(); ++k) {
    particles_.position.insert(particles_.position.end(), perSlabPos[k].begin(),
                               perSlabPos[k].end());
    particles_.velocity.insert(particles_.velocity.end(), perSlabVel[k].begin(),
                               perSlabVel[k].end());
  }
  particles_.numberNew();
  if (scene_.solver.method == Method::Apic)
    particles_.affine.assign(particles_.size(), Mat3f::Zero());

  FaceMask valid(g);
  for (int a = 0; a < 3; ++a) {
    forEachSample(valid[a].dims(), [&](int i, int j, int k) {
      valid[a](i, j, k) = cellFieldAtFace(liquidPhi_, a, i, j, k) < h ? 1 : 0;
    });
  }
  extrapolate(velocity_, valid, velocityReachCells(), levelSetWorkspace_);
  pressure_.fill(0.0f);
  volume_ = VolumeAccount{};
  volume_.initial = liquidVolume();
  divergenceSource_ = 0.0;
  updateActiveTiles();
  checkFinite("initialize");
}

void LiquidSolver::updateActiveTiles() {
  // Air from the widest region anything reads (advectGrid's phi region; the CFL measure reads
  // phi < h), deep at the redistancing clamp as the erosion leaves it.
  const double h = geometry_.h;
  const float deep =
      -static_cast<float>(levelSetReach().inside * h) + static_cast<float>(surfaceErosion());
  tiles_.build(liquidPhi_, phiAdvectionLimit(), deep);
}

// ---------------------------------------------------------------------------------------------
// Time stepping

double LiquidSolver::cflTimeStep() const {
  // Particles and the grid fields move through the grid velocity u^n (advectParticles and
  // advectGrid trace through velocity_), never with the particles' own velocities, so the CFL
  // speed is the grid's where something moves: every cell with phi < h (it holds every particle,
  // since the particle level set puts phi < h at each one). The particles' own velocities are
  // no measure of that: FLIP keeps each particle's deviation from the grid (only the PIC share,
  // 3% a substep, damps it), and where the surge runs up a wall corner patches of particles carry
  // 1.3-1.6x the grid speed at their position (basin_dam 64^3: 7.3 m/s against 5.5 m/s, the
  // fastest liquid face 5.6 m/s), which set the step before while moving nothing that fast.
  // Per cell, the largest |u_a| of its two faces on each axis bounds the trilinear velocity in
  // it.
  const double h = geometry_.h;
  const Vec3i n = geometry_.cells;
  const float limit = static_cast<float>(h);
  const auto& u = velocity_[0];
  const auto& v = velocity_[1];
  const auto& w = velocity_[2];
  auto rowMax = [&](int j, int k, int i0, int i1, double m) {
    for (int i = i0; i < i1; ++i) {
      if (!(liquidPhi_(i, j, k) < limit)) continue;
      const float a = std::max(std::fabs(u(i, j, k)), std::fabs(u(i + 1, j, k)));
      const float b = std::max(std::fabs(v(i, j, k)), std::fabs(v(i, j + 1, k)));
      const float c = std::max(std::fabs(w(i, j, k)), std::fabs(w(i, j, k + 1)));
      const double s =
          static_cast<double>(a) * a + static_cast<double>(b) * b + static_cast<double>(c) * c;
      // std::max would drop a NaN; infinity stands for it (and for itself) below.
      m = std::isfinite(s) ? std::max(m, s) : std::numeric_limits<double>::infinity();
    }
    return m;
  };
  const auto larger = [](double a, double b) { return std::max(a, b); };
  double umax2 = 0.0;
  if (activeSet_) {
    // Air tiles hold no cell with phi < h (they are built with phiAdvectionLimit() >= h).
    const auto& list = tiles_.nonAir();
    umax2 = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, list.size()), 0.0,
        [&](const tbb::blocked_range<std::size_t>& r, double m) {
          for (std::size_t t = r.begin(); t < r.end(); ++t) {
            Vec3i lo, hi;
            tiles_.cellRange(list[t], lo, hi);
            for (int k = lo.z(); k < hi.z(); ++k)
              for (int j = lo.y(); j < hi.y(); ++j)
                m = rowMax(j, k, lo.x(), hi.x(), m);
          }
          return m;
        },
        larger);
  } else {
    umax2 = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, n.y() * n.z()), 0.0,
        [&](const tbb::blocked_range<int>& rows, double m) {
          for (int row = rows.begin(); row < rows.end(); ++row)
            m = rowMax(row % n.y(), row / n.y(), 0, n.x(), m);
          return m;
        },
        larger);
  }
  if (!std::isfinite(umax2))
    throw std::runtime_error(
        "simulation became unstable: the grid velocity near the liquid is "
        "NaN or infinite " +
        whereNow() + "; lower solver.cfl or raise max_substeps");
  double umax = std::sqrt(umax2);
  for (const auto& e : scene_.emitters)
    umax = std::max(umax, e.velocity.norm());
  // Bridson's sqrt(5 h |g|) bounds the step where the liquid is slow: there no velocity limits
  // it, yet gravity changes the velocity by g dt within it and a still pool's spurious currents
  // grow with dt. Where the liquid moves faster, u^n alone sets the step (gravity acts after
  // advection, and the next step sees the velocity it built); adding the term there, as before,
  // cost 15% more steps at 64^3.
  umax = std::max(umax, std::sqrt(5.0 * h * scene_.gravity.norm()));
  return scene_.solver.cfl * h / std::max(umax, 1e-9);
}

FrameAdvance LiquidSolver::advanceTo(double frameEnd, const std::function<bool()>& shouldStop) {
  FrameAdvance out;
  const double frameDt = 1.0 / scene_.time.fps;
  const double minDt = frameDt / scene_.solver.maxSubsteps;
  const double eps = 1e-9 * frameDt;
  while (time_ < frameEnd - eps) {
    if (shouldStop && shouldStop()) {
      out.stopped = true;
      return out;
    }
    const double remaining = frameEnd - time_;
    double dt = std::max(cflTimeStep(), minDt);
    // Land exactly on the frame time; split the last two substeps evenly instead of leaving a
    // sliver step.
    if (dt >= remaining - eps) {
      dt = remaining;
    } else if (2.0 * dt > remaining) {
      dt = 0.5 * remaining;
    }
    const SubstepResult r = substep(dt);
    ++out.substeps;
    out.maxPcgIterations = std::max(out.maxPcgIterations, r.pressure.iterations);
    out.maxPcgResidual = std::max(out.maxPcgResidual, r.pressure.residual);
  }
  time_ = frameEnd;
  return out;
}

SubstepResult LiquidSolver::substep(double dt) {
  const double t1 = time_ + dt;
  substepEnd_ = t1;
  SubstepResult result;
  result.dt = dt;
  {
    auto p = timer_.phase("obstacles");
    updateObstacles(t1);
  }
  {
    // Before anything moves: the outflow and the emitters' fill are measured on the state the
    // substep starts from and the velocity it moves the liquid with.
    auto p = timer_.phase("volume");
    accountOutflow(dt);
    // phiScratch_ is free outside the level-set phase.
    if (!scene_.emitters.empty())
      emitterLiquidBefore_ = liquidInEmitters(t1, dt, liquidPhi_, true, phiScratch_);
  }
  {
    auto p = timer_.phase("advect_particles");
    advectParticles(dt);
    checkFinite("advect_particles");
  }
  if (narrowBand()) {
    auto p = timer_.phase("advect_grid");
    advectGrid(dt);
  }
  {
    auto p = timer_.phase("emit");
    emitLiquid(t1);
  }
  {
    auto p = timer_.phase("p2g");
    transferParticlesToGrid();
  }
  {
    auto p = timer_.phase("levelset");
    updateLevelSet();
  }
  {
    // An emitter adds what it filled of its shape beyond the liquid that flowed into it: the
    // liquid inside it now minus the previous liquid carried along this substep's velocity.
    // Both are read the same way, so a sliver of the shape that the level set never quite fills
    // is not counted again at every substep. pressurePhi_ is rebuilt before the solve.
    auto p = timer_.phase("volume");
    if (!scene_.emitters.empty())
      volume_.emitted +=
          liquidInEmitters(t1, dt, liquidPhi_, false, pressurePhi_) - emitterLiquidBefore_;
    if (scene_.solver.volumeCorrection) holdSurfaceVolume();
  }
  {
    // The level set is final for this substep from here on: the tiles built on it serve the
    // grid velocity's advection and the combination now, and the next substep's CFL measure and
    // phi advection.
    auto p = timer_.phase("active_set");
    updateActiveTiles();
  }
  if (narrowBand()) {
    auto p = timer_.phase("advect_grid");
    advectGridVelocity(dt);
    imposeEmitterVelocity(t1);
  }
  {
    auto p = timer_.phase("combine_velocity");
    combineVelocities();
  }
  {
    auto p = timer_.phase("forces");
    applyForces(dt);
  }
  {
    auto p = timer_.phase("pressure");
    result.pressure = solvePressure(dt);
  }
  {
    auto p = timer_.phase("extrapolate");
    extrapolateVelocity();
  }
  // NB-FLIP's resampling decides on the positions, the level set and the final grid velocity,
  // none of which G2P changes, and G2P updates each particle on its own: so the deletions come
  // first (G2P skips those particles, and its samples for the next trace need no compaction),
  // and the new particles, which take the grid velocity itself, are appended after it.
  if (narrowBand()) {
    auto p = timer_.phase("resample");
    resampleParticles(t1);
  }
  {
    auto p = timer_.phase("g2p");
    transferGridToParticles();
  }
  if (narrowBand()) {
    auto p = timer_.phase("resample");
    addResampledParticles();
  }
  checkFinite("g2p");
  time_ = t1;
  ++substepCount_;
  return result;
}

// ---------------------------------------------------------------------------------------------
// Phases

void LiquidSolver::updateObstacles(double t) {
  const bool moving = obstacles_.anyMoving();
  if (!moving && staticSolidsSampled_) return;
  obstacles_.sampleNodes(solidPhiNodes_, t);
  closeThinSolids(t);
  // Cell-centre solid phi as the mean of the 8 corners: consistent with the face fractions.
  forEachSample(solidPhiCells_.dims(), [&](int i, int j, int k) {
    float s = 0.0f;
    for (int c = 0; c < 8; ++c)
      s += solidPhiNodes_(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2));
    solidPhiCells_(i, j, k) = 0.125f * s;
  });
  obstacles_.sampleFaceVelocity(solidVelocity_, solidPhiNodes_, t);
  computeFaceOpenFractions(solidPhiNodes_, scene_.domain.boundary, faceOpen_);
  staticSolidsSampled_ = true;
}

void LiquidSolver::closeThinSolids(double t) {
  // A solid thinner than a cell can pass between two node layers: every node sample is positive,
  // every face stays open and the liquid falls through it. An SDF changes by at most the distance
  // travelled, so along a grid edge whose end values sum to less than h the solid may dip below
  // zero in between; there, sample the exact SDF along the edge and, if it does, close the end
  // closer to the solid (phi = -h/100). Thick solids never trigger the test, so their fractional
  // faces (Batty et al. 2007) are untouched.
  const double h = geometry_.h;
  const Vec3i n = solidPhiNodes_.dims();
  constexpr int kSamples = 8;  // finds solids at least h/8 thick
  NodeField& closed = closedSolidPhi_;
  closed = solidPhiNodes_;  // copy-assignment reuses the storage of the last substep
  forEachSample(solidPhiNodes_.dims(), [&](int i, int j, int k) {
    const float p = solidPhiNodes_(i, j, k);
    if (p <= 0.0f || p >= h) return;
    const Vec3d x0 = solidPhiNodes_.position(i, j, k);
    for (int axis = 0; axis < 3; ++axis)
      for (int dir = -1; dir <= 1; dir += 2) {
        Vec3i m(i, j, k);
        m[axis] += dir;
        if (m[axis] < 0 || m[axis] >= n[axis]) continue;
        const float q = solidPhiNodes_(m.x(), m.y(), m.z());
        // Close only the nearer end (ties: the lower index) so one layer of faces shuts.
        if (q <= 0.0f || p + q >= h || q < p || (q == p && dir < 0)) continue;
        for (int sIdx = 1; sIdx < kSamples; ++sIdx) {
          Vec3d x = x0;
          x[axis] += dir * h * sIdx / kSamples;
          if (obstacles_.signedDistance(x, t) < 0.0) {
            closed(i, j, k) = static_cast<float>(-0.01 * h);
            return;
          }
        }
      }
  });
  std::swap(solidPhiNodes_, closed);
}

void LiquidSolver::advectParticles(double dt) {
  // Only the solid push reads the positions before the step (copy-assignment reuses capacity).
  if (!obstacles_.empty()) copyWithHeadroom(previousPositions_, particles_.position);
  // The last G2P sampled velocity_ at these very positions, and neither has changed since (the
  // obstacles' update and the outflow's measure only read them); the particles the resampling
  // added after it have no sample, and the trace takes theirs itself.
  tracePoints(velocity_, dt, particles_.position, &particles_.sampledVelocity);
  particles_.sampledVelocity.clear();  // the particles have moved
  // Solids first, while particle indices still match previousPositions_; the push keeps
  // particles inside the domain box itself.
  pushParticlesOutOfSolids(time_ + dt);
  keepParticlesInDomain();
}

void LiquidSolver::advectGrid(double dt) {
  // phi^0 is advected within the level set's band (phiAdvectionLimit); outside it phi keeps its
  // value. u^0 waits for the new level set (advectGridVelocity).
  const ActiveTiles* tiles = activeSet_ ? &tiles_ : nullptr;
  const AdvectionRegion phiRegion{liquidPhi_, phiAdvectionLimit(), tiles};
  advectScalar(liquidPhi_, velocity_, dt, phiAdvected_, &phiRegion);
}

void LiquidSolver::advectGridVelocity(double dt) {
  // u^0 is read as a valid velocity only deeper than the combination band of the new level set
  // (combineVelocities), so it is advected exactly there, through u^n (velocity_ is untouched
  // until the forces). Elsewhere it keeps u^n, which the combination marks invalid. Advecting
  // before the level set was known took every face within phi^n < 3h: the whole band, the air
  // shell and where the liquid left (basin_dam 64^3: advect_grid 24.6 -> 19.6 ms per substep
  // when this changed).
  const ActiveTiles* tiles = activeSet_ ? &tiles_ : nullptr;
  const AdvectionRegion region{liquidPhi_, -static_cast<float>(combinationWidth()), tiles};
  advectVelocity(velocity_, velocity_, dt, gridAdvected_, &region);
}

bool LiquidSolver::emitterActive(std::size_t e, double t) const {
  const EmitterSettings& em = scene_.emitters[e];
  return t >= em.start && t <= em.end;
}

template <class F>
void LiquidSolver::forEachActiveEmitter(double t, F&& f) const {
  for (std::size_t e = 0; e < scene_.emitters.size(); ++e) {
    if (!emitterActive(e, t)) continue;
    const EmitterSettings& em = scene_.emitters[e];
    Vec3i lo, hi;
    cellsOverlapping(geometry_, emitterShapes_[e].worldBounds(t), lo, hi);
    f(em, emitterShapes_[e], lo, hi);
  }
}

void LiquidSolver::emitLiquid(double t) {
  const GridGeometry& g = geometry_;
  const int ppc = scene_.solver.particlesPerCell;
  const ParticleSeeder seeder(g, scene_.solver.seed);
  forEachActiveEmitter(t, [&](const EmitterSettings& em, const PlacedShape& shape, const Vec3i& lo,
                              const Vec3i& hi) {
    const Vec3i span = hi - lo + Vec3i::Ones();
    const std::size_t boxCells = static_cast<std::size_t>(span.x()) * span.y() * span.z();
    auto local = [&](const Vec3i& c) {
      return static_cast<std::size_t>(c.x() - lo.x()) +
             span.x() * (static_cast<std::size_t>(c.y() - lo.y()) +
                         static_cast<std::size_t>(span.y()) * (c.z() - lo.z()));
    };
    auto inBox = [&](const Vec3i& c) {
      return (c.array() >= lo.array()).all() && (c.array() <= hi.array()).all();
    };
    const Vec3f v = em.velocity.cast<float>();

    // Existing particles inside the emitter take its velocity (it is a velocity source), and are
    // counted per cell so the emitter tops each cell up to particles_per_cell.
    std::vector<int> count(boxCells, 0);
    for (std::size_t p = 0; p < particles_.size(); ++p) {
      const Vec3i c = cellOf(g, particles_.position[p]);
      if (!inBox(c)) continue;
      if (shape.signedDistance(particles_.position[p].cast<double>(), t) < 0.0) {
        particles_.velocity[p] = v;
        if (particles_.hasAffine()) particles_.affine[p].setZero();
      }
      ++count[local(c)];
    }
    for (int k = lo.z(); k <= hi.z(); ++k)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int i = lo.x(); i <= hi.x(); ++i) {
          int have = count[local(Vec3i(i, j, k))];
          for (int s = 0; s < 4 * ppc && have < ppc; ++s) {
            const Vec3d x = seeder.position(SeedPurpose::Emitter, substepCount_, Vec3i(i, j, k), s);
            if (shape.signedDistance(x, t) >= 0.0) continue;
            if (!clearOfSolids(x, t)) continue;
            particles_.add(x.cast<float>(), v);
            ++have;
          }
        }
    // The grid level set knows the emitter too (NB-FLIP's interior has no particles); the grid
    // velocity learns it once u^0 is advected (imposeEmitterVelocity).
    if (narrowBand()) {
      for (int k = lo.z(); k <= hi.z(); ++k)
        for (int j = lo.y(); j <= hi.y(); ++j)
          for (int i = lo.x(); i <= hi.x(); ++i) {
            const double d = shape.signedDistance(g.cellCenter(i, j, k), t);
            phiAdvected_(i, j, k) = std::min(phiAdvected_(i, j, k), static_cast<float>(d));
          }
    }
  });
}

void LiquidSolver::imposeEmitterVelocity(double t) {
  // The grid velocity knows the emitters too (NB-FLIP's interior has no particles): u^0 is the
  // emitter's velocity on the faces inside its shape.
  forEachActiveEmitter(t, [&](const EmitterSettings& em, const PlacedShape& shape, const Vec3i& lo,
                              const Vec3i& hi) {
    for (int a = 0; a < 3; ++a) {
      auto& f = gridAdvected_[a];
      const float v = static_cast<float>(em.velocity[a]);
      for (int k = lo.z(); k <= std::min(hi.z() + 1, f.dims().z() - 1); ++k)
        for (int j = lo.y(); j <= std::min(hi.y() + 1, f.dims().y() - 1); ++j)
          for (int i = lo.x(); i <= std::min(hi.x() + 1, f.dims().x() - 1); ++i)
            if (shape.signedDistance(f.position(i, j, k), t) < 0.0) f(i, j, k) = v;
    }
  });
}

void LiquidSolver::transferParticlesToGrid() {
  sortParticlesByCell(particles_, geometry_, bins_);
  particlesToGrid(particles_, bins_, particleVelocity_, particleWeight_, particleMask_,
                  p2gFootprint_);
}

void LiquidSolver::updateLevelSet() {
  if (narrowBand()) {
    // phi = min(phi^0 + h, phi^p): the advected surface may shrink by at most one cell per step,
    // the particles decide the surface in the band (Ferstl et al. 2016, section 4).
    combineWithParticlePhi(&phiAdvected_, static_cast<float>(geometry_.h));
  } else {
    combineWithParticlePhi(nullptr, 0.0f);
  }
}

void LiquidSolver::combineWithParticlePhi(const CellField* gridPhi, float gridShift) {
  // The union of spheres of radius 0.875 h closes every gap between jittered particles but puts
  // the surface that far beyond the outermost particles, while the liquid they sample ends about
  // 0.64 particle spacings beyond them (measured on a flat, still pool; the
  // test StillWater.StaysStillWithHydrostaticPressure holds it to a tenth of a cell). A
  // morphological closing removes the difference: redistance the union (true distances inside, so
  // no hole can reopen), then erode by delta = radius - 0.64 spacing.
  const float delta = static_cast<float>(surfaceErosion());
  // The particles are still sorted as P2G left them (bins_).
  const RedistanceBand reach = levelSetReach();
  const float far = static_cast<float>(reach.outside * geometry_.h);
  if (gridPhi)
    particleLevelSetMin(particles_, bins_, particleRadius(), far, *gridPhi, gridShift - delta,
                        liquidPhi_);
  else
    particleLevelSet(particles_, bins_, particleRadius(), far, liquidPhi_);
  smoothSurface(liquidPhi_, phiScratch_);
  redistance(liquidPhi_, reach, levelSetWorkspace_);
  // Erode, and no liquid inside solids: phi >= -solid_phi.
  forEachIndex(
      liquidPhi_.size(),
      [&](std::size_t c) { liquidPhi_[c] = std::max(liquidPhi_[c] + delta, -solidPhiCells_[c]); },
      8192);
}

float LiquidSolver::phiAdvectionLimit() const {
  // phi^0 is needed wherever the liquid can be after this substep (within cfl cells of it, plus
  // the interpolation stencil), but only within the level set's band: beyond it phi is the clamp
  // and the particles carry the surface (levelSetReach).
  const double h = geometry_.h;
  return static_cast<float>(std::min(scene_.solver.cfl + 2.0, double(levelSetReach().outside)) * h);
}

double LiquidSolver::particleRadius() const {
  // 0.5 sqrt(3) 1.01 h, as in the reference NB-FLIP implementation (mantaflow's
  // unionParticleLevelset with radiusFactor 1): jittered particles leave gaps up to a sub-cell
  // diagonal, and a smaller radius opens spurious air bubbles inside the liquid.
  return 0.5 * std::sqrt(3.0) * 1.01 * geometry_.h;
}

double LiquidSolver::particleBandDepth() const {
  // The paper's band -R <= phi <= 0 is measured on the particles' level set, the union of spheres
  // (as the reference implementation does: its phi is that union joined with phi^0 + h, never
  // eroded). Our phi is that union closed and eroded by delta, the liquid's own surface, which
  // lies delta inside the union's; R from it kept a band delta (0.55 h at 8 per cell) deeper
  // than the method's: 22% more particles on basin_dam 64^3 (163k against 133k mean over 60
  // frames), none of them within the combination band r = 2h that feeds the grid velocity.
  return std::max(bandWidth() - surfaceErosion(), combinationWidth());
}

int LiquidSolver::resampleMaxPerCell() const {
  // The reference keeps 8..16 per cell (twice the seeding density). A cell's count walks up and
  // down as particles stream through it, is lifted back to 8 whenever it falls below and cut only
  // above 16, so it ratchets up: on basin_dam 64^3 the cells of the resampling band held 11-12
  // on average from frame 30 on (8 at t = 0). A quarter above the seeding density keeps the
  // ratchet short: 19% fewer particles over the run (136k -> 110k mean), with the dam break's
  // front, kinetic energy and volume, the still tank and the sloshing tank as before. What is
  // cut is excess in cells that keep the seeding density, below the surface layer [-h, 0],
  // which is never resampled.
  const int ppc = scene_.solver.particlesPerCell;
  return ppc + std::max(1, ppc / 4);
}

double LiquidSolver::surfaceErosion() const {
  const double spacing = geometry_.h / std::cbrt(double(scene_.solver.particlesPerCell));
  return std::max(0.0, particleRadius() - 0.64 * spacing);
}

namespace {

/// The sharp switch of NB-FLIP (paper Eq. 5) over `count` faces whose phi is the mean of lo[t]
/// and hi[t]: particle velocity in the combination band (phi >= -r), the advected grid velocity
/// deeper inside, and u^0 marked invalid where the band has no particle data. A smooth blend
/// would inject energy. Branch-free over restrict pointers, in a call of its own so that GCC
/// vectorises it (through the row accessor and the short-circuit test it did not).
[[gnu::noinline]] void combineFaces(const float* __restrict lo, const float* __restrict hi,
                                    const unsigned char* __restrict mask,
                                    const float* __restrict up, const float* __restrict u0,
                                    float* __restrict out, unsigned char* __restrict valid,
                                    std::size_t count, double r) {
  for (std::size_t t = 0; t < count; ++t) {
    const float mean = 0.5f * (lo[t] + hi[t]);
    const double phiFace = mean;
    const bool fromParticles = (phiFace >= -r) & (mask[t] != 0);
    const float particle = up[t], grid = u0[t];  // both loaded: a select, not a branch
    out[t] = fromParticles ? particle : grid;
    valid[t] = static_cast<unsigned char>(fromParticles | (phiFace < -r));
  }
}

}  // namespace

void LiquidSolver::combineVelocities() {
  const double r = combinationWidth();
  const bool nb = narrowBand();
  // In an air tile (phi >= phiAdvectionLimit() > -r on every cell of it and its neighbours, so no
  // particle within a face's P2G reach either) every face would take the second branch below:
  // u^0 (in FLIP zero), invalid. Only the mark is written there. No reader takes an air tile's
  // u* for a value: G2P samples it at the particles (none within a face of an air tile), the
  // extrapolations read valid faces only, and the pressure leaves the air faces invalid, so that
  // the velocity's extrapolation and zeroing overwrite whatever the forces made of them.
  const ActiveTiles* tiles = activeSet_ ? &tiles_ : nullptr;
  for (int a = 0; a < 3; ++a) {
    auto& out = intermediateVelocity_[a];
    auto& valid = validFaces_[a];
    const auto& up = particleVelocity_[a];
    const auto& mask = particleMask_[a];
    const auto& u0 = gridAdvected_[a];
    forEachStretchByTile(
        out.dims(), tiles,
        [&](int i0, int i1, int j, int k) {
          const std::size_t f0 = out.index(i0, j, k), f1 = f0 + static_cast<std::size_t>(i1 - i0);
          std::fill(valid.array().data() + f0, valid.array().data() + f1,
                    static_cast<unsigned char>(0));
        },
        [&](int i0, int i1, int j, int k) {
          const std::size_t f0 = out.index(i0, j, k);
          if (!nb) {
            for (std::size_t f = f0; f < f0 + static_cast<std::size_t>(i1 - i0); ++f) {
              out[f] = mask[f] ? up[f] : 0.0f;
              valid[f] = mask[f];
            }
            return;
          }
          // The face's phi is the mean of its two cells. Where they advance one cell per face
          // the whole stretch goes to one call, the faces at the domain's x sides one by one.
          const CellFieldAlongFaceRow phiAtFace(liquidPhi_, a, j, k);
          const auto combine = [&](int b, int e) {
            const std::size_t f = f0 + static_cast<std::size_t>(b - i0);
            combineFaces(phiAtFace.lowCell(b), phiAtFace.highCell(b), mask.array().data() + f,
                         up.array().data() + f, u0.array().data() + f, out.array().data() + f,
                         valid.array().data() + f, static_cast<std::size_t>(e - b), r);
          };
          const int b = std::clamp(phiAtFace.strideBegin(), i0, i1);
          const int e = std::clamp(phiAtFace.strideEnd(out.dims().x()), b, i1);
          for (int i = i0; i < b; ++i)
            combine(i, i + 1);
          if (b < e) combine(b, e);
          for (int i = e; i < i1; ++i)
            combine(i, i + 1);
        });
  }
  // Faces next to the liquid without particle data get their neighbours' velocity.
  extrapolate(intermediateVelocity_, validFaces_, 2, levelSetWorkspace_);
}

void LiquidSolver::applyForces(double dt) {
  for (int a = 0; a < 3; ++a) {
    const float dv = static_cast<float>(scene_.gravity[a] * dt);
    auto& src = intermediateVelocity_[a].array().values();
    auto& dst = velocity_[a].array().values();
    forEachIndex(
        src.size(), [&](std::size_t f) { dst[f] = src[f] + dv; }, 8192);
  }
}

PressureResult LiquidSolver::solvePressure(double dt) {
  buildPressurePhi();
  PressureInput in{pressurePhi_,           faceOpen_, solidVelocity_,
                   scene_.domain.boundary, dt,        scene_.solver.density,
                   scene_.solver.pressure};
  // The last substep's pressure (kept in checkpoints, so a resumed run starts the same way).
  in.initialGuess = &pressure_;
  // Built on liquidPhi_ after the level set: pressurePhi_ is lower only in solid cells next to
  // liquid, so its air tiles hold no liquid either.
  if (activeSet_) in.tiles = &tiles_;
  if (scene_.solver.volumeCorrection) {
    auto p = timer_.phase("volume");
    // On the volume the particles and the advected grid gave, before the surface was moved to
    // the target: the drift of the liquid itself, which the surface shift only hides.
    divergenceSource_ =
        volumeCorrectionDivergence(volume_, rawVolume_, dt, scene_.solver.volumeCorrectionGain);
    in.divergenceSource = divergenceSource_;
  }
  return projectPressure(velocity_, in, pressure_, validFaces_, pressureWorkspace_);
}

void LiquidSolver::extrapolateVelocity() {
  // The projection marked only faces next to liquid or next to a solid cell that
  // buildPressurePhi filled from a liquid neighbour: within two cells of the liquid the tiles
  // were built on, as extrapolate's row skipping requires.
  extrapolate(velocity_, validFaces_, velocityReachCells(), levelSetWorkspace_,
              activeSet_ ? &tiles_ : nullptr);
  // Faces farther from the liquid than the extrapolation reaches are never read by particles or
  // the band; zero them so they cannot accumulate gravity step after step.
  for (int a = 0; a < 3; ++a) {
    auto& u = velocity_[a].array().values();
    const auto& valid = validFaces_[a].array().values();
    // A select rather than a conditional store: the loop vectorises (it runs over every face).
    forEachIndex(
        u.size(), [&](std::size_t f) { u[f] = valid[f] ? u[f] : 0.0f; }, 8192);
  }
}

void LiquidSolver::transferGridToParticles() {
  switch (scene_.solver.method) {
    case Method::Pic:
      gridToParticlesFlip(velocity_, intermediateVelocity_, 0.0, particles_);
      break;
    case Method::Flip:
    case Method::NbFlip:
      gridToParticlesFlip(velocity_, intermediateVelocity_, scene_.solver.flipRatio, particles_);
      break;
    case Method::Apic:
      gridToParticlesApic(velocity_, particles_);
      break;
  }
}

void LiquidSolver::resampleParticles(double t) {
  // Ferstl et al. 2016, section 4.2: delete particles deeper than R; in the resampling band
  // -R <= phi <= -h keep between particles_per_cell and resampleMaxPerCell() per cell, new
  // particles taking the grid velocity. Nothing is added or removed in [-h, 0] so the surface is
  // not disturbed. R is measured from the particles' own surface (particleBandDepth).
  const GridGeometry& g = geometry_;
  const double h = g.h;
  const double band = particleBandDepth();
  const int minCount = scene_.solver.particlesPerCell;
  const int maxCount = resampleMaxPerCell();
  const std::size_t n = particles_.size();

  std::vector<unsigned char>& keep = scratch_.keep;
  assignWithHeadroom(keep, n, static_cast<unsigned char>(1));
  // liquidPhi_.interpolate at the particles, kLanes at a time (the same values).
  forEachIndex((n + kLanes - 1) / kLanes,
               [&](std::size_t b) {
                 const std::size_t first = b * kLanes;
                 const int count = static_cast<int>(std::min<std::size_t>(kLanes, n - first));
                 double phi[kLanes];
                 interpolateAtPoints(liquidPhi_, particles_.position.data(), first, count, phi);
                 for (int l = 0; l < count; ++l)
                   if (phi[l] < -band) keep[first + static_cast<std::size_t>(l)] = 0;
               },
               256);

  // How many each band cell needs, and per row of cells the sum, so that the new particles get
  // fixed slots (in cell order, the same as a prefix sum over every cell) and are written in
  // parallel. Air tiles (phi >= phiAdvectionLimit() > -h, on the level set as it is now) hold no
  // cell of the resampling band (-R <= phi <= -h): every loop here skips them, and toAdd is
  // neither written nor read there (a dense fill and prefix sum were 7 of the 24 ms this phase
  // took per substep early in basin_dam 128^3).
  const Vec3i dims = liquidPhi_.dims();
  const ActiveTiles* tiles = activeSet_ ? &tiles_ : nullptr;
  std::vector<int>& toAdd = scratch_.toAdd;
  resizeWithHeadroom(toAdd, g.cellCount());
  std::vector<std::size_t>& rowFirst = scratch_.rowFirstSlot;
  const std::size_t rows = static_cast<std::size_t>(dims.y()) * dims.z();
  resizeWithHeadroom(rowFirst, rows + 1);
  const auto nothingInAir = [](int, int) {};
  parallelForRows(dims, [&](int j, int k) {
    std::size_t rowSum = 0;
    forEachStretchOfRow(tiles, dims.x(), j, k, nothingInAir, [&](int i0, int i1) {
      for (int i = i0; i < i1; ++i) {
        const std::size_t c = liquidPhi_.index(i, j, k);
        const double phi = liquidPhi_[c];
        toAdd[c] = 0;
        if (phi < -band || phi > -h) continue;
        int alive = 0;
        for (std::uint32_t p = bins_.begin(c); p < bins_.end(c); ++p) {
          if (!keep[p]) continue;
          if (alive >= maxCount)
            keep[p] = 0;  // too many: drop the cell's last ones
          else
            ++alive;
        }
        toAdd[c] = std::max(0, minCount - alive);
        rowSum += static_cast<std::size_t>(toAdd[c]);
      }
    });
    rowFirst[static_cast<std::size_t>(j) + static_cast<std::size_t>(dims.y()) * k + 1] = rowSum;
  });
  rowFirst[0] = 0;
  for (std::size_t r = 0; r < rows; ++r)
    rowFirst[r + 1] += rowFirst[r];
  const std::size_t added = rowFirst[rows];
  std::vector<Vec3f>& newPos = scratch_.newPositions;
  std::vector<Vec3f>& newVel = scratch_.newVelocities;
  std::vector<unsigned char>& newKeep = scratch_.newKeep;
  resizeWithHeadroom(newPos, added);
  resizeWithHeadroom(newVel, added);
  assignWithHeadroom(newKeep, added, static_cast<unsigned char>(0));
  const ParticleSeeder seeder(g, scene_.solver.seed);
  parallelForRows(dims, [&](int j, int k) {
    std::size_t slot =
        rowFirst[static_cast<std::size_t>(j) + static_cast<std::size_t>(dims.y()) * k];
    forEachStretchOfRow(tiles, dims.x(), j, k, nothingInAir, [&](int i0, int i1) {
      for (int i = i0; i < i1; ++i) {
        const std::size_t c = liquidPhi_.index(i, j, k);
        for (int s = 0; s < toAdd[c]; ++s, ++slot) {
          const Vec3d x = seeder.position(SeedPurpose::Resample, substepCount_, Vec3i(i, j, k), s);
          if (liquidPhi_.interpolate(x) > -0.5 * h) continue;
          if (!clearOfSolids(x, t)) continue;
          newPos[slot] = x.cast<float>();
          newVel[slot] = velocity_.velocity(x).cast<float>();
          newKeep[slot] = 1;
        }
      }
    });
  });

  particles_.compact(keep);
}

void LiquidSolver::addResampledParticles() {
  std::vector<unsigned char>& newKeep = scratch_.newKeep;
  for (std::size_t s = 0; s < newKeep.size(); ++s)
    if (newKeep[s]) particles_.add(scratch_.newPositions[s], scratch_.newVelocities[s]);
  newKeep.clear();  // staged once, added once
}

// ---------------------------------------------------------------------------------------------
// The volume account

namespace {

/// holdSurfaceVolume's shift over `count` cells: phi = max(phi + d, -solid phi) where phi minus
/// the erosion lies strictly between the clamps and the cell is not frozen (an emitter's). A
/// select of both values in a call of its own over restrict pointers, so that it vectorises:
/// with the early returns it ran one cell at a time over the whole box.
[[gnu::noinline]] void shiftSurface(float* __restrict phi, const float* __restrict solid,
                                    const unsigned char* __restrict frozen, std::size_t count,
                                    float d, float erosion, float insideClamp, float outsideClamp) {
  const auto shift = [&](std::size_t c, bool held) {
    const float distance = phi[c] - erosion;
    const bool keep = held | (distance <= insideClamp) | (distance >= outsideClamp);
    const float shifted = std::max(phi[c] + d, -solid[c]);
    phi[c] = keep ? phi[c] : shifted;
  };
  if (frozen) {
    for (std::size_t c = 0; c < count; ++c)
      shift(c, frozen[c] != 0);
  } else {
    for (std::size_t c = 0; c < count; ++c)
      shift(c, false);
  }
}

}  // namespace

void LiquidSolver::holdSurfaceVolume() {
  // The level set rebuilt from particles gains volume where they spread (spray, thin sheets) and
  // loses it where a sheet is thinner than the grid can hold: move the surface by the one
  // distance d that makes the measured volume the target (a global level-set volume correction;
  // at most half a cell, so a target out of reach is left to the divergence source). Inside an
  // emitter the emitter decides the liquid: a shift there would be refilled, and counted as
  // emitted, at the next substep, so those cells keep their value.
  const double h = geometry_.h;
  const double t = substepEnd_;
  const CellFlags* frozen = nullptr;
  forEachActiveEmitter(
      t, [&](const EmitterSettings&, const PlacedShape& shape, const Vec3i& lo, const Vec3i& hi) {
        if (!frozen) {
          if (emitterCells_.dims() != geometry_.cells)
            emitterCells_ = CellFlags(geometry_, Location::CellCenter);
          emitterCells_.fill(0);
          frozen = &emitterCells_;
        }
        for (int k = lo.z(); k <= hi.z(); ++k)
          for (int j = lo.y(); j <= hi.y(); ++j)
            for (int i = lo.x(); i <= hi.x(); ++i)
              if (shape.signedDistance(geometry_.cellCenter(i, j, k), t) < h)
                emitterCells_(i, j, k) = 1;
      });
  // One pass over the grid measures the volume and keeps the bricks a half-cell shift can
  // change; the secant's further measures read only those.
  rawVolume_ = shiftedVolume_.measure(liquidPhi_, 0.5 * h, frozen);
  const float d = static_cast<float>(
      offsetForVolume(shiftedVolume_, volume_.target(), 0.5 * h, 2e-4, volume_.surfaceArea));
  if (d == 0.0f) return;
  // Values at the redistancing clamp (more than the band from the surface, which d < h/2 cannot
  // reach) keep it, so that the active set still finds its air and deep tiles there.
  const float erosion = static_cast<float>(surfaceErosion());
  const RedistanceBand reach = levelSetReach();
  const float insideClamp = static_cast<float>(-0.999 * reach.inside * h);
  const float outsideClamp = static_cast<float>(0.999 * reach.outside * h);
  const std::size_t cells = liquidPhi_.size();
  constexpr std::size_t kChunk = 8192;
  forEachIndex((cells + kChunk - 1) / kChunk, [&](std::size_t chunk) {
    const std::size_t first = chunk * kChunk, count = std::min(kChunk, cells - first);
    shiftSurface(liquidPhi_.array().data() + first, solidPhiCells_.array().data() + first,
                 frozen ? frozen->array().data() + first : nullptr, count, d, erosion, insideClamp,
                 outsideClamp);
  });
}

void LiquidSolver::accountOutflow(double dt) {
  // Liquid crossing an open side leaves the domain (keepParticlesInDomain drops its particles):
  // the volume flux u.n dt through each boundary face, times the wet part of the face. The wet
  // part is the fraction of 4 x 4 points on the face where phi, read as liquidVolume() reads it
  // (the border cells' values extended to the face), is negative. Inflow cannot happen: there is
  // no liquid outside.
  const GridGeometry& g = geometry_;
  const double h = g.h;
  constexpr int kSub = 4;
  for (int a = 0; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      if (scene_.domain.boundary[2 * a + side] != Boundary::Open) continue;
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      const FaceField& u = velocity_[a];
      double flux = 0.0;  // serial: the same sum on any number of threads
      for (int jc = 0; jc < g.cells[c]; ++jc)
        for (int jb = 0; jb < g.cells[b]; ++jb) {
          Vec3i cell;
          cell[a] = side ? g.cells[a] - 1 : 0;
          cell[b] = jb;
          cell[c] = jc;
          if (liquidPhi_(cell.x(), cell.y(), cell.z()) > 2.0 * h) continue;  // dry
          Vec3i face = cell;
          face[a] += side;
          const double un = (side ? 1.0 : -1.0) * u(face.x(), face.y(), face.z());
          if (un <= 0.0) continue;
          int wet = 0;
          for (int sc = 0; sc < kSub; ++sc)
            for (int sb = 0; sb < kSub; ++sb) {
              Vec3d x;
              x[a] = side ? g.maxCorner()[a] : g.origin[a];
              x[b] = g.origin[b] + h * (jb + (sb + 0.5) / kSub);
              x[c] = g.origin[c] + h * (jc + (sc + 0.5) / kSub);
              wet += liquidPhi_.interpolate(x) < 0.0f ? 1 : 0;
            }
          flux += un * wet / double(kSub * kSub);
        }
      volume_.outflow += flux * h * h * dt;
    }
}

double LiquidSolver::liquidInEmitters(double t, double dt, const CellField& phi, bool advect,
                                      CellField& scratch) {
  // The volume of {phi < 0} inside each active emitter's shape: the measure of max(phi, shape
  // distance) over the bricks the emitter touches (enclosedVolumeNear reads one cell around them,
  // and the shape distance is positive there). With `advect`, phi is first carried along this
  // substep's velocity (semi-Lagrangian, as NB-FLIP's grid level set is). Overlapping emitters
  // partition their union: emitter e measures max(phi, d_e, -d_f) for each earlier active
  // emitter f, so liquid in both is counted once.
  const GridGeometry& g = geometry_;
  double inside = 0.0;
  forEachActiveEmitter(t, [&](const EmitterSettings& em, const PlacedShape& shape, const Vec3i& lo,
                              const Vec3i& hi) {
    const std::size_t e = static_cast<std::size_t>(&em - scene_.emitters.data());
    const Aabb bounds = shape.worldBounds(t);
    std::size_t earlierCount = 0;
    for (std::size_t f = 0; f < e; ++f) {
      if (!emitterActive(f, t)) continue;
      const Aabb b = emitterShapes_[f].worldBounds(t);
      const bool disjoint =
          (b.min.array() > bounds.max.array()).any() || (bounds.min.array() > b.max.array()).any();
      if (!disjoint) earlierOverlapping_[earlierCount++] = f;
    }
    const Vec3i lo1 = (lo - Vec3i::Ones()).cwiseMax(0);
    const Vec3i hi1 = (hi + Vec3i::Ones()).cwiseMin(g.cells - Vec3i::Ones());
    for (int k = lo1.z(); k <= hi1.z(); ++k)
      for (int j = lo1.y(); j <= hi1.y(); ++j)
        for (int i = lo1.x(); i <= hi1.x(); ++i) {
          const Vec3d x = g.cellCenter(i, j, k);
          const float p = advect ? phi.interpolate(backtrace(velocity_, x, dt)) : phi(i, j, k);
          double d = shape.signedDistance(x, t);
          for (std::size_t n = 0; n < earlierCount; ++n)
            d = std::max(d, -emitterShapes_[earlierOverlapping_[n]].signedDistance(x, t));
          scratch(i, j, k) = std::max(p, static_cast<float>(d));
        }
    inside += enclosedVolumeNear(scratch, lo, hi);
  });
  return inside;
}

// ---------------------------------------------------------------------------------------------
// Helpers

bool LiquidSolver::nearSolid(const Vec3d& x) const {
  return solidPhiNodes_.interpolate(x) <= 2.0 * geometry_.h;
}

bool LiquidSolver::clearOfSolids(const Vec3d& x, double t) const {
  return !nearSolid(x) || obstacles_.signedDistance(x, t) >= kSeedClearanceCells * geometry_.h;
}

void LiquidSolver::pushParticlesOutOfSolids(double t) {
  if (obstacles_.empty()) return;
  const double h = geometry_.h;
  const double margin = 0.05 * h;
  const Vec3d lo = geometry_.origin, hi = geometry_.maxCorner();
  std::vector<unsigned char>& keep = scratch_.keep;
  assignWithHeadroom(keep, particles_.size(), static_cast<unsigned char>(1));
  forEachIndex(particles_.size(), [&](std::size_t p) {
    Vec3d x = particles_.position[p].cast<double>();
    if (!nearSolid(x)) return;
    double d = obstacles_.signedDistance(x, t);
    if (d < margin && p < previousPositions_.size()) {
      // Entered a solid during the step: go back along the path to just before it. Pushing along
      // the gradient would pick the nearer surface, which for a solid thinner than the step is
      // the far side: the liquid would tunnel through.
      Vec3d start = previousPositions_[p].cast<double>();
      if (obstacles_.signedDistance(start, t) >= margin) {
        Vec3d end = x;
        for (int iter = 0; iter < 12; ++iter) {
          const Vec3d mid = 0.5 * (start + end);
          (obstacles_.signedDistance(mid, t) >= margin ? start : end) = mid;
        }
        x = start;
        d = obstacles_.signedDistance(x, t);
      }
    }
    // A solid that moved onto the particle: push along the SDF gradient and back inside the domain
    // box in turn: where a solid meets a wall the two constraints walk the particle out of the
    // wedge.
    for (int iter = 0; iter < 8 && d < margin; ++iter) {
      const Vec3d n = obstacles_.gradient(x, t, 0.25 * h);
      const double len = n.norm();
      if (len < 1e-12) break;
      x += (margin - d) * 1.01 * n / len;
      x = x.cwiseMax(lo + Vec3d::Constant(1e-3 * h)).cwiseMin(hi - Vec3d::Constant(1e-3 * h));
      d = obstacles_.signedDistance(x, t);
    }
    if (d < 0.0) keep[p] = 0;  // wedged where no free space is near: better lost than inside
    particles_.position[p] = x.cast<float>();
  });
  if (std::find(keep.begin(), keep.end(), 0) != keep.end()) particles_.compact(keep);
}

void LiquidSolver::keepParticlesInDomain() {
  const GridGeometry& g = geometry_;
  const auto& b = scene_.domain.boundary;
  const double margin = 1e-3 * g.h;
  const Vec3d lo = g.origin, hi = g.maxCorner();
  std::vector<unsigned char>& keep = scratch_.keep;
  assignWithHeadroom(keep, particles_.size(), static_cast<unsigned char>(1));
  bool anyLost = false;
  forEachIndex(particles_.size(), [&](std::size_t p) {
    Vec3f& x = particles_.position[p];
    for (int a = 0; a < 3; ++a) {
      if (x[a] < lo[a] + margin) {
        if (b[2 * a] == Boundary::Open)
          keep[p] = 0;
        else
          x[a] = static_cast<float>(lo[a] + margin);
      } else if (x[a] > hi[a] - margin) {
        if (b[2 * a + 1] == Boundary::Open)
          keep[p] = 0;
        else
          x[a] = static_cast<float>(hi[a] - margin);
      }
    }
  });
  for (unsigned char k : keep)
    anyLost |= (k == 0);
  if (anyLost) particles_.compact(keep);
}

void LiquidSolver::buildPressurePhi() {
  // A cell whose centre is inside a solid has no particles, so phi calls it air; left that way
  // the Poisson system would put p = 0 against every obstacle. Extend the liquid into such cells
  // from their liquid neighbours (Batty et al. 2007 do the same with their liquid phi).
  // Row by row: a copy, and the cells to extend only in rows that hold a solid cell (found by a
  // loop without branches; most rows hold none).
  const Vec3i n = geometry_.cells;
  parallelForRows(n, [&](int j, int k) {
    const float* phiRow = &liquidPhi_(0, j, k);
    const float* solidRow = &solidPhiCells_(0, j, k);
    float* out = &pressurePhi_(0, j, k);
    std::copy(phiRow, phiRow + n.x(), out);
    unsigned anySolid = 0;
    for (int i = 0; i < n.x(); ++i)
      anySolid |= static_cast<unsigned>(solidRow[i] < 0.0f);
    if (!anySolid) return;
    for (int i = 0; i < n.x(); ++i) {
      if (!(solidRow[i] < 0.0f && phiRow[i] >= 0.0f)) continue;
      const int off[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
      float best = phiRow[i];
      for (const auto& o : off) {
        const int ii = i + o[0], jj = j + o[1], kk = k + o[2];
        if (ii < 0 || jj < 0 || kk < 0 || ii >= n.x() || jj >= n.y() || kk >= n.z()) continue;
        best = std::min(best, liquidPhi_(ii, jj, kk));
      }
      out[i] = best;
    }
  });
}

std::string LiquidSolver::whereNow() const {
  const double fps = scene_.time.fps;
  char text[96];
  std::snprintf(text, sizeof text, "at t = %.6g s (frame %d)", time_,
                static_cast<int>(std::floor(time_ * fps + 1e-9)) + 1);
  return text;
}

void LiquidSolver::checkFinite(const char* phase) const {
  // A float is NaN or infinite exactly when its exponent bits are all set. Or-ing those tests
  // over the raw coordinates is a loop the compiler vectorises; Vec3f::allFinite per particle
  // with an early exit was not (0.5% of basin_dam 64^3's time, twice a substep).
  static_assert(sizeof(Vec3f) == 3 * sizeof(float));
  constexpr std::uint32_t kExponent = 0x7f800000u;
  const auto anyNonFinite = [&](const std::vector<Vec3f>& v, std::size_t begin, std::size_t end) {
    const float* x = v.data()->data();
    std::uint32_t bad = 0;
    for (std::size_t f = 3 * begin; f < 3 * end; ++f)
      bad |= (std::bit_cast<std::uint32_t>(x[f]) & kExponent) == kExponent;
    return bad != 0;
  };
  const bool bad = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, particles_.size(), 8192), false,
      [&](const auto& r, bool acc) {
        return acc || anyNonFinite(particles_.position, r.begin(), r.end()) ||
               anyNonFinite(particles_.velocity, r.begin(), r.end());
      },
      [](bool a, bool b) { return a || b; });
  if (bad)
    throw std::runtime_error(std::string("simulation became unstable: a particle's position or "
                                         "velocity is NaN or infinite after phase ") +
                             phase + " " + whereNow() + "; lower solver.cfl or raise resolution");
}

// ---------------------------------------------------------------------------------------------
// Measurements and state

double LiquidSolver::liquidVolume() const {
  return enclosedVolume(liquidPhi_);
}

double LiquidSolver::kineticEnergy() const {
  const double h = geometry_.h;
  const float wetBelow = static_cast<float>(h);
  const Vec3i n = geometry_.cells;
  // Deterministic splitting (one slab per leaf): the same sum on every run and thread count, so
  // two runs' stats.jsonl compare equal.
  const double sum = tbb::parallel_deterministic_reduce(
      tbb::blocked_range<int>(0, n.z(), 1), 0.0,
      [&](const tbb::blocked_range<int>& r, double acc) {
        for (int k = r.begin(); k < r.end(); ++k)
          for (int j = 0; j < n.y(); ++j)
            for (int i = 0; i < n.x(); ++i) {
              // phi >= h gives frac 0 without the division (most of a large box).
              if (liquidPhi_(i, j, k) >= wetBelow) continue;
              const double frac = std::clamp(0.5 - liquidPhi_(i, j, k) / h, 0.0, 1.0);
              if (frac <= 0.0) continue;
              const double u = 0.5 * (velocity_.u()(i, j, k) + velocity_.u()(i + 1, j, k));
              const double v = 0.5 * (velocity_.v()(i, j, k) + velocity_.v()(i, j + 1, k));
              const double w = 0.5 * (velocity_.w()(i, j, k) + velocity_.w()(i, j, k + 1));
              acc += frac * (u * u + v * v + w * w);
            }
        return acc;
      },
      std::plus<double>());
  return 0.5 * scene_.solver.density * sum * h * h * h;
}

std::size_t LiquidSolver::particlesInsideSolids() const {
  if (obstacles_.empty()) return 0;
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, particles_.size(), 4096), std::size_t{0},
      [&](const auto& r, std::size_t acc) {
        for (std::size_t p = r.begin(); p < r.end(); ++p)
          if (obstacles_.signedDistance(particles_.position[p].cast<double>(), time_) < 0.0) ++acc;
        return acc;
      },
      std::plus<std::size_t>());
}

SolverSnapshot LiquidSolver::snapshot() const {
  return SolverSnapshot{time_,      substepCount_, particles_, velocity_,
                        liquidPhi_, pressure_,     volume_};
}

void LiquidSolver::restore(SolverSnapshot s) {
  time_ = s.time;
  substepCount_ = s.substepCount;
  particles_ = std::move(s.particles);
  // As a checkpoint file would: the next trace samples afresh (Particles::sampledVelocity).
  particles_.sampledVelocity.clear();
  velocity_ = std::move(s.velocity);
  liquidPhi_ = std::move(s.liquidPhi);
  pressure_ = std::move(s.pressure);
  volume_ = s.volume;
  divergenceSource_ = 0.0;
  particles_.withAffine = scene_.solver.method == Method::Apic;
  if (particles_.withAffine && particles_.affine.size() != particles_.size())
    particles_.affine.assign(particles_.size(), Mat3f::Zero());
  staticSolidsSampled_ = false;
  updateObstacles(time_);
  updateActiveTiles();
}

}  // namespace nbflip
