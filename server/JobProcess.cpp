#include "server/JobProcess.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

extern char** environ;

namespace nbflip::server {

namespace {

using Clock = std::chrono::steady_clock;

// AddressSanitizer reserves about 20 TB of address space for its shadow memory when a process
// starts, so an ASan build of the job process aborts at exec under any RLIMIT_AS the daemon could
// choose. A sanitizer build (make test-asan) therefore runs its jobs without the address-space
// limit: the daemon warns once at start (Daemon.cpp), and the test of the limit itself is
// labelled no-asan (tests/NoAsanTests.cmake).
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSpaceLimitWorks = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSpaceLimitWorks = false;
#else
constexpr bool kAddressSpaceLimitWorks = true;
#endif
#else
constexpr bool kAddressSpaceLimitWorks = true;
#endif

std::string systemError(const std::string& what) {
  return what + ": " + std::strerror(errno);
}

/// The pipe's end moved to a descriptor >= 10 (close-on-exec), so that the child's dup2 onto
/// 0 and 3 never finds it already there.
int highDescriptor(int fd) {
  const int high = fcntl(fd, F_DUPFD_CLOEXEC, 10);
  ::close(fd);
  if (high < 0) throw std::runtime_error(systemError("job process: fcntl"));
  return high;
}

/// Writes all of `data` within `deadline`; false when the reader is gone (EPIPE) or too slow.
/// SIGPIPE is blocked around the write and a pending one consumed, so a dead child neither kills
/// the daemon nor leaves the signal for another thread (no process-wide SIG_IGN needed).
bool writeAll(int fd, std::string_view data, Clock::time_point deadline) {
  sigset_t pipeSignal, old;
  sigemptyset(&pipeSignal);
  sigaddset(&pipeSignal, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipeSignal, &old);
  bool ok = true;
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n > 0) {
      data.remove_prefix(static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      pollfd p{fd, POLLOUT, 0};
      if (left > 0 && ::poll(&p, 1, static_cast<int>(left)) >= 0) continue;
    }
    ok = false;
    break;
  }
  if (!ok && errno == EPIPE) {
    const timespec zero{0, 0};
    sigtimedwait(&pipeSignal, nullptr, &zero);
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  return ok;
}

/// In the forked child, before exec: only async-signal-safe calls from here on.
[[noreturn]] void execJobRunner(const char* exe, char* const argv[], pid_t parent, int controlFd,
                                int reportFd, const rlimit* addressSpace) {
  // The kernel kills this process when the thread that forked it ends (for a worker thread:
  // the daemon stopped or died). The daemon may have died before the prctl: then the parent
  // is already someone else.
  if (::prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || ::getppid() != parent) ::_exit(kExitOrphaned);
  if (::dup2(controlFd, 0) < 0 || ::dup2(reportFd, kReportFd) < 0) ::_exit(127);
  // Nothing of the daemon's (its listening socket, the database, other jobs' pipes) leaks into
  // the job: a child holding the socket would keep the port after the daemon died.
  if (::syscall(SYS_close_range, kReportFd + 1, ~0U, 0) != 0) {
    for (int fd = kReportFd + 1; fd < 65536; ++fd)
      ::close(fd);
  }
  if (addressSpace && ::setrlimit(RLIMIT_AS, addressSpace) != 0) ::_exit(127);
  // The daemon relays SIGTERM and SIGINT as "suspend" over the control channel; a Ctrl-C sent
  // to the terminal's whole process group must not kill the job before it checkpoints.
  sigset_t mask;
  sigemptyset(&mask);
  sigaddset(&mask, SIGTERM);
  sigaddset(&mask, SIGINT);
  ::sigprocmask(SIG_SETMASK, &mask, nullptr);
  ::execve(exe, argv, environ);
  ::_exit(127);
}

}  // namespace

bool jobMemoryLimitEnforced() {
  return kAddressSpaceLimitWorks;
}

std::string toJson(const JobSpec& spec) {
  return nlohmann::json{{"id", spec.id},           {"dir", spec.dir.string()},
                        {"scene", spec.sceneJson}, {"meshes", spec.meshesJson},
                        {"resume", spec.resume},   {"threads", spec.threads}}
      .dump();
}

JobSpec jobSpecFromJson(std::string_view line) {
  const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
  if (!j.is_object()) throw std::runtime_error("the job is not a JSON object");
  try {
    JobSpec spec;
    spec.id = j.at("id").get<std::string>();
    spec.dir = j.at("dir").get<std::string>();
    spec.sceneJson = j.at("scene").get<std::string>();
    spec.meshesJson = j.at("meshes").get<std::string>();
    spec.resume = j.at("resume").get<bool>();
    spec.threads = j.at("threads").get<int>();
    if (spec.dir.empty() || spec.threads < 1) throw std::runtime_error("empty dir or no threads");
    return spec;
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("the job is incomplete: ") + e.what());
  }
}

JobProcess::JobProcess(const std::filesystem::path& executable, const JobSpec& spec,
                       const JobLimits& limits) {
  int control[2], report[2];
  if (::pipe2(control, O_CLOEXEC) != 0) throw std::runtime_error(systemError("job process: pipe"));
  if (::pipe2(report, O_CLOEXEC) != 0) {
    ::close(control[0]);
    ::close(control[1]);
    throw std::runtime_error(systemError("job process: pipe"));
  }
  const int childControl = highDescriptor(control[0]);
  const int childReport = highDescriptor(report[1]);
  controlFd_ = control[1];
  reportFd_ = report[0];

  // Everything the child touches is prepared here: after fork it may not allocate.
  const std::string exe = executable.string();
  std::string mode = "run-job";
  std::vector<char*> argv = {const_cast<char*>(exe.c_str()), mode.data(), nullptr};
  rlimit addressSpace{};
  const bool limitMemory = kAddressSpaceLimitWorks && limits.addressSpaceBytes > 0;
  if (limitMemory) {
    ::getrlimit(RLIMIT_AS, &addressSpace);
    const rlim_t want = static_cast<rlim_t>(limits.addressSpaceBytes);
    addressSpace.rlim_cur =
        addressSpace.rlim_max == RLIM_INFINITY ? want : std::min(want, addressSpace.rlim_max);
    addressSpace.rlim_max = addressSpace.rlim_cur;
  }
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ == 0)
    execJobRunner(exe.c_str(), argv.data(), parent, childControl, childReport,
                  limitMemory ? &addressSpace : nullptr);
  const int forkError = errno;
  ::close(childControl);
  ::close(childReport);
  if (pid_ < 0) {
    ::close(controlFd_);
    ::close(reportFd_);
    errno = forkError;
    throw std::runtime_error(systemError("job process: fork"));
  }
  ::fcntl(controlFd_, F_SETFL, O_NONBLOCK);
  // A child that died at exec shows as a closed pipe here and as exit 127 in wait().
  writeAll(controlFd_, toJson(spec) + "\n", Clock::now() + std::chrono::seconds(30));
}

JobProcess::~JobProcess() {
  if (pid_ > 0) {
    kill();
    wait(std::chrono::milliseconds(0));
  }
  if (controlFd_ >= 0) ::close(controlFd_);
  if (reportFd_ >= 0) ::close(reportFd_);
}

bool JobProcess::send(std::string_view command) {
  if (controlFd_ < 0) return false;
  std::string line(command);
  line += '\n';
  return writeAll(controlFd_, line, Clock::now() + std::chrono::seconds(1));
}

std::optional<std::string> JobProcess::readLine(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    const std::size_t newline = buffer_.find('\n');
    if (newline != std::string::npos) {
      std::string line = buffer_.substr(0, newline);
      buffer_.erase(0, newline + 1);
      return line;
    }
    if (reportFd_ < 0) return std::nullopt;
    if (buffer_.size() > kMaxReportLine) {
      // Not a report any more: stop reading, the worker kills the child.
      ::close(reportFd_);
      reportFd_ = -1;
      buffer_.clear();
      return std::nullopt;
    }
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    pollfd p{reportFd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(std::max<long long>(0, left)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) return std::nullopt;
    char chunk[65536];
    const ssize_t n = ::read(reportFd_, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ::close(reportFd_);
      reportFd_ = -1;
      // An unterminated last line is no report (the child died writing it).
      buffer_.clear();
      return std::nullopt;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

void JobProcess::closeControl() {
  if (controlFd_ >= 0) ::close(controlFd_);
  controlFd_ = -1;
}

void JobProcess::kill() {
  if (pid_ > 0) ::kill(pid_, SIGKILL);
}

int JobProcess::wait(std::chrono::milliseconds grace) {
  int status = 0;
  const auto deadline = Clock::now() + grace;
  for (;;) {
    const pid_t done = ::waitpid(pid_, &status, WNOHANG);
    if (done == pid_) break;
    if (done < 0 && errno != EINTR) break;
    if (Clock::now() >= deadline) {
      ::kill(pid_, SIGKILL);
      while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
      }
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  pid_ = -1;
  closeControl();
  return status;
}

std::string describeWaitStatus(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::sigdescr_np(sig);
    return "signal " + std::to_string(sig) + (name ? std::string(" (") + name + ")" : "");
  }
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  return "wait status " + std::to_string(status);
}

}  // namespace nbflip::server
