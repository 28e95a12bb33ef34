#pragma once
// The job queue's consumers: N worker threads take the oldest queued job from the store and run
// each in its own job process (server/JobProcess.h: nbflipd re-executed as `run-job`, with a
// memory limit and threadsPerJob solver threads). A worker relays cancel and shutdown to its
// process, records what it reports, and turns a crash into that job's failure alone.
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/JobLimits.h"
#include "server/JobStore.h"
#include "server/Metrics.h"

namespace nbflip::server {

struct WorkerOptions {
  std::filesystem::path jobsDir;  ///< DATA/jobs: one run dir per job id
  int workers = 1;
  int threadsPerJob = 1;
  /// The nbflipd binary the job processes run. /proc/self/exe is the daemon's own build, even
  /// after an upgrade replaced the file; tests running a daemon in-process name nbflipd here.
  std::filesystem::path executable = "/proc/self/exe";
  JobLimitSettings limits;
};

class WorkerPool {
 public:
  WorkerPool(JobStore& store, Metrics& metrics, WorkerOptions options);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void start();
  /// A job was queued: wake an idle worker now rather than at its next poll.
  void wake();
  /// Asks the worker running `id` (if any) to stop within one substep. With deleteAfter, the
  /// job's rows and run dir are removed once it has stopped. False when no worker runs it.
  bool cancelRunning(const std::string& id, bool deleteAfter);
  /// Graceful stop: no new jobs start; running ones checkpoint and go back to the queue front.
  void suspendAndStop();
  int runningCount() const;

 private:
  struct Control {
    std::atomic<bool> cancel{false};
    std::atomic<bool> deleteAfter{false};
  };

  void loop();
  struct Ending;
  void run(const JobRecord& job, Control& control);
  Ending runProcess(const JobRecord& job, Control& control);
  void removeJob(const std::string& id);

  JobStore& store_;
  Metrics& metrics_;
  WorkerOptions options_;
  std::vector<std::thread> threads_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::atomic<bool> suspend_{false};
  std::map<std::string, std::shared_ptr<Control>> running_;
};

}  // namespace nbflip::server
