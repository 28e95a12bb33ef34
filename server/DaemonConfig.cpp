#include "server/DaemonConfig.h"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <thread>

namespace nbflip::server {

int DaemonConfig::effectiveThreadsPerJob() const {
  if (threadsPerJob > 0) return threadsPerJob;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, workers));
}

int DaemonConfig::effectiveMaxEventStreams() const {
  if (maxEventStreams > 0) return maxEventStreams;
  return std::max(1, httpThreads - 32);
}

std::string daemonUsage() {
  return R"(usage: nbflipd [options]
  --listen HOST:PORT         address to bind (default 127.0.0.1:8080; port 0 = ephemeral)
  --data-dir DIR             job store and outputs (default ./nbflipd-data)
  --workers N                jobs run at the same time (default 1)
  --threads-per-job N        solver threads per job (default cores / workers)
  --http-threads N           HTTP worker threads (default 256)
  --token-file FILE          require "Authorization: Bearer <token>" (or set NBFLIP_TOKEN)
  --max-body-bytes N         largest request body (default 67108864)
  --max-mesh-triangles N     largest uploaded mesh (default 2000000)
  --max-cells N              grid cells per job (default 16800000)
  --max-resolution N         largest domain resolution (default 512)
  --max-frames N             frames per job (default 10000)
  --max-queued N             queued jobs before 429 (default 10000)
  --max-event-streams N      open /events streams (default http-threads - 32)
  --keep-alive-seconds N     SSE keep-alive comment interval (default 15)
  --help                     this text
)";
}

namespace {

template <typename T>
bool parseNumber(const std::string& text, T& out) {
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, out);
  return ec == std::errc() && ptr == end;
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

}  // namespace

DaemonArgs parseDaemonArgs(const std::vector<std::string>& args, const char* envToken) {
  DaemonArgs result;
  DaemonConfig c;
  std::string tokenFile;

  auto intFlag = [&](int& field, int min) {
    return [&field, min](const std::string& v) -> std::string {
      int n = 0;
      if (!parseNumber(v, n) || n < min) return "must be an integer >= " + std::to_string(min);
      field = n;
      return "";
    };
  };
  auto sizeFlag = [](std::size_t& field) {
    return [&field](const std::string& v) -> std::string {
      std::size_t n = 0;
      if (!parseNumber(v, n) || n == 0) return "must be a positive integer";
      field = n;
      return "";
    };
  };
  const std::map<std::string, std::function<std::string(const std::string&)>> flags = {
      {"--listen",
       [&](const std::string& v) -> std::string {
         const auto colon = v.rfind(':');
         int port = -1;
         if (colon == std::string::npos || colon == 0 || !parseNumber(v.substr(colon + 1), port) ||
             port < 0 || port > 65535)
           return "must be HOST:PORT with a port in 0..65535";
         c.host = v.substr(0, colon);
         c.port = port;
         return "";
       }},
      {"--data-dir",
       [&](const std::string& v) -> std::string {
         if (v.empty()) return "must not be empty";
         c.dataDir = v;
         return "";
       }},
      {"--token-file",
       [&](const std::string& v) -> std::string {
         tokenFile = v;
         return "";
       }},
      {"--workers", intFlag(c.workers, 1)},
      {"--threads-per-job", intFlag(c.threadsPerJob, 1)},
      {"--http-threads", intFlag(c.httpThreads, 8)},
      {"--max-body-bytes", sizeFlag(c.maxBodyBytes)},
      {"--max-mesh-triangles", sizeFlag(c.maxMeshTriangles)},
      {"--max-cells",
       [&](const std::string& v) -> std::string {
         double n = 0;
         if (!parseNumber(v, n) || !(n >= 64)) return "must be a number >= 64";
         c.maxCells = n;
         return "";
       }},
      {"--max-resolution", intFlag(c.maxResolution, 4)},
      {"--max-frames", intFlag(c.maxFrames, 1)},
      {"--max-queued", intFlag(c.maxQueued, 1)},
      {"--max-event-streams", intFlag(c.maxEventStreams, 1)},
      {"--keep-alive-seconds", intFlag(c.keepAliveSeconds, 1)},
  };

  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string name = args[i];
    if (name == "--help" || name == "-h") {
      result.help = true;
      return result;
    }
    std::optional<std::string> value;
    if (const auto eq = name.find('='); name.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const auto flag = flags.find(name);
    if (flag == flags.end()) {
      result.errors.push_back("unknown option '" + name + "' (see --help)");
      continue;
    }
    if (!value) {
      if (i + 1 >= args.size()) {
        result.errors.push_back(name + ": needs a value");
        continue;
      }
      value = args[++i];
    }
    if (const std::string why = flag->second(*value); !why.empty())
      result.errors.push_back(name + " '" + *value + "': " + why);
  }

  if (!tokenFile.empty()) {
    std::ifstream in(tokenFile);
    std::stringstream text;
    if (in.is_open()) text << in.rdbuf();
    if (!in.is_open() || in.bad()) {
      result.errors.push_back("--token-file '" + tokenFile + "': cannot be read");
    } else if ((c.token = trim(text.str())).empty()) {
      result.errors.push_back("--token-file '" + tokenFile + "': is empty");
    }
  } else if (envToken != nullptr) {
    c.token = trim(envToken);
    if (c.token.empty()) result.errors.push_back("NBFLIP_TOKEN is set but empty");
  }
  if (result.errors.empty()) result.config = c;
  return result;
}

}  // namespace nbflip::server
