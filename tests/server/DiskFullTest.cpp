// A full disk: while the job store cannot write, POST /v1/jobs answers 507 (nothing stored, no
// 201 for a job that would sit queued forever), and once space is freed the same request is
// accepted and the job runs. The disk is a real one: a small tmpfs mounted for the test, which
// needs root (CAP_SYS_ADMIN); without it the test is skipped, saying so.
#include <sys/mount.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

/// A tmpfs of `megabytes` at `dir`, unmounted at the end.
class SmallDisk {
 public:
  SmallDisk(const std::filesystem::path& dir, int megabytes) : dir_(dir) {
    std::filesystem::create_directories(dir);
    const std::string options = "size=" + std::to_string(megabytes) + "m";
    if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) == 0)
      mounted_ = true;
    else
      why_ = std::strerror(errno);
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }

  /// Writes a file until the disk refuses another byte.
  void fill() {
    std::FILE* f = std::fopen((dir_ / "filler").c_str(), "wb");
    ASSERT_NE(f, nullptr);
    const std::string block(64 << 10, 'x');
    while (std::fwrite(block.data(), 1, block.size(), f) == block.size()) {
    }
    std::fclose(f);
    // Down to the last byte: the last partial block may have left a few.
    std::FILE* g = std::fopen((dir_ / "filler2").c_str(), "wb");
    if (g) {
      while (std::fputc('x', g) != EOF && std::fflush(g) == 0) {
      }
      std::fclose(g);
    }
  }
  void free() {
    std::filesystem::remove(dir_ / "filler");
    std::filesystem::remove(dir_ / "filler2");
  }

 private:
  std::filesystem::path dir_;
  bool mounted_ = false;
  std::string why_;
};

TEST(DiskFull, SubmissionsGet507WhileTheStoreCannotWriteAndWorkAgainAfter) {
  TempDir dir;
  SmallDisk disk(dir.path() / "disk", 16);
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << disk.why() << "): needs root";
  LocalDaemon d(testConfig(dir.path() / "disk" / "data"));
  Api api(d.port);
  const std::string before = api.submit(tinyScene(2));
  ASSERT_EQ(api.waitFor(before, "succeeded", 30s)["status"], "succeeded");

  disk.fill();
  for (int attempt = 0; attempt < 3; ++attempt) {
    auto r = api.post("/v1/jobs", tinyScene(2).dump());
    expectProblem(r, 507, "insufficient-storage");
    EXPECT_EQ(r->get_header_value("Retry-After"), "60");
    EXPECT_EQ(r->body.find(dir.path().string()), std::string::npos) << "a server path: " << r->body;
  }
  // Nothing half-made was left behind: one job, and no folder for the refused ones.
  EXPECT_EQ(body(api.get("/v1/jobs"))["count"], 1);
  std::size_t folders = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path() / "disk/data/jobs")) {
    (void)entry;
    ++folders;
  }
  EXPECT_EQ(folders, 1u);
  auto health = api.get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);

  disk.free();
  const std::string after = api.submit(tinyScene(2));
  ASSERT_FALSE(after.empty());
  const json job = api.waitFor(after, "succeeded", 30s);
  EXPECT_EQ(job["status"], "succeeded") << job.dump();
}

TEST(DiskFull, AWorkerWaitsOutAFullStoreWithoutSpinningAndCarriesOn) {
  TempDir dir;
  SmallDisk disk(dir.path() / "disk", 16);
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << disk.why() << "): needs root";
  const auto log = dir.path() / "daemon.log";
  ChildDaemon daemon(dir.path() / "disk" / "data", log);
  Api api(daemon.port());
  const std::string running = api.submit(tinyScene(400, 16, "long"));
  const std::string waiting = api.submit(tinyScene(2, 8, "short"));
  ASSERT_GE(api.waitForFrames(running, 2), 2);

  // The running job can record nothing more, and the queued one cannot be claimed.
  disk.fill();
  const auto attemptsLogged = [&] {
    return logLines(log, "cannot record the job's end: the job store's disk is full") +
           logLines(log, "the job store's disk is full; no job starts until space is freed");
  };
  // The first attempt comes once the running job next writes and stops, which on a loaded
  // machine can take seconds: wait for it, then watch the worker for 4 s. Its pauses double
  // from 1 s (retries at +1 s and +3 s) and the claim loop logs a full store once, so 4 lines
  // at most; a worker that retries without pausing logs hundreds.
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (attemptsLogged() == 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(100ms);
  ASSERT_GE(attemptsLogged(), 1) << readFile(log);
  std::this_thread::sleep_for(4s);
  const int attempts = attemptsLogged();
  EXPECT_LE(attempts, 4) << "the worker retries a full store without pausing";
  EXPECT_EQ(api.job(waiting)["status"], "queued");

  disk.free();
  // The stopped job's end is recorded within the pause (at most 30 s; here 4 s at most), and
  // then the queue moves again.
  const json last = api.waitFor(waiting, "succeeded", 30s);
  EXPECT_EQ(last["status"], "succeeded") << last.dump();
  const json stopped = api.job(running);
  const std::string status = stopped.value("status", "");
  EXPECT_NE(status, "") << "the stopped job is gone";
  EXPECT_NE(status, "running") << "the stopped job's end was never recorded";
  const std::string error = stopped["error"].is_string() ? stopped["error"] : "";
  EXPECT_EQ(error.find(dir.path().string()), std::string::npos) << "a server path: " << error;
  EXPECT_EQ(error.find(".tmp."), std::string::npos) << "names a temporary file: " << error;
  std::printf("full-store attempts logged within 4 s of the first: %d; the stopped job: %s (%s)\n",
              attempts, status.c_str(), error.c_str());
  EXPECT_FALSE(daemon.exitWithin(0ms));
}

}  // namespace
}  // namespace nbflip::server::test
