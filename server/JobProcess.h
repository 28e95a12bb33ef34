#pragma once
// The daemon's side of a job process (docs/ARCHITECTURE.md section 7). A worker runs each job in
// a child process: nbflipd itself re-executed in its hidden `run-job` mode (server/JobRunner.h),
// so a crash, an abort or an exhausted memory limit ends that process and fails that job alone.
//
// Two pipes connect them, both line based:
//   control (the child's stdin): first one line of JSON, the job (JobSpec), then commands,
//     one per line: "cancel" (stop within a substep) or "suspend" (checkpoint and stop). Its
//     end of file means the daemon is gone: the child stops at once.
//   report (the child's fd 3): JSON lines, each with a "type": "start" {first_frame, frames},
//     "substep" {frame, sim_time}, "frame" {frames, stats: a FrameStats}, "oom" (an allocation
//     failed), then one "end" {outcome: completed|cancelled|suspended} or "error" {message}.
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "server/JobLimits.h"

namespace nbflip::server {

/// What the child needs to run one job.
struct JobSpec {
  std::string id;
  std::filesystem::path dir;  ///< the job's run dir
  std::string sceneJson;      ///< the normalised scene
  std::string meshesJson;     ///< {"name as in the scene": "stored file name"}
  bool resume = false;
  int threads = 1;
};

std::string toJson(const JobSpec& spec);
/// Throws std::runtime_error when the line is not a job.
JobSpec jobSpecFromJson(std::string_view line);

/// Control commands (daemon -> child).
inline constexpr std::string_view kCancelCommand = "cancel";
inline constexpr std::string_view kSuspendCommand = "suspend";
/// The report channel's descriptor in the child.
inline constexpr int kReportFd = 3;
/// Exit statuses of the child besides 0 (ran to an "end") and 1 (an "error").
inline constexpr int kExitUsage = 2;        ///< not started by a daemon, or an unreadable job
inline constexpr int kExitOutOfMemory = 3;  ///< std::bad_alloc reached the top
inline constexpr int kExitOrphaned = 4;     ///< its daemon was gone before it could start

/// One running child. The destructor kills and reaps it if it still runs.
class JobProcess {
 public:
  /// Forks and executes `executable run-job` with the limits applied in the child before exec
  /// (RLIMIT_AS, a SIGKILL when the spawning thread dies), then writes the spec to its stdin.
  /// Throws std::runtime_error when the process cannot be started.
  JobProcess(const std::filesystem::path& executable, const JobSpec& spec, const JobLimits& limits);
  ~JobProcess();
  JobProcess(const JobProcess&) = delete;
  JobProcess& operator=(const JobProcess&) = delete;

  pid_t pid() const { return pid_; }
  /// Sends one control command; false when the child no longer reads them.
  bool send(std::string_view command);
  /// The next report line, waiting at most `timeout`; nothing on a timeout or once the report
  /// channel has closed (reportClosed()). A line longer than kMaxReportLine closes the channel.
  std::optional<std::string> readLine(std::chrono::milliseconds timeout);
  bool reportClosed() const { return reportFd_ < 0; }
  /// Closes the control channel: the child stops as it does when its daemon is gone.
  void closeControl();
  /// SIGKILL (the wall-time limit, or a child that broke the protocol).
  void kill();
  /// Reaps the child: its wait status (waitpid). Waits at most `grace` for it to exit by itself
  /// and kills it after that.
  int wait(std::chrono::milliseconds grace);

  static constexpr std::size_t kMaxReportLine = 4u << 20;

 private:
  pid_t pid_ = -1;
  int controlFd_ = -1;  ///< write end of the child's stdin
  int reportFd_ = -1;   ///< read end of its fd 3
  std::string buffer_;  ///< report bytes after the last complete line
};

/// False in an AddressSanitizer build: its job processes run without RLIMIT_AS (ASan's shadow
/// memory reservation does not fit under any limit).
bool jobMemoryLimitEnforced();

/// "signal 11 (Segmentation fault)" for a wait status that ended in a signal, "exit status 5"
/// otherwise.
std::string describeWaitStatus(int status);

}  // namespace nbflip::server
