#include "server/WorkerPool.h"

#include <sys/wait.h>

#include <chrono>
#include <deque>
#include <numeric>
#include <sstream>

#include "server/JobJson.h"
#include "server/JobProcess.h"
#include "server/Log.h"
#include "solver/io/RunLayout.h"
#include "solver/scene/SceneJson.h"
#include "solver/sim/FrameStats.h"
#include "solver/sim/Simulation.h"

namespace nbflip::server {

namespace {

using Clock = std::chrono::steady_clock;

/// The longest pause between two attempts to write to a full store.
constexpr std::chrono::seconds kStoreFullMaxWait(30);

/// Turns the job process's reports (the runner's callbacks, relayed) into store rows and events.
/// Progress between frames is throttled (a substep can take microseconds at small resolutions; the
/// event log must not grow with them).
class JobObserver : public SimulationObserver {
 public:
  JobObserver(JobStore& store, Metrics& metrics, const JobRecord& job)
      : store_(store), metrics_(metrics), id_(job.id), progress_(job.progress) {}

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

 private:
  JobStore& store_;
  Metrics& metrics_;
  std::string id_;
  JobProgress progress_;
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
  std::chrono::seconds storeFullWait(0);  ///< 0 while the store writes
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
        if (storeFullWait.count() > 0) logLine("info", "the job store can write again");
        storeFullWait = std::chrono::seconds(0);
      } catch (const StoreFullError&) {
        // Retried with a growing pause, logged once: a full disk must not spin the worker or
        // flood the log. A new submission (wake) means space is back and retries at once.
        if (storeFullWait.count() == 0)
          logLine("error", "the job store's disk is full; no job starts until space is freed");
        storeFullWait =
            std::min(std::max(storeFullWait * 2, std::chrono::seconds(1)), kStoreFullMaxWait);
      } catch (const std::exception& e) {
        logLine("error", "cannot claim a job", {{"error", e.what()}});
      }
      if (!job) {
        cv_.wait_for(lock, std::max(storeFullWait, std::chrono::seconds(1)));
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

/// How a job's process ended, as the store records it.
struct WorkerPool::Ending {
  JobStatus status = JobStatus::Failed;
  bool suspended = false;        ///< checkpointed for a restart: back to the queue front
  std::string error;             ///< for a failure (may name server paths: stripped before storing)
  std::string crashReason;       ///< set when the process died: retried once, unless it repeats
  std::uint64_t peakBytes = 0;   ///< the process's peak address space (0 = not reported)
  std::uint64_t limitBytes = 0;  ///< its RLIMIT_AS
};

namespace {

/// The report lines of one job process, fed to the JobObserver the in-process runner used.
struct ReportReader {
  ReportReader(JobObserver& o, int frame) : observer(o), lastFrame(frame) {}
  JobObserver& observer;
  int lastFrame;  ///< the last frame reported done (the job's own before this attempt)
  bool outOfMemory = false;
  std::optional<std::string> outcome;  ///< the "end" line's
  std::optional<std::string> error;    ///< the "error" line's
  std::uint64_t peakBytes = 0;         ///< the process's VmPeak, from the "end" line

  /// False for a line that is not a report (the worker then stops the process).
  bool read(const std::string& line) {
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_object()) return false;
    try {
      const std::string type = j.at("type").get<std::string>();
      if (type == "start") {
        observer.onStart(j.at("first_frame").get<int>(), j.at("frames").get<int>());
      } else if (type == "substep") {
        observer.onSubstep(j.at("frame").get<int>(), j.at("sim_time").get<double>());
      } else if (type == "frame") {
        const FrameStats stats = j.at("stats").get<FrameStats>();
        lastFrame = stats.frame;
        observer.onFrame(stats, j.at("frames").get<int>());
      } else if (type == "oom") {
        outOfMemory = true;
      } else if (type == "end") {
        outcome = j.at("outcome").get<std::string>();
        peakBytes = j.value("peak_address_space_bytes", std::uint64_t{0});
      } else if (type == "error") {
        error = j.at("message").get<std::string>();
      }
      return true;
    } catch (const nlohmann::json::exception&) {
      return false;
    }
  }
};

std::uint64_t meshBytes(const RunLayout& run) {
  std::uint64_t bytes = 0;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(run.meshesDir(), ec), end; !ec && it != end;
       it.increment(ec)) {
    const auto size = it->file_size(ec);
    if (!ec) bytes += size;
  }
  return bytes;
}

}  // namespace

WorkerPool::Ending WorkerPool::runProcess(const JobRecord& job, Control& control) {
  const RunLayout run(options_.jobsDir / job.id);
  SceneParseResult parsed = parseSceneText(job.sceneJson);
  if (!parsed.ok()) {
    throw std::runtime_error("stored scene no longer validates: " + parsed.errors[0].pointer + " " +
                             parsed.errors[0].reason);
  }
  const JobLimits limits =
      jobLimits(*parsed.scene, meshBytes(run), options_.threadsPerJob, options_.limits);
  JobSpec spec;
  spec.id = job.id;
  spec.dir = run.dir();
  spec.sceneJson = job.sceneJson;
  spec.meshesJson = job.meshesJson;
  spec.resume = std::filesystem::exists(run.checkpointFile());
  spec.threads = limits.threads;

  JobProcess child(options_.executable, spec, limits);
  logLine("info", "job started",
          {{"job", job.id},
           {"resume", spec.resume},
           {"attempt", job.attempts},
           {"pid", child.pid()},
           {"memory_limit_bytes", limits.addressSpaceBytes}});
  JobObserver observer(store_, metrics_, job);
  ReportReader reports(observer, job.progress.frame);
  const auto started = Clock::now();
  bool cancelSent = false, suspendSent = false, overTime = false, unreadable = false;
  while (!child.reportClosed()) {
    // A child that no longer reads commands is exiting: its report closes soon.
    if (!cancelSent && control.cancel) {
      child.send(kCancelCommand);
      cancelSent = true;
    }
    if (!suspendSent && suspend_) {
      child.send(kSuspendCommand);
      suspendSent = true;
    }
    if (!overTime && limits.wallSeconds > 0 &&
        std::chrono::duration<double>(Clock::now() - started).count() > limits.wallSeconds) {
      overTime = true;
      child.kill();
    }
    // A short wait: cancel and suspend are noticed here, not by a wake-up of the poll.
    const std::optional<std::string> line = child.readLine(std::chrono::milliseconds(50));
    if (line && !reports.read(*line) && !unreadable) {
      unreadable = true;
      child.kill();
    }
  }
  // The report closes when the process exits; one that lingers after closing it is killed.
  const int status = child.wait(std::chrono::seconds(10));

  Ending end;
  end.peakBytes = reports.peakBytes;
  end.limitBytes = limits.addressSpaceBytes;
  const std::string atFrame = " at frame " + std::to_string(std::max(0, reports.lastFrame + 1));
  const bool exitedWith0 = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (exitedWith0 && reports.outcome == "completed") {
    end.status = JobStatus::Succeeded;
  } else if (exitedWith0 && reports.outcome == "suspended") {
    end.suspended = true;
  } else if ((exitedWith0 && reports.outcome == "cancelled") || control.cancel) {
    // A cancelled job is cancelled however its process ended.
    end.status = JobStatus::Cancelled;
  } else if (WIFEXITED(status) && WEXITSTATUS(status) == 1 && reports.error) {
    end.error = *reports.error;
  } else if (overTime) {
    std::ostringstream limit;
    limit << limits.wallSeconds;
    end.error = "the job ran longer than this server's limit of " + limit.str() + " s" + atFrame;
  } else if (reports.outOfMemory ||
             (WIFEXITED(status) && WEXITSTATUS(status) == kExitOutOfMemory)) {
    // Deterministic: the same limit runs out at the same place again, so no retry.
    end.error = "the solver ran out of memory (limit " + formatBytes(limits.addressSpaceBytes) +
                ")" + atFrame;
  } else if (unreadable) {
    end.error = "the job process sent a report that is not one" + atFrame;
  } else {
    end.crashReason = "the solver crashed: " + describeWaitStatus(status) + atFrame;
  }
  return end;
}

void WorkerPool::run(const JobRecord& job, Control& control) {
  const RunLayout run(options_.jobsDir / job.id);
  const auto started = Clock::now();
  Ending end;
  try {
    end = runProcess(job, control);
  } catch (const StoreFullError& e) {
    // Progress could not be recorded: not the job's fault. It goes back to the queue (its
    // process is gone) and resumes from its checkpoint once the disk has space.
    logLine("error", "job stopped: the job store's disk is full", {{"job", job.id}});
    end.suspended = true;
  } catch (const std::exception& e) {
    end.error = e.what();
  }
  // The log keeps the whole message for the operator; clients see paths inside the job folder
  // relative to it, and nothing of where the server keeps its data.
  const std::string shownError = withoutServerPaths(end.error, run.dir(), options_.jobsDir);
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  const auto record = [&] {
    if (end.suspended) {
      store_.requeueFront(job.id);
      logLine("info", "job suspended for restart", {{"job", job.id}, {"seconds", seconds}});
      return;
    }
    if (!end.crashReason.empty()) {
      const bool retried = store_.retryAfterCrash(job.id, end.crashReason);
      logLine(retried ? "warn" : "error",
              retried ? "job process crashed; the job is retried" : "job process crashed again",
              {{"job", job.id}, {"reason", end.crashReason}, {"seconds", seconds}});
      if (retried) cv_.notify_all();
      return;
    }
    store_.finish(job.id, end.status, shownError);
    logLine(end.status == JobStatus::Failed ? "warn" : "info", "job finished",
            {{"job", job.id},
             {"status", toString(end.status)},
             {"seconds", seconds},
             {"peak_address_space_bytes", end.peakBytes},
             {"memory_limit_bytes", end.limitBytes},
             {"error", end.error}});
  };
  // A full disk is waited out (the row would otherwise stay 'running' until a restart); any
  // other store error is logged, and recover() requeues the row on the next start.
  for (auto wait = std::chrono::seconds(1);; wait = std::min(wait * 2, kStoreFullMaxWait)) {
    try {
      record();
      return;
    } catch (const StoreFullError&) {
      logLine("error", "cannot record the job's end: the job store's disk is full",
              {{"job", job.id}, {"retry_seconds", wait.count()}});
    } catch (const std::exception& e) {
      logLine("error", "cannot record the job's end", {{"job", job.id}, {"error", e.what()}});
      return;
    }
    std::unique_lock lock(mutex_);
    if (cv_.wait_for(lock, wait, [this] { return stopping_; })) return;
  }
}

}  // namespace nbflip::server
