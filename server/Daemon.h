#pragma once
// nbflipd as an object: the store, the worker pool and the HTTP server wired together, so main()
// and the tests start and stop exactly the same thing.
#include <atomic>
#include <functional>
#include <memory>

#include "server/DaemonConfig.h"
#include "server/HttpApi.h"
#include "server/HttpServer.h"
#include "server/JobStore.h"
#include "server/Metrics.h"
#include "server/WorkerPool.h"

namespace nbflip::server {

class Daemon {
 public:
  explicit Daemon(DaemonConfig config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Opens the store (completing what the last run left: requeues running jobs), binds, serves
  /// /healthz at once, then starts the workers. Returns the bound port. Throws on failure,
  /// including an address beyond loopback without a token unless allowUnauthenticated is set.
  /// A shared store that does not answer yet is waited for (--store-wait-seconds), asking
  /// `stopRequested` between attempts; a stop then throws.
  int start(const std::function<bool()>& stopRequested = {});
  /// Graceful stop: refuses new jobs, suspends running ones (checkpoint, back to the queue),
  /// ends event streams, stops HTTP. Idempotent.
  void shutdown();

  int port() const { return port_; }
  JobStore& store() { return *store_; }

 private:
  DaemonConfig config_;
  std::atomic<bool> stopping_{false};
  Metrics metrics_;
  std::unique_ptr<JobStore> store_;
  std::unique_ptr<WorkerPool> workers_;
  std::unique_ptr<ApiContext> context_;
  std::unique_ptr<HttpServer> http_;
  int port_ = 0;
  bool stopped_ = false;
};

}  // namespace nbflip::server
