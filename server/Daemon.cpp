#include "server/Daemon.h"

#include "server/JobProcess.h"
#include "server/Log.h"

namespace nbflip::server {

Daemon::Daemon(DaemonConfig config) : config_(std::move(config)) {}

Daemon::~Daemon() {
  shutdown();
  // The store's threads call into the workers: stop them while the workers still exist.
  if (store_) store_->setLeaseListener(nullptr);
  store_.reset();
}

int Daemon::start(const std::function<bool()>& stopRequested) {
  const std::filesystem::path jobsDir = config_.dataDir / "jobs";
  std::filesystem::create_directories(jobsDir);
  StoreOptions storeOptions;
  storeOptions.url = config_.store;
  storeOptions.dataDir = config_.dataDir;
  storeOptions.node = config_.effectiveNodeName();
  storeOptions.leaseSeconds = config_.leaseSeconds;
  storeOptions.renewSeconds = config_.leaseSeconds / 3.0;
  storeOptions.waitSeconds = config_.storeWaitSeconds;
  storeOptions.stopRequested = stopRequested;
  store_ = openJobStore(storeOptions);
  const RecoveryReport recovered = store_->recover();
  for (const std::string& id : recovered.purgedIds) {
    std::error_code ec;
    std::filesystem::remove_all(jobsDir / id, ec);
  }
  WorkerOptions workerOptions{
      jobsDir, config_.workers, config_.effectiveThreadsPerJob(), config_.jobExecutable,
      JobLimitSettings{config_.jobMemoryScale, config_.jobMemoryMb << 20, config_.jobWallSeconds}};
  workers_ = std::make_unique<WorkerPool>(*store_, metrics_, std::move(workerOptions));
  // Cancels and deletes of this node's jobs asked on another node, and leases this node lost
  // (a shared store only): the worker stops the job within a substep.
  store_->setLeaseListener([workers = workers_.get()](const std::string& id, LeaseEvent event) {
    workers->cancelRunning(id, event == LeaseEvent::Deleted);
  });
  context_ = std::make_unique<ApiContext>(
      ApiContext{config_, *store_, *workers_, metrics_, jobsDir, stopping_});

  auto server = std::make_unique<HttpServer>(config_.httpLimits(), apiService(*context_));
  port_ = server->bind(config_.host, config_.port);
  // DESIGN.md section 7: beyond loopback, no token needs --allow-unauthenticated. Anyone who
  // can reach the port could otherwise submit, read and delete jobs.
  const bool open = config_.token.empty() && !server->listensOnLoopbackOnly();
  if (open && !config_.allowUnauthenticated)
    throw std::runtime_error(
        "refusing to listen on " + config_.host + ":" + std::to_string(port_) +
        " without a token: that address is reachable beyond this machine. Set NBFLIP_TOKEN or "
        "--token-file, listen on 127.0.0.1, or pass --allow-unauthenticated to serve anyone "
        "who can reach it");
  if (open)
    logLine("warn", "listening beyond loopback WITHOUT authentication",
            {{"host", config_.host},
             {"port", port_},
             {"why",
              "--allow-unauthenticated: anyone who can reach this port can submit, read "
              "and delete jobs"}});
  server->start();
  http_ = std::move(server);

  logLine("info", "listening",
          {{"host", config_.host},
           {"port", port_},
           {"data_dir", config_.dataDir.string()},
           {"store", store_->kind()},
           {"node", storeOptions.node},
           {"workers", config_.workers},
           {"threads_per_job", config_.effectiveThreadsPerJob()},
           {"auth", config_.token.empty() ? "none" : "bearer"},
           {"requeued", recovered.requeued},
           {"failed_after_interruptions", recovered.failed},
           {"cancelled", recovered.cancelled}});
  if (!jobMemoryLimitEnforced())
    logLine(
        "warn", "job memory limits are not enforced",
        {{"why", "built with AddressSanitizer, whose shadow memory does not fit under RLIMIT_AS"}});
  workers_->start();
  return port_;
}

void Daemon::shutdown() {
  if (stopped_ || !http_) return;
  stopped_ = true;
  stopping_ = true;
  logLine("info", "shutting down", {{"running", workers_->runningCount()}});
  store_->wakeAll();
  workers_->suspendAndStop();
  http_->stop();
  logLine("info", "stopped");
}

}  // namespace nbflip::server
