// nbflipd: the REST daemon (docs/ARCHITECTURE.md section 5). SIGTERM/SIGINT stop it gracefully:
// running jobs checkpoint and resume on the next start. `nbflipd run-job` is a worker's job
// process.
#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "server/Daemon.h"
#include "server/JobRunner.h"
#include "server/Log.h"

namespace {

/// Raises the soft limit on open files towards the hard one as far as `needed`: Debian's soft
/// default (1024) is less than --max-connections and the daemon's own files together. Says so
/// when the hard limit is lower, since connections past it fail at accept.
void raiseOpenFileLimit(rlim_t needed) {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= needed) return;
  const rlim_t wanted = limit.rlim_max == RLIM_INFINITY ? needed : std::min(needed, limit.rlim_max);
  if (wanted > limit.rlim_cur) {
    limit.rlim_cur = wanted;
    ::setrlimit(RLIMIT_NOFILE, &limit);
  }
  ::getrlimit(RLIMIT_NOFILE, &limit);
  if (limit.rlim_cur < needed)
    nbflip::server::logLine(
        "warn", "the open-file limit is below what --max-connections needs",
        {{"limit", static_cast<std::uint64_t>(limit.rlim_cur)},
         {"needed", static_cast<std::uint64_t>(needed)},
         {"why",
          "connections past the limit fail when accepted; raise ulimit -n (hard) or lower "
          "--max-connections"}});
}

}  // namespace

int main(int argc, char** argv) {
  using namespace nbflip::server;
  // A worker's job process (server/JobRunner.h); not an option for people, so not in --help.
  if (argc == 2 && std::string(argv[1]) == "run-job") return runJobProcess();
  // Block the stop signals before any thread exists, so every thread inherits the mask and the
  // signals arrive only at sigwait below (no async-signal-safety puzzles).
  sigset_t stopSignals;
  sigemptyset(&stopSignals);
  sigaddset(&stopSignals, SIGTERM);
  sigaddset(&stopSignals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);

  const DaemonArgs args =
      parseDaemonArgs(std::vector<std::string>(argv + 1, argv + argc), std::getenv("NBFLIP_TOKEN"));
  if (args.help) {
    std::fputs(daemonUsage().c_str(), stdout);
    return 0;
  }
  if (!args.config) {
    for (const std::string& e : args.errors)
      std::fprintf(stderr, "nbflipd: %s\n", e.c_str());
    return 2;
  }
  // Every connection (a quarter more for refusals) plus the store, the logs, the job processes'
  // pipes and the files being served.
  const auto connections = static_cast<rlim_t>(args.config->maxConnections);
  raiseOpenFileLimit(connections + connections / 4 + 256);
  Daemon daemon(*args.config);
  // A stop signal that arrives while the start waits (for a database still starting) stays
  // pending, blocked as it is: the wait looks for it.
  const auto stopPending = [] {
    sigset_t pending;
    sigpending(&pending);
    return sigismember(&pending, SIGTERM) == 1 || sigismember(&pending, SIGINT) == 1;
  };
  try {
    daemon.start(stopPending);
  } catch (const std::exception& e) {
    if (stopPending()) {
      logLine("info", "stopped by a signal before it started", {{"while", e.what()}});
      return 0;
    }
    logLine("error", "cannot start", {{"error", e.what()}});
    return 1;
  }
  int signal = 0;
  sigwait(&stopSignals, &signal);
  logLine("info", "signal received", {{"signal", signal == SIGTERM ? "SIGTERM" : "SIGINT"}});
  daemon.shutdown();
  return 0;
}
