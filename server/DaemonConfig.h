#pragma once
// nbflipd's settings, one field per command-line flag, with the documented defaults.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "server/HttpServer.h"

namespace nbflip::server {

struct DaemonConfig {
  std::string host = "127.0.0.1";  ///< loopback unless told otherwise: no token is the default
  int port = 8080;                 ///< 0 = an ephemeral port (logged at startup)
  std::filesystem::path dataDir = "nbflipd-data";
  /// The dashboard's files; empty = found beside the binary (server/Dashboard.h).
  std::filesystem::path webDir;
  int workers = 1;        ///< jobs run concurrently (FIFO queue)
  int threadsPerJob = 0;  ///< solver threads per job; 0 = cores / workers
  int httpThreads = 16;   ///< threads running request handlers; event streams hold none
  std::string token;      ///< empty = no authentication (from --token-file or NBFLIP_TOKEN)
  bool allowUnauthenticated = false;  ///< needed to listen beyond loopback without a token
  std::size_t maxBodyBytes = 64u << 20;
  std::size_t maxMeshTriangles = 2'000'000;
  double maxCells = 16.8e6;  ///< cells per job (256^3)
  int maxResolution = 512;
  int maxFrames = 10'000;
  /// Job processes (docs/ARCHITECTURE.md section 7): their memory limit is the scene's estimate
  /// (server/JobLimits.h) times jobMemoryScale, or jobMemoryMb outright when set.
  double jobMemoryScale = 1.0;
  std::size_t jobMemoryMb = 0;  ///< 0 = from the estimate
  double jobWallSeconds = 0.0;  ///< a job's process is killed after this long; 0 = no limit
  /// Not a flag: the binary that runs jobs (`run-job`). In-process test daemons set nbflipd's.
  std::filesystem::path jobExecutable = "/proc/self/exe";
  int maxQueued = 10'000;      ///< queued jobs before POST answers 429
  int maxEventStreams = 1024;  ///< open /events streams (each costs a socket, not a thread)
  int keepAliveSeconds = 15;   ///< SSE comment interval
  // What one client may cost the HTTP transport (HttpLimits in server/HttpServer.h).
  std::size_t maxRequestLineBytes = 8 * 1024;  ///< 414 beyond
  std::size_t maxHeaderBytes = 64 * 1024;      ///< request line + header lines; 431 beyond
  std::size_t maxHeaderCount = 100;            ///< header lines; 431 beyond
  double headerTimeoutSeconds = 10;   ///< a request head must arrive whole within this: 408
  double bodyTimeoutSeconds = 60;     ///< and its body within this after the head: 408
  double idleTimeoutSeconds = 5;      ///< keep-alive connections close after this idle
  double writeTimeoutSeconds = 10;    ///< each write to a client (an SSE chunk too) or close
  int maxConnectionsPerClient = 256;  ///< open connections per remote address; more: 503
  int maxConnections = 1024;          ///< open connections in all; more: 503 (HttpLimits)
  /// "sqlite" (the embedded file in the data dir) or a postgresql:// libpq URI shared by every
  /// node of a farm (docs/ARCHITECTURE.md section 10). Also from NBFLIP_STORE.
  std::string store = "sqlite";
  std::string nodeName;        ///< this daemon among the store's nodes; "" = the host name
  double leaseSeconds = 10.0;  ///< shared store: a dead node's jobs move after this (renewed /3)
  /// Shared store: how long the start waits for the database to accept connections (it may be
  /// starting beside the daemon) before the daemon gives up and exits 1.
  double storeWaitSeconds = 30.0;

  std::string effectiveNodeName() const;

  int effectiveThreadsPerJob() const;
  HttpLimits httpLimits() const;
};

struct DaemonArgs {
  std::optional<DaemonConfig> config;  ///< set when the arguments are valid and --help is absent
  std::vector<std::string> errors;
  bool help = false;
};

/// Parses argv (without argv[0]); `envToken` is NBFLIP_TOKEN (nullptr when unset). A token file
/// that cannot be read or is empty is an error, never a silently open server.
DaemonArgs parseDaemonArgs(const std::vector<std::string>& args, const char* envToken);
std::string daemonUsage();

}  // namespace nbflip::server
