#include "server/Daemon.h"

#include <sys/socket.h>

#include <httplib.h>

#include <atomic>
#include <cerrno>
#include <cstring>

#include "server/Log.h"

namespace nbflip::server {

Daemon::Daemon(DaemonConfig config) : config_(std::move(config)) {}

Daemon::~Daemon() {
  shutdown();
}

int Daemon::start() {
  const std::filesystem::path jobsDir = config_.dataDir / "jobs";
  std::filesystem::create_directories(jobsDir);
  store_ = std::make_unique<JobStore>(config_.dataDir / "nbflipd.sqlite");
  const RecoveryReport recovered = store_->recover();
  for (const std::string& id : recovered.purgedIds) {
    std::error_code ec;
    std::filesystem::remove_all(jobsDir / id, ec);
  }
  WorkerOptions workerOptions{
      jobsDir, config_.workers, config_.effectiveThreadsPerJob(), config_.jobExecutable,
      JobLimitSettings{config_.jobMemoryScale, config_.jobMemoryMb << 20, config_.jobWallSeconds}};
  workers_ = std::make_unique<WorkerPool>(*store_, metrics_, std::move(workerOptions));
  context_ = std::make_unique<ApiContext>(
      ApiContext{config_, *store_, *workers_, metrics_, jobsDir, stopping_});

  auto server = std::make_unique<httplib::Server>();
  // cpp-httplib 0.11.4 listens with a backlog of 5, too few for hundreds of clients connecting
  // at once (the rest wait for SYN retries, seconds each). Its socket-options hook sees the
  // listening socket before bind; listening on it again after bind only raises the backlog.
  // The hook replaces the library's defaults, which add SO_REUSEPORT: with it a second daemon
  // (any local user's) binds the same address and the kernel hands it part of the traffic,
  // tokens included. SO_REUSEADDR alone still allows a restart over TIME_WAIT connections, and
  // on Linux it never lets two sockets listen on one address.
  auto listening = std::make_shared<std::atomic<int>>(-1);
  server->set_socket_options([listening](int sock) {
    const int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    *listening = sock;
  });
  const int httpThreads = config_.httpThreads;
  server->new_task_queue = [httpThreads] { return new httplib::ThreadPool(httpThreads); };
  server->set_payload_max_length(config_.maxBodyBytes);
  // Headers and body go out in separate writes; with Nagle on, each small answer waits for the
  // client's delayed ACK (40 ms on Linux).
  server->set_tcp_nodelay(true);
  server->set_read_timeout(10, 0);
  server->set_write_timeout(10, 0);
  installApi(*server, *context_);

  if (config_.port == 0) {
    port_ = server->bind_to_any_port(config_.host);
    if (port_ <= 0) port_ = -1;
  } else {
    port_ = server->bind_to_port(config_.host, config_.port) ? config_.port : -1;
  }
  if (port_ < 0) {
    const int error = errno;
    throw std::runtime_error("cannot listen on " + config_.host + ":" +
                             std::to_string(config_.port) + ": " + std::strerror(error) +
                             (error == EADDRINUSE ? " (another process, perhaps another nbflipd, "
                                                    "listens there)"
                                                  : ""));
  }
  if (*listening >= 0) ::listen(*listening, 1024);
  httplib::Server* raw = server.get();
  http_ = std::move(server);
  httpThread_ = std::thread([raw] { raw->listen_after_bind(); });
  // stop() before the accept loop runs would leave join() blocked (docs/ARCHITECTURE.md section 9).
  while (!http_->is_running())
    std::this_thread::sleep_for(std::chrono::milliseconds(1));

  logLine("info", "listening",
          {{"host", config_.host},
           {"port", port_},
           {"data_dir", config_.dataDir.string()},
           {"workers", config_.workers},
           {"threads_per_job", config_.effectiveThreadsPerJob()},
           {"auth", config_.token.empty() ? "none" : "bearer"},
           {"requeued", recovered.requeued},
           {"failed_after_interruptions", recovered.failed},
           {"cancelled", recovered.cancelled}});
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
  if (httpThread_.joinable()) httpThread_.join();
  logLine("info", "stopped");
}

}  // namespace nbflip::server
