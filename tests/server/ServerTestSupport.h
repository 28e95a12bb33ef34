#pragma once
// Shared by the server tests: temporary data dirs, tiny scenes, an in-process daemon on an
// ephemeral loopback port, a child nbflipd process, and small HTTP helpers.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "server/Daemon.h"
#include "tests/support/Files.h"
#include "tests/support/TempDir.h"

// Last: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen.
#include <httplib.h>

namespace nbflip::server::test {

using nbflip::testing::readFile;
using nbflip::testing::TempDir;

using json = nlohmann::json;
using namespace std::chrono_literals;

/// A dam break at `resolution` cells with `frames` frames at 10 fps (a checkpoint every frame,
/// so a resumed run repeats at most one).
inline json tinyScene(int frames, int resolution = 8, const std::string& name = "tiny") {
  return {{"name", name},
          {"domain", {{"min", {0, 0, 0}}, {"max", {1, 1, 1}}, {"resolution", resolution}}},
          {"time", {{"duration", frames / 10.0}, {"fps", 10}}},
          {"fluids", {{{"shape", "box"}, {"min", {0, 0, 0}}, {"max", {0.5, 0.5, 1}}}}},
          {"output",
           {{"surface_vdb", true},
            {"surface_mesh", "obj"},
            {"preview_png", true},
            {"checkpoint_every", 1}}}};
}

inline json body(const httplib::Result& r) {
  return json::parse(r->body, nullptr, false);
}

/// Asserts the response is an RFC 9457 problem with this status.
inline void expectProblem(const httplib::Result& r, int status, const std::string& slug = "") {
  ASSERT_TRUE(r) << "no response";
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  // Framed by its length: without one a keep-alive client waits for the connection to close.
  EXPECT_EQ(r->get_header_value("Content-Length"), std::to_string(r->body.size()));
  const json p = body(r);
  ASSERT_TRUE(p.is_object()) << r->body;
  EXPECT_EQ(p.value("status", 0), status);
  EXPECT_FALSE(p.value("title", "").empty());
  EXPECT_FALSE(p.value("detail", "").empty());
  if (!slug.empty()) {
    EXPECT_EQ(p.value("type", ""), "urn:nbflip:problem:" + slug);
  }
}

/// An HTTP client with the timeouts the tests need.
class Api {
 public:
  explicit Api(int port, std::string token = "") : client_("127.0.0.1", port) {
    client_.set_read_timeout(30, 0);
    client_.set_connection_timeout(5, 0);
    if (!token.empty()) headers_.emplace("Authorization", "Bearer " + token);
  }
  httplib::Result get(const std::string& path, httplib::Headers extra = {}) {
    extra.insert(headers_.begin(), headers_.end());
    return client_.Get(path.c_str(), extra);
  }
  httplib::Result post(const std::string& path, const std::string& body,
                       const std::string& type = "application/json", httplib::Headers extra = {}) {
    extra.insert(headers_.begin(), headers_.end());
    return client_.Post(path.c_str(), extra, body, type.c_str());
  }
  httplib::Result postMultipart(const std::string& path,
                                const httplib::MultipartFormDataItems& items) {
    return client_.Post(path.c_str(), headers_, items);
  }
  /// A body without Content-Length (Transfer-Encoding: chunked).
  httplib::Result postChunked(const std::string& path, const std::string& body) {
    return client_.Post(
        path.c_str(), headers_,
        [body](size_t, httplib::DataSink& sink) {
          sink.write(body.data(), body.size());
          sink.done();
          return true;
        },
        "application/json");
  }
  httplib::Result del(const std::string& path) { return client_.Delete(path.c_str(), headers_); }

  /// Submits a scene; returns the job id (asserting 201).
  std::string submit(const json& scene) {
    auto r = post("/v1/jobs", scene.dump());
    EXPECT_TRUE(r);
    if (!r) return "";
    EXPECT_EQ(r->status, 201) << r->body;
    return body(r).value("id", "");
  }
  json job(const std::string& id) {
    auto r = get("/v1/jobs/" + id);
    return r && r->status == 200 ? body(r) : json();
  }
  /// Polls until the job has `status` (or a terminal one); returns the last job resource.
  json waitFor(const std::string& id, const std::string& status,
               std::chrono::seconds timeout = 60s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = job(id);
      const std::string s = j.value("status", "");
      if (s == status || s == "succeeded" || s == "failed" || s == "cancelled") return j;
      std::this_thread::sleep_for(20ms);
    }
    return j;
  }
  /// Polls until at least `frames` frames are listed.
  int waitForFrames(const std::string& id, int frames, std::chrono::seconds timeout = 60s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int count = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      auto r = get("/v1/jobs/" + id + "/frames");
      if (r && r->status == 200) count = body(r).value("count", 0);
      if (count >= frames) return count;
      std::this_thread::sleep_for(10ms);
    }
    return count;
  }

 private:
  httplib::Client client_;
  httplib::Headers headers_;
};

/// Parsed Server-Sent Events.
struct SseEvent {
  long long id = 0;
  std::string type;
  json data;
};

inline std::vector<SseEvent> parseSse(const std::string& text) {
  std::vector<SseEvent> events;
  std::istringstream in(text);
  std::string line;
  SseEvent e;
  bool any = false;
  while (std::getline(in, line)) {
    if (line.empty()) {
      if (any) events.push_back(e);
      e = SseEvent();
      any = false;
    } else if (line.rfind("id: ", 0) == 0) {
      e.id = std::stoll(line.substr(4));
      any = true;
    } else if (line.rfind("event: ", 0) == 0) {
      e.type = line.substr(7);
      any = true;
    } else if (line.rfind("data: ", 0) == 0) {
      e.data = json::parse(line.substr(6), nullptr, false);
      any = true;
    }
  }
  return events;
}

inline DaemonConfig testConfig(const std::filesystem::path& dataDir) {
  DaemonConfig c;
  c.port = 0;
  c.dataDir = dataDir;
  c.workers = 1;
  c.threadsPerJob = 1;
  c.httpThreads = 48;
  c.keepAliveSeconds = 1;
  // Jobs run in nbflipd processes; /proc/self/exe would be this test binary.
  c.jobExecutable = std::string(NBFLIP_BINARY_DIR) + "/server/nbflipd";
  return c;
}

/// A daemon in this process on an ephemeral port.
struct LocalDaemon {
  explicit LocalDaemon(DaemonConfig c) : daemon(std::move(c)) { port = daemon.start(); }
  Daemon daemon;
  int port = 0;
};

/// The files of a run's frames/ folder by name, with their bytes.
inline std::map<std::string, std::string> frameFiles(const std::filesystem::path& dir) {
  std::map<std::string, std::string> files;
  if (!std::filesystem::exists(dir)) return files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    files[entry.path().filename().string()] = readFile(entry.path());
  return files;
}

/// The frame number in "surface_0007.vdb".
inline int frameOf(const std::string& name) {
  return std::stoi(name.substr(name.rfind('_') + 1, 4));
}

/// Lines of a daemon's JSON log whose message is `msg`.
inline int logLines(const std::filesystem::path& log, const std::string& msg) {
  std::ifstream in(log);
  std::string line;
  int count = 0;
  while (std::getline(in, line)) {
    const json j = json::parse(line, nullptr, false);
    if (j.is_object() && j.value("msg", "") == msg) ++count;
  }
  return count;
}

/// Waits up to `timeout` for the first line of message `msg` in a daemon's log; whether it came.
inline bool logLineWithin(const std::filesystem::path& log, const std::string& msg,
                          std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (logLines(log, msg) == 0) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(50ms);
  }
  return true;
}

/// nbflipd as a child process (for SIGTERM / SIGKILL tests); its stderr goes to a file.
class ChildDaemon {
 public:
  /// Starts nbflipd on `listen`; waits for its "listening" line unless waitUntilListening is
  /// false (a daemon expected to fail at startup: see exitWithin).
  /// `workers` and `extraArgs` (more flags) shape the daemon.
  ChildDaemon(const std::filesystem::path& dataDir, const std::filesystem::path& logFile,
              const std::string& listen = "127.0.0.1:0", bool waitUntilListening = true,
              int workers = 1, const std::vector<std::string>& extraArgs = {}) {
    const std::string exe = std::string(NBFLIP_BINARY_DIR) + "/server/nbflipd";
    std::vector<std::string> args = {exe,
                                     "--listen",
                                     listen,
                                     "--data-dir",
                                     dataDir.string(),
                                     "--workers",
                                     std::to_string(workers),
                                     "--threads-per-job",
                                     "1"};
    args.insert(args.end(), extraArgs.begin(), extraArgs.end());
    std::vector<char*> argv;
    for (auto& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 2, logFile.c_str(), O_WRONLY | O_CREAT | O_APPEND,
                                     0644);
    const int rc = posix_spawn(&pid_, exe.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("cannot start " + exe);
    logFile_ = logFile;
    if (!waitUntilListening) return;
    if (listenWithin(30s) == 0) throw std::runtime_error("nbflipd did not log its port");
  }
  /// Waits up to `timeout` for the startup log line that carries the bound port; returns the
  /// port, or 0 if the line did not come.
  int listenWithin(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (port_ == 0 && std::chrono::steady_clock::now() < deadline) {
      std::ifstream in(logFile_);
      std::string line;
      while (std::getline(in, line)) {
        const json j = json::parse(line, nullptr, false);
        if (j.is_object() && j.value("msg", "") == "listening") port_ = j.value("port", 0);
      }
      if (port_ == 0) std::this_thread::sleep_for(10ms);
    }
    return port_;
  }
  ~ChildDaemon() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  void signal(int sig) { ::kill(pid_, sig); }
  /// Waits for the process; returns its exit status (or 128 + signal).
  int wait() {
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return exitCode(status);
  }
  /// The exit status if the process ends within `timeout`; nothing while it still runs.
  std::optional<int> exitWithin(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    do {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return exitCode(status);
      }
      std::this_thread::sleep_for(10ms);
    } while (std::chrono::steady_clock::now() < deadline);
    return std::nullopt;
  }

 private:
  static int exitCode(int status) {
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

  pid_t pid_ = -1;
  int port_ = 0;
  std::filesystem::path logFile_;
};

/// The processes `pid` started that still run (its job processes).
inline std::vector<pid_t> childProcesses(pid_t pid) {
  std::vector<pid_t> children;
  std::error_code ec;
  const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
  for (std::filesystem::directory_iterator it(tasks, ec), end; !ec && it != end; it.increment(ec)) {
    std::ifstream in(it->path() / "children");
    pid_t child = 0;
    while (in >> child)
      children.push_back(child);
  }
  return children;
}

/// True while `pid` exists and is not a zombie.
inline bool processAlive(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  if (!std::getline(in, stat)) return false;
  const auto paren = stat.rfind(')');
  return paren != std::string::npos && paren + 2 < stat.size() && stat[paren + 2] != 'Z';
}

/// The resident set of `pid` in bytes (VmRSS), 0 when unknown.
inline std::size_t residentBytes(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      std::size_t kb = 0;
      in >> kb;
      return kb * 1024;
    }
    in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  return 0;
}

}  // namespace nbflip::server::test
