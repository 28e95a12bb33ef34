#include "server/JobRunner.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <new>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "server/JobProcess.h"
#include "server/Log.h"
#include "solver/errors/Errors.h"
#include "solver/io/RunLayout.h"
#include "solver/scene/SceneJson.h"
#include "solver/sim/Simulation.h"

namespace nbflip::server {

namespace {

using Clock = std::chrono::steady_clock;

/// Set when the daemon stops reading reports or closes the control channel: the run stops.
std::atomic<bool> parentGone{false};

/// Whole lines to fd 3. A failed write means the daemon is gone.
class Reporter {
 public:
  void send(const nlohmann::json& message) { sendRaw(message.dump() + "\n"); }
  void sendRaw(const std::string& line) {
    const std::lock_guard lock(mutex_);
    writeLine(line.data(), line.size());
  }
  /// Without allocating (the new-handler calls it when memory has run out).
  static void writeLine(const char* data, std::size_t size) {
    while (size > 0) {
      const ssize_t n = ::write(kReportFd, data, size);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        parentGone = true;
        return;
      }
      data += n;
      size -= static_cast<std::size_t>(n);
    }
  }

 private:
  std::mutex mutex_;
};

/// Tells the daemon once that an allocation failed, then fails it (std::bad_alloc as usual): a
/// crash that follows (an exception through a noexcept frame, a library's abort) is then still
/// reported as running out of memory.
void onAllocationFailure() {
  static std::atomic<bool> told{false};
  if (!told.exchange(true)) {
    static const char line[] = "{\"type\":\"oom\"}\n";
    Reporter::writeLine(line, sizeof line - 1);
  }
  throw std::bad_alloc();
}

/// The first line of stdin: the job. Read byte-wise in chunks so that nothing after the newline
/// is consumed from the control stream's buffer (the command reader owns that).
std::string readSpecLine() {
  std::string line;
  char c = 0;
  for (;;) {
    const ssize_t n = ::read(0, &c, 1);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error("stdin closed before the job was sent");
    if (c == '\n') return line;
    line.push_back(c);
  }
}

/// Commands from the daemon, one per line. Anything else, however long, is ignored and logged
/// (a line's first 64 bytes): the channel is the daemon's, but the job must not trust it to the
/// point of crashing. End of file stops the run.
class ControlReader {
 public:
  void start() {
    thread_ = std::thread([this] { loop(); });
    thread_.detach();  // it blocks in read() until the daemon closes the pipe or we exit
  }
  std::atomic<bool> cancel{false};
  std::atomic<bool> suspend{false};

 private:
  void loop() {
    std::string line;
    bool overlong = false;
    char chunk[256];
    for (;;) {
      const ssize_t n = ::read(0, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        parentGone = true;
        return;
      }
      for (ssize_t i = 0; i < n; ++i) {
        if (chunk[i] != '\n') {
          if (line.size() < 64)
            line.push_back(chunk[i]);
          else
            overlong = true;
          continue;
        }
        handle(line, overlong);
        line.clear();
        overlong = false;
      }
    }
  }
  void handle(const std::string& line, bool overlong) {
    if (!overlong && line == kCancelCommand) {
      cancel = true;
    } else if (!overlong && line == kSuspendCommand) {
      suspend = true;
    } else {
      std::string printable;
      for (const char ch : line)
        printable.push_back(ch >= 0x20 && ch < 0x7f ? ch : '?');
      logLine("warn", "job process: ignored an unknown control message",
              {{"message", printable}, {"truncated", overlong}});
    }
  }
  std::thread thread_;
};

/// The frame number the test hook crashes at, or -1.
int testCrashFrame(const Scene& scene) {
  const char* frame = std::getenv("NBFLIP_TEST_CRASH_AT_FRAME");
  if (!frame || !*frame) return -1;
  const char* only = std::getenv("NBFLIP_TEST_CRASH_SCENE");
  if (only && *only && scene.name != only) return -1;
  return std::atoi(frame);
}

/// The runner's callbacks as report lines. Substeps are throttled: at small resolutions they
/// come every few microseconds, and the daemon keeps one progress event per 500 ms anyway.
class ReportingObserver : public SimulationObserver {
 public:
  ReportingObserver(Reporter& reporter, ControlReader& control, int crashFrame)
      : reporter_(reporter), control_(control), crashFrame_(crashFrame) {}

  void onStart(int firstFrame, int frameCount) override {
    reporter_.send({{"type", "start"}, {"first_frame", firstFrame}, {"frames", frameCount}});
  }
  void onSubstep(int frame, double simTime) override {
    if (frame == crashFrame_) {
      ::signal(SIGSEGV, SIG_DFL);
      ::raise(SIGSEGV);
    }
    const auto now = Clock::now();
    if (now - lastSubstep_ < std::chrono::milliseconds(100)) return;
    lastSubstep_ = now;
    reporter_.send({{"type", "substep"}, {"frame", frame}, {"sim_time", simTime}});
  }
  void onFrame(const FrameStats& stats, int frameCount) override {
    reporter_.send({{"type", "frame"}, {"frames", frameCount}, {"stats", stats}});
  }
  bool cancelRequested() override { return control_.cancel || parentGone; }
  bool suspendRequested() override { return control_.suspend; }

 private:
  Reporter& reporter_;
  ControlReader& control_;
  int crashFrame_;
  Clock::time_point lastSubstep_{};
};

/// VmPeak of this process: what RLIMIT_AS bounds, so what the limit estimate is checked against.
std::uint64_t peakAddressSpaceBytes() {
  std::FILE* status = std::fopen("/proc/self/status", "r");
  if (!status) return 0;
  char line[256];
  unsigned long long kb = 0;
  while (std::fgets(line, sizeof line, status)) {
    if (std::sscanf(line, "VmPeak: %llu kB", &kb) == 1) break;
  }
  std::fclose(status);
  return kb * 1024u;
}

const char* outcomeName(RunSummary::Outcome o) {
  switch (o) {
    case RunSummary::Outcome::Completed:
      return "completed";
    case RunSummary::Outcome::Cancelled:
      return "cancelled";
    case RunSummary::Outcome::Suspended:
      return "suspended";
  }
  return "completed";
}

}  // namespace

int runJobProcess() {
  if (::fcntl(kReportFd, F_GETFD) < 0) {
    std::fputs("nbflipd run-job: the job-runner mode is started by nbflipd's workers only\n",
               stderr);
    return kExitUsage;
  }
  JobSpec spec;
  try {
    spec = jobSpecFromJson(readSpecLine());
  } catch (const std::exception& e) {
    logLine("error", "job process: no job to run", {{"error", e.what()}});
    return kExitUsage;
  }
  std::set_new_handler(onAllocationFailure);
  Reporter reporter;
  // Process lifetime: its detached thread may still take a line (a "suspend" sent during the
  // last frame) after this function has returned, which must not write into a dead stack frame.
  static ControlReader control;
  control.start();
  try {
    SceneParseResult parsed = parseSceneText(spec.sceneJson);
    if (!parsed.ok()) {
      throw Failure("stored scene no longer validates: " + parsed.errors[0].pointer + " " +
                    parsed.errors[0].reason);
    }
    const nlohmann::json meshes = nlohmann::json::parse(spec.meshesJson);
    const RunLayout run(spec.dir);
    RunOptions options;
    options.outDir = run.dir();
    options.threads = spec.threads;
    options.resume = spec.resume;
    options.meshLocator = [run, meshes](const std::string& name) -> std::filesystem::path {
      const auto it = meshes.find(name);
      if (it == meshes.end() || !it->is_string())
        throw Failure("mesh '" + name + "' was not uploaded with the job");
      return run.meshesDir() / it->get<std::string>();
    };
    ReportingObserver observer(reporter, control, testCrashFrame(*parsed.scene));
    const RunSummary summary = runSimulation(*parsed.scene, options, &observer);
    reporter.send({{"type", "end"},
                   {"outcome", outcomeName(summary.outcome)},
                   {"peak_address_space_bytes", peakAddressSpaceBytes()}});
    return 0;
  } catch (const std::bad_alloc&) {
    static const char line[] = "{\"type\":\"oom\"}\n";
    Reporter::writeLine(line, sizeof line - 1);
    return kExitOutOfMemory;
  } catch (const std::exception& e) {
    reporter.send({{"type", "error"}, {"message", e.what()}});
    return 1;
  }
}

}  // namespace nbflip::server
