#include "server/WorkerPool.h"

#include <chrono>
#include <deque>
#include <numeric>

#include "server/JobJson.h"
#include "server/Log.h"
#include "solver/errors/Errors.h"
#include "solver/io/RunLayout.h"
#include "solver/obstacles/Shape.h"
#include "solver/scene/SceneJson.h"
#include "solver/sim/Simulation.h"

namespace nbflip::server {

namespace {

using Clock = std::chrono::steady_clock;

/// Turns the runner's callbacks into store rows and events. Progress between frames is throttled
/// (a substep can take microseconds at small resolutions; the event log must not grow with them).
class JobObserver : public SimulationObserver {
 public:
  JobObserver(JobStore& store, Metrics& metrics, const JobRecord& job,
              const std::atomic<bool>& cancel, const std::atomic<bool>& suspend)
      : store_(store),
        metrics_(metrics),
        id_(job.id),
        progress_(job.progress),
        cancel_(cancel),
        suspend_(suspend) {}

  void onStart(int /*firstFrame*/, int frameCount) override { progress_.frames = frameCount; }

  void onSubstep(int /*frame*/, double simTime) override {
    progress_.simTime = simTime;
    const auto now = Clock::now();
    if (now - lastProgress_ < std::chrono::milliseconds(500)) return;
    lastProgress_ = now;
    store_.recordProgress(id_, progress_, dumpJson(progressToJson(progress_, JobStatus::Running)));
  }

  void onFrame(const FrameStats& stats, int frameCount) override {
    progress_.frame = stats.frame;
    progress_.frames = frameCount;
    progress_.simTime = stats.time;
    // ETA: mean wall time of the recent frames times the frames left. Frame 0 is the initial
    // state (no stepping), so it does not count.
    if (stats.frame > 0) {
      recentWallSeconds_.push_back(stats.wallSeconds);
      if (recentWallSeconds_.size() > 8) recentWallSeconds_.pop_front();
    }
    if (!recentWallSeconds_.empty()) {
      const double mean =
          std::accumulate(recentWallSeconds_.begin(), recentWallSeconds_.end(), 0.0) /
          static_cast<double>(recentWallSeconds_.size());
      progress_.etaSeconds = mean * std::max(0, frameCount - stats.frame);
    }
    nlohmann::json files = nlohmann::json::array();
    for (const std::string& f : stats.files) {
      if (const auto name = parseRunRelativeName(f)) files.push_back(publicName(name->file));
    }
    FrameRecord record;
    record.frame = stats.frame;
    record.progress = progress_;
    record.solverSeconds = stats.wallSeconds;
    record.frameEventJson = dumpJson({{"frame", stats.frame},
                                      {"time", stats.time},
                                      {"files", files},
                                      {"wall_seconds", stats.wallSeconds},
                                      {"particles", stats.particles}});
    record.progressEventJson = dumpJson(progressToJson(progress_, JobStatus::Running));
    store_.recordFrame(id_, record);
    metrics_.countFrame(stats.wallSeconds);
    lastProgress_ = Clock::now();
  }

  bool cancelRequested() override { return cancel_.load(); }
  bool suspendRequested() override { return suspend_.load(); }

 private:
  JobStore& store_;
  Metrics& metrics_;
  std::string id_;
  JobProgress progress_;
  const std::atomic<bool>& cancel_;
  const std::atomic<bool>& suspend_;
  Clock::time_point lastProgress_ = Clock::now();
  std::deque<double> recentWallSeconds_;
};

void replaceAll(std::string& text, const std::string& from, const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos;
       at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
}

/// The job's error as clients see it: "checkpoint '/srv/nbflip/jobs/ID/checkpoint.h5': ..."
/// becomes "checkpoint 'checkpoint.h5': ...", and any other path under the jobs folder loses
/// that folder.
std::string withoutServerPaths(std::string error, const std::filesystem::path& jobDir,
                               const std::filesystem::path& jobsDir) {
  replaceAll(error, jobDir.string() + "/", "");
  replaceAll(error, jobDir.string(), "the job's folder");
  replaceAll(error, jobsDir.string() + "/", "");
  replaceAll(error, jobsDir.string(), "the jobs folder");
  return error;
}

}  // namespace

WorkerPool::WorkerPool(JobStore& store, Metrics& metrics, WorkerOptions options)
    : store_(store), metrics_(metrics), options_(std::move(options)) {}

WorkerPool::~WorkerPool() {
  suspendAndStop();
}

void WorkerPool::start() {
  for (int i = 0; i < options_.workers; ++i)
    threads_.emplace_back([this] { loop(); });
}

void WorkerPool::wake() {
  cv_.notify_all();
}

int WorkerPool::runningCount() const {
  const std::lock_guard lock(mutex_);
  return static_cast<int>(running_.size());
}

bool WorkerPool::cancelRunning(const std::string& id, bool deleteAfter) {
  const std::lock_guard lock(mutex_);
  const auto it = running_.find(id);
  if (it == running_.end()) return false;
  if (deleteAfter) it->second->deleteAfter = true;
  it->second->cancel = true;
  return true;
}

void WorkerPool::removeJob(const std::string& id) {
  try {
    store_.purge(id);
  } catch (const std::exception& e) {
    logLine("error", "cannot remove a deleted job", {{"job", id}, {"error", e.what()}});
  }
  std::error_code ec;
  std::filesystem::remove_all(options_.jobsDir / id, ec);
}

void WorkerPool::suspendAndStop() {
  {
    const std::lock_guard lock(mutex_);
    stopping_ = true;
    suspend_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : threads_)
    t.join();
  threads_.clear();
}

void WorkerPool::loop() {
  for (;;) {
    std::optional<JobRecord> job;
    std::shared_ptr<Control> control;
    {
      std::unique_lock lock(mutex_);
      if (stopping_) return;
      // Claiming and registering under one lock: a cancel that finds the job running also
      // finds its control (see HttpApi's cancel sequence).
      try {
        job = store_.claimNext();
      } catch (const std::exception& e) {
        logLine("error", "cannot claim a job", {{"error", e.what()}});
      }
      if (!job) {
        cv_.wait_for(lock, std::chrono::seconds(1));
        continue;
      }
      control = std::make_shared<Control>();
      control->cancel = job->cancelRequested;
      running_[job->id] = control;
    }
    run(*job, *control);
    bool remove = false;
    {
      // Read deleteAfter where cancelRunning sets it, so a DELETE either reaches this worker or
      // finds the job gone from running_ and removes it itself.
      const std::lock_guard lock(mutex_);
      running_.erase(job->id);
      remove = control->deleteAfter;
    }
    if (remove) removeJob(job->id);
  }
}

void WorkerPool::run(const JobRecord& job, Control& control) {
  const RunLayout run(options_.jobsDir / job.id);
  const auto started = Clock::now();
  JobStatus outcome = JobStatus::Failed;
  std::string error;
  bool suspended = false;
  try {
    SceneParseResult parsed = parseSceneText(job.sceneJson);
    if (!parsed.ok()) {
      throw std::runtime_error("stored scene no longer validates: " + parsed.errors[0].pointer +
                               " " + parsed.errors[0].reason);
    }
    const nlohmann::json meshes = nlohmann::json::parse(job.meshesJson);
    RunOptions options;
    options.outDir = run.dir();
    options.threads = options_.threadsPerJob;
    options.resume = std::filesystem::exists(run.checkpointFile());
    options.meshLocator = [run, meshes](const std::string& name) -> std::filesystem::path {
      const auto it = meshes.find(name);
      if (it == meshes.end() || !it->is_string())
        throw Failure("mesh '" + name + "' was not uploaded with the job");
      return run.meshesDir() / it->get<std::string>();
    };
    logLine("info", "job started",
            {{"job", job.id}, {"resume", options.resume}, {"attempt", job.attempts}});
    JobObserver observer(store_, metrics_, job, control.cancel, suspend_);
    const RunSummary summary = runSimulation(*parsed.scene, options, &observer);
    switch (summary.outcome) {
      case RunSummary::Outcome::Completed:
        outcome = JobStatus::Succeeded;
        break;
      case RunSummary::Outcome::Cancelled:
        outcome = JobStatus::Cancelled;
        break;
      case RunSummary::Outcome::Suspended:
        suspended = true;
        break;
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  // The log keeps the whole message for the operator; clients see paths inside the job folder
  // relative to it, and nothing of where the server keeps its data.
  const std::string shownError = withoutServerPaths(error, run.dir(), options_.jobsDir);
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  try {
    if (suspended) {
      store_.requeueFront(job.id);
      logLine("info", "job suspended for restart", {{"job", job.id}, {"seconds", seconds}});
      return;
    }
    store_.finish(job.id, outcome, shownError);
    logLine(
        outcome == JobStatus::Failed ? "warn" : "info", "job finished",
        {{"job", job.id}, {"status", toString(outcome)}, {"seconds", seconds}, {"error", error}});
  } catch (const std::exception& e) {
    // The store is unwritable (disk full): the row stays 'running' and recover() requeues it.
    logLine("error", "cannot record the job's end", {{"job", job.id}, {"error", e.what()}});
  }
}

}  // namespace nbflip::server
