#include "server/DaemonConfig.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include "server/JobStore.h"

namespace nbflip::server {

int DaemonConfig::effectiveThreadsPerJob() const {
  if (threadsPerJob > 0) return threadsPerJob;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, workers));
}

HttpLimits DaemonConfig::httpLimits() const {
  const auto ms = [](double seconds) {
    return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1000.0));
  };
  HttpLimits l;
  l.maxRequestLineBytes = maxRequestLineBytes;
  l.maxHeaderBytes = maxHeaderBytes;
  l.maxHeaderCount = maxHeaderCount;
  l.maxBodyBytes = maxBodyBytes;
  l.headerTimeout = ms(headerTimeoutSeconds);
  l.bodyTimeout = ms(bodyTimeoutSeconds);
  l.idleTimeout = ms(idleTimeoutSeconds);
  l.writeTimeout = ms(writeTimeoutSeconds);
  l.maxConnectionsPerClient = maxConnectionsPerClient;
  l.maxConnections = maxConnections;
  l.handlerThreads = httpThreads;
  return l;
}

std::string DaemonConfig::effectiveNodeName() const {
  if (!nodeName.empty()) return nodeName;
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0 || host[0] == '\0') return "nbflipd";
  return host;
}

namespace {

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

/// "HOST:PORT" -> host and port; the error text otherwise.
std::string splitListen(const std::string& v, std::string* host, int* port) {
  const auto colon = v.rfind(':');
  int p = -1;
  const std::string digits = colon == std::string::npos ? "" : v.substr(colon + 1);
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), p);
  if (colon == std::string::npos || colon == 0 || ec != std::errc() ||
      end != digits.data() + digits.size() || p < 0 || p > 65535)
    return "must be HOST:PORT with a port in 0..65535";
  if (host) *host = v.substr(0, colon);
  if (port) *port = p;
  return "";
}

/// A number no smaller than `min`, described as ">= min" in the usage.
CLI::Validator atLeast(double min) {
  std::ostringstream bound;
  bound << ">= " << min;
  return CLI::Validator(
      [min, text = bound.str()](std::string& v) {
        double x = 0.0;
        if (!CLI::detail::lexical_cast(v, x) || !(x >= min)) return "must be a number " + text;
        return std::string();
      },
      bound.str());
}

/// The options, each bound to its DaemonConfig field; the defaults shown are the fields' own.
struct DaemonCli {
  CLI::App app{"nbflipd: the nbflip REST daemon (docs/ARCHITECTURE.md section 5)", "nbflipd"};
  DaemonConfig config;
  std::string listen = config.host + ":" + std::to_string(config.port);
  std::string tokenFile;

  /// A numeric option no smaller than `min`. Its default is shown unless the field's 0 means
  /// "derived", which the help text then says.
  template <typename T>
  void number(const char* name, T& field, const char* help, double min, bool showDefault = true) {
    CLI::Option* option = app.add_option(name, field, help)->check(atLeast(min));
    if (showDefault) option->capture_default_str();
  }

  DaemonCli() {
    app.get_formatter()->column_width(34);
    app.add_option("--listen", listen, "HOST:PORT to bind (port 0 = ephemeral)")
        ->capture_default_str()
        ->check(CLI::Validator([](std::string& v) { return splitListen(v, nullptr, nullptr); },
                               "HOST:PORT"));
    app.add_option("--data-dir", config.dataDir, "job store and outputs")
        ->capture_default_str()
        ->check(CLI::Validator(
            [](std::string& v) { return v.empty() ? std::string("must not be empty") : ""; },
            "DIR"));
    app.add_option("--web-dir", config.webDir,
                   "the dashboard's files (default: NBFLIP_WEB_DIR, else share/nbflip/web)");
    number("--workers", config.workers, "jobs run at the same time", 1);
    number("--threads-per-job", config.threadsPerJob,
           "solver threads per job (default: cores / workers)", 1, false);
    number("--http-threads", config.httpThreads,
           "threads running request handlers (event streams and slow clients hold none)", 2);
    app.add_option("--token-file", tokenFile,
                   "require 'Authorization: Bearer <token>' (or set NBFLIP_TOKEN)");
    app.add_flag("--allow-unauthenticated", config.allowUnauthenticated,
                 "listen beyond loopback without a token (anyone who reaches it may use it)");
    number("--max-body-bytes", config.maxBodyBytes, "largest request body", 1);
    number("--max-mesh-triangles", config.maxMeshTriangles, "largest uploaded mesh", 1);
    number("--max-cells", config.maxCells, "grid cells per job", 64);
    number("--max-resolution", config.maxResolution, "largest domain resolution", 4);
    number("--max-frames", config.maxFrames, "frames per job", 1);
    number("--max-queued", config.maxQueued, "queued jobs before POST answers 429", 1);
    number("--max-event-streams", config.maxEventStreams, "open /events streams", 1);
    number("--keep-alive-seconds", config.keepAliveSeconds, "SSE keep-alive comment interval", 1);
    number("--job-memory-scale", config.jobMemoryScale,
           "multiplies each job's estimated memory limit", 0.1);
    number("--job-memory-mb", config.jobMemoryMb,
           "memory limit per job process in MB (default: estimated from the scene)", 1, false);
    number("--job-wall-seconds", config.jobWallSeconds,
           "wall time after which a job's process is killed (default: no limit)", 1, false);
    number("--max-request-line-bytes", config.maxRequestLineBytes,
           "longest request line (414 beyond)", 64);
    number("--max-header-bytes", config.maxHeaderBytes,
           "request line + header lines, in bytes (431 beyond)", 256);
    number("--max-header-count", config.maxHeaderCount, "header lines per request (431 beyond)", 1);
    number("--header-timeout-seconds", config.headerTimeoutSeconds,
           "a request head must arrive whole within this (408)", 0.1);
    number("--body-timeout-seconds", config.bodyTimeoutSeconds,
           "a request body must arrive whole within this after the head (408)", 0.1);
    number("--idle-timeout-seconds", config.idleTimeoutSeconds,
           "idle keep-alive connections close after this", 0.1);
    number("--write-timeout-seconds", config.writeTimeoutSeconds,
           "a client that takes longer to accept one write is disconnected", 0.1);
    number("--max-connections-per-client", config.maxConnectionsPerClient,
           "open connections per remote address (503 beyond)", 1);
    number("--max-connections", config.maxConnections,
           "open connections from all addresses together (503 beyond)", 1);
    app.add_option("--store", config.store,
                   "job store: sqlite (in the data dir) or a postgresql:// URL shared by nodes")
        ->envname("NBFLIP_STORE")
        ->capture_default_str()
        ->check(CLI::Validator(
            [](std::string& v) {
              return isStoreUrl(v) ? std::string()
                                   : std::string("must be 'sqlite' or a postgresql:// URL");
            },
            "URL"));
    app.add_option("--node-name", config.nodeName,
                   "this daemon among the nodes of a shared store (default: the host name)")
        ->check(CLI::Validator(
            [](std::string& v) {
              const bool ok = !v.empty() && v.size() <= 64 &&
                              std::all_of(v.begin(), v.end(), [](unsigned char c) {
                                return std::isalnum(c) || c == '-' || c == '_' || c == '.';
                              });
              return ok ? std::string() : std::string("must be 1-64 of A-Z a-z 0-9 - _ .");
            },
            "NAME"));
    number("--lease-seconds", config.leaseSeconds,
           "shared store: a dead node's jobs are taken over after this", 0.2);
    app.add_option("--store-wait-seconds", config.storeWaitSeconds,
                   "shared store: at start, wait this long for the database to accept connections")
        ->check(CLI::Range(0.0, 86400.0))
        ->capture_default_str();
  }
};

}  // namespace

std::string daemonUsage() {
  return DaemonCli().app.help();
}

DaemonArgs parseDaemonArgs(const std::vector<std::string>& args, const char* envToken) {
  DaemonArgs result;
  DaemonCli cli;
  try {
    // CLI11 takes the arguments last first.
    std::vector<std::string> reversed(args.rbegin(), args.rend());
    cli.app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    result.help = true;
    return result;
  } catch (const CLI::ParseError& e) {
    result.errors.push_back(e.what());
    return result;
  }
  DaemonConfig c = cli.config;
  splitListen(cli.listen, &c.host, &c.port);
  if (!cli.tokenFile.empty()) {
    std::ifstream in(cli.tokenFile);
    std::stringstream text;
    if (in.is_open()) text << in.rdbuf();
    if (!in.is_open() || in.bad()) {
      result.errors.push_back("--token-file '" + cli.tokenFile + "': cannot be read");
    } else if ((c.token = trim(text.str())).empty()) {
      result.errors.push_back("--token-file '" + cli.tokenFile + "': is empty");
    }
  } else if (envToken != nullptr) {
    c.token = trim(envToken);
    if (c.token.empty()) result.errors.push_back("NBFLIP_TOKEN is set but empty");
  }
  if (result.errors.empty()) result.config = c;
  return result;
}

}  // namespace nbflip::server
