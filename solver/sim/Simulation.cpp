#include "solver/sim/Simulation.h"

#include <chrono>
#include <future>
#include <map>
#include <stdexcept>
#include <utility>

#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>

#include "solver/LiquidSolver.h"
#include "solver/errors/Errors.h"
#include "solver/io/AtomicFile.h"
#include "solver/io/Checkpoint.h"
#include "solver/io/FrameWriter.h"
#include "solver/io/RunLayout.h"
#include "solver/scene/SceneJson.h"

namespace nbflip {

namespace fs = std::filesystem;

namespace {

/// The scene without its duration: a resumed run may extend the frame count (--frames).
nlohmann::json resumeIdentity(const Scene& scene) {
  nlohmann::json j = toJson(scene);
  j["time"].erase("duration");
  return j;
}

CheckpointData makeCheckpoint(const LiquidSolver& solver, int frame) {
  SolverSnapshot s = solver.snapshot();
  CheckpointData cp;
  cp.frame = frame;
  cp.time = s.time;
  cp.substepCount = s.substepCount;
  cp.geometry = solver.geometry();
  cp.particles = std::move(s.particles);
  cp.velocity = std::move(s.velocity);
  cp.liquidPhi = std::move(s.liquidPhi);
  cp.pressure = std::move(s.pressure);
  cp.volumeAccount = {s.volume.initial, s.volume.emitted, s.volume.outflow, s.volume.errorIntegral,
                      s.volume.surfaceArea};
  cp.sceneJson = resumeIdentity(solver.scene()).dump();
  return cp;
}

/// Writes checkpoints on a background thread, so that the next frame's substeps run while the
/// file is written (11.8 ms per substep at 64^3 was checkpoint writing alone). The data is a
/// copy taken at the frame, so the file holds exactly what a synchronous write would have, and
/// the write is atomic (writeCheckpoint), so a run killed meanwhile leaves the previous checkpoint.
/// One write at a time: wait() joins it and rethrows its error; a later checkpoint (the next one,
/// or a suspend's) waits first, so an older file never replaces a newer one. HDF5 calls are
/// serialised in H5Files, so frame files written meanwhile are safe.
class BackgroundCheckpoint {
 public:
  BackgroundCheckpoint() = default;
  BackgroundCheckpoint(const BackgroundCheckpoint&) = delete;
  BackgroundCheckpoint& operator=(const BackgroundCheckpoint&) = delete;
  ~BackgroundCheckpoint() {
    if (pending_.valid()) pending_.wait();  // an error is already propagating; keep it
  }

  void start(fs::path path, CheckpointData data) {
    wait();
    pending_ = std::async(std::launch::async, [path = std::move(path), data = std::move(data)] {
      writeCheckpoint(path, data);
    });
  }
  void wait() {
    if (pending_.valid()) pending_.get();
  }

 private:
  std::future<void> pending_;
};

class FrameLoop {
 public:
  FrameLoop(const Scene& scene, const RunOptions& options, SimulationObserver* observer)
      : scene_(scene),
        options_(options),
        observer_(observer),
        run_(options.outDir),
        solver_(scene, ShapeBuildOptions{options.meshLocator}) {}

  RunSummary run() {
    const auto start = std::chrono::steady_clock::now();
    fs::create_directories(run_.framesDir());
    writeFileAtomically(run_.sceneFile(), toJson(scene_).dump(2) + "\n");

    const int frameCount = scene_.time.frameCount();
    int firstFrame = 1;
    if (options_.resume && fs::exists(run_.checkpointFile())) {
      firstFrame = resumeFromCheckpoint() + 1;
    } else {
      fs::remove(run_.statsFile());
      solver_.initialize();
      finishFrame(0, FrameAdvance{}, 0.0, frameCount);
    }
    if (observer_) observer_->onStart(firstFrame, frameCount);

    RunSummary summary;
    summary.frameCount = frameCount;
    summary.framesDone = firstFrame - 1;
    for (int frame = firstFrame; frame <= frameCount; ++frame) {
      const auto frameStart = std::chrono::steady_clock::now();
      solver_.timer().reset();
      bool cancel = false, suspend = false;
      const FrameAdvance adv = solver_.advanceTo(frame / scene_.time.fps, [&] {
        if (!observer_) return false;
        observer_->onSubstep(frame, solver_.time());
        cancel = observer_->cancelRequested();
        suspend = !cancel && observer_->suspendRequested();
        return cancel || suspend;
      });
      if (adv.stopped) {
        if (suspend) {
          // Mid-frame state is fine to save: substeps depend only on the state, so the resumed
          // run takes exactly the substeps this one would have taken.
          checkpoint_.wait();
          writeCheckpoint(run_.checkpointFile(), makeCheckpoint(solver_, frame - 1));
          summary.outcome = RunSummary::Outcome::Suspended;
        } else {
          summary.outcome = RunSummary::Outcome::Cancelled;
        }
        break;
      }
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - frameStart).count();
      if (finished_.count(frame))
        replayFinishedFrame(frame, frameCount);
      else
        finishFrame(frame, adv, seconds, frameCount);
      summary.framesDone = frame;
    }
    checkpoint_.wait();  // the run's files are complete when it returns
    summary.wallSeconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summary;
  }

 private:
  int resumeFromCheckpoint() {
    CheckpointData cp = readCheckpoint(run_.checkpointFile());
    if (cp.sceneJson != resumeIdentity(scene_).dump())
      throw BadInput(run_.checkpointFile().string() +
                     " was written for a different scene; run without --resume");
    SolverSnapshot s;
    s.time = cp.time;
    s.substepCount = cp.substepCount;
    s.particles = std::move(cp.particles);
    s.velocity = std::move(cp.velocity);
    s.liquidPhi = std::move(cp.liquidPhi);
    s.pressure = std::move(cp.pressure);
    const std::vector<double>& v = cp.volumeAccount;
    if (v.size() == 5) s.volume = VolumeAccount{v[0], v[1], v[2], v[3], v[4]};
    solver_.restore(std::move(s));
    // A checkpoint from before the volume account: hold the volume it resumes with.
    if (v.size() != 5) solver_.resetVolumeTarget();
    keepFinishedFrames(cp.frame);
    return cp.frame;
  }

  /// Frames after the checkpoint whose stats line is on disk were finished before the stop (a
  /// line is appended only after its frame's files are in place; checkpoints are written in the
  /// background, so a hard kill can leave the newest one a frame or more behind). They are
  /// recomputed to reach the state, which is exact, but their files and lines are kept: a frame
  /// once announced never changes (an OpenVDB file is never byte-identical twice, its header
  /// carries a fresh UUID). The lines of later frames, if a shorter run is resumed, are dropped.
  void keepFinishedFrames(int checkpointFrame) {
    const int frameCount = scene_.time.frameCount();
    int last = checkpointFrame;
    for (FrameStats& s : readStatsLog(run_.statsFile()).frames) {
      if (s.frame <= checkpointFrame) continue;
      if (s.frame != last + 1 || s.frame > frameCount) break;  // a gap: recompute from there
      last = s.frame;
      finished_.emplace(s.frame, std::move(s));
    }
    truncateStatsLog(run_.statsFile(), last);
  }

  /// A frame finished by the stopped run: its checkpoint if one is due, and the observer hears
  /// of it again (nbflipd's store records each frame once).
  void replayFinishedFrame(int frame, int frameCount) {
    startCheckpointIfDue(frame, frameCount);
    if (observer_) observer_->onFrame(finished_.at(frame), frameCount);
  }

  void startCheckpointIfDue(int frame, int frameCount) {
    const int every = scene_.output.checkpointEvery;
    if (frame > 0 && every > 0 && (frame % every == 0 || frame == frameCount))
      checkpoint_.start(run_.checkpointFile(), makeCheckpoint(solver_, frame));
  }

  void finishFrame(int frame, const FrameAdvance& adv, double stepSeconds, int frameCount) {
    FrameStats st;
    st.frame = frame;
    st.time = solver_.time();
    st.particles = solver_.particles().size();
    st.liquidVolume = solver_.liquidVolume();
    const VolumeAccount& account = solver_.volumeAccount();
    st.targetVolume = account.target();
    st.volumeError = st.targetVolume > 0.0 ? st.liquidVolume / st.targetVolume - 1.0 : 0.0;
    st.emittedVolume = account.emitted;
    st.outflowVolume = account.outflow;
    st.kineticEnergy = solver_.kineticEnergy();
    st.substeps = adv.substeps;
    st.pcgIterations = adv.maxPcgIterations;
    st.pcgResidual = adv.maxPcgResidual;
    const PhaseTimer::Seconds& phases = solver_.timer().seconds();
    st.phaseSeconds = {phases.begin(), phases.end()};

    const auto outStart = std::chrono::steady_clock::now();
    const OutputSettings& out = scene_.output;
    if (frame % out.every == 0 || frame == frameCount) {
      const FrameInfo info{frame, solver_.time(), scene_.name, toString(scene_.solver.method)};
      const FrameData data{solver_.liquidPhi(), solver_.velocity(),  solver_.pressure(),
                           solver_.solidPhi(),  solver_.particles(), solver_.bandWidth()};
      for (const WrittenFile& f : writeFrameFiles(run_, out, info, data)) {
        st.files.push_back(fs::relative(f.path, options_.outDir).generic_string());
        st.bytesWritten += f.bytes;
      }
    }
    startCheckpointIfDue(frame, frameCount);
    const double outSeconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - outStart).count();
    st.phaseSeconds[kOutputPhase] = outSeconds;
    st.wallSeconds = stepSeconds + outSeconds;
    appendStats(run_.statsFile(), st);
    if (observer_) observer_->onFrame(st, frameCount);
  }

  const Scene& scene_;
  const RunOptions& options_;
  SimulationObserver* observer_;
  RunLayout run_;
  LiquidSolver solver_;
  std::map<int, FrameStats> finished_;  ///< frames a resumed run recomputes but keeps as they were
  BackgroundCheckpoint checkpoint_;     ///< last, so it is joined before the solver goes
};

}  // namespace

RunSummary runSimulation(const Scene& scene, const RunOptions& options,
                         SimulationObserver* observer) {
  // A per-run arena, not tbb::global_control: nbflipd runs several jobs at once, each with its
  // own thread budget.
  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  return arena.execute([&] { return FrameLoop(scene, options, observer).run(); });
}

}  // namespace nbflip
