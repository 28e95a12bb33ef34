#pragma once
// A full disk without root: RLIMIT_FSIZE caps how far this process may write into any file, so a
// write past it fails (EFBIG, "File too large") or comes up short, as on a full disk. SIGXFSZ,
// which the kernel also sends, is ignored meanwhile. Process-wide: for tests that write nothing
// else at the same time.
#include <sys/resource.h>

#include <csignal>
#include <cstdint>

namespace nbflip::testing {

class FileSizeLimit {
 public:
  explicit FileSizeLimit(std::uint64_t bytes) {
    ::getrlimit(RLIMIT_FSIZE, &saved_);
    savedSignal_ = std::signal(SIGXFSZ, SIG_IGN);
    rlimit capped = saved_;
    capped.rlim_cur = static_cast<rlim_t>(bytes);
    ::setrlimit(RLIMIT_FSIZE, &capped);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &saved_);
    std::signal(SIGXFSZ, savedSignal_);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;

 private:
  rlimit saved_{};
  void (*savedSignal_)(int) = SIG_DFL;
};

}  // namespace nbflip::testing
