#pragma once
// Runs a scene frame by frame: steps the solver, writes the run directory (solver/io/RunLayout.h:
// the scene, the stats, the frame files and checkpoints), and reports progress. The CLI and
// nbflipd's workers both call this; the solver never sees HTTP (progress and cancellation go
// through SimulationObserver).
#include <filesystem>

#include "solver/shapes/Shape.h"
#include "solver/scene/Scene.h"
#include "solver/sim/FrameStats.h"

namespace nbflip {

class SimulationObserver {
 public:
  virtual ~SimulationObserver() = default;
  /// Before the first frame to run; firstFrame > 1 when resuming.
  virtual void onStart(int /*firstFrame*/, int /*frameCount*/) {}
  /// After every substep.
  virtual void onSubstep(int /*frame*/, double /*simTime*/) {}
  /// After frame k's files are on disk (frame 0 = the initial state).
  virtual void onFrame(const FrameStats& /*stats*/, int /*frameCount*/) {}
  /// Polled once per substep; true stops the run after writing nothing more.
  virtual bool cancelRequested() { return false; }
  /// Polled once per substep; true writes a checkpoint and stops (daemon shutdown).
  virtual bool suspendRequested() { return false; }
};

struct RunOptions {
  std::filesystem::path outDir;
  bool resume = false;      ///< continue outDir from its checkpoint.h5
  int threads = 0;          ///< 0 = all cores
  MeshLocator meshLocator;  ///< resolves mesh names (CLI: relative to the scene file)
};

struct RunSummary {
  enum class Outcome { Completed, Cancelled, Suspended };
  Outcome outcome = Outcome::Completed;
  int framesDone = 0;  ///< last frame on disk
  int frameCount = 0;
  double wallSeconds = 0.0;
};

/// Runs the scene. Throws std::runtime_error on failure (bad mesh, unwritable dir, NaN blow-up).
RunSummary runSimulation(const Scene& scene, const RunOptions& options,
                         SimulationObserver* observer = nullptr);

}  // namespace nbflip
