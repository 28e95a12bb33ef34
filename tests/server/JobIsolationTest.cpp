// Each job runs in its own process (server/JobProcess.h): a crash, an abort or an exhausted
// memory limit fails that job alone, cancel and shutdown reach the process, and the process
// never outlives its daemon. The crash comes from the job runner's test hook
// (NBFLIP_TEST_CRASH_AT_FRAME, server/JobRunner.h).
#include <gtest/gtest.h>

#include <cstdlib>

#include "ServerTestSupport.h"
#include "server/JobLimits.h"
#include "server/JobProcess.h"
#include "server/JobStore.h"
#include "solver/scene/SceneJson.h"

namespace nbflip::server::test {
namespace {

/// Sets an environment variable for the daemons started while it lives (each copies the
/// environment at start).
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() { ::unsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
};

/// Waits until `pid` has a child process; returns it (0 after the timeout).
pid_t waitForJobProcess(pid_t pid, std::chrono::milliseconds timeout = 10000ms) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    for (pid_t child : childProcesses(pid))
      if (processAlive(child)) return child;
    std::this_thread::sleep_for(10ms);
  }
  return 0;
}

bool diesWithin(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (processAlive(pid)) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(10ms);
  }
  return true;
}

/// Submits a job far longer than any test and waits for its second frame; returns the job's id
/// and sets `process` to the pid of its job process (0 if there is none).
std::string startLongJob(ChildDaemon& daemon, Api& api, pid_t* process) {
  const std::string id = api.submit(tinyScene(400, 16, "long"));
  *process = api.waitForFrames(id, 2) >= 2 ? waitForJobProcess(daemon.pid()) : 0;
  return id;
}

std::vector<std::string> statusHistory(Api& api, const std::string& id) {
  std::vector<std::string> statuses;
  for (const SseEvent& e : parseSse(api.get("/v1/jobs/" + id + "/events")->body))
    if (e.type == "status") statuses.push_back(e.data["status"]);
  return statuses;
}

TEST(JobIsolation, ASegfaultingJobFailsAloneWhileAnotherSucceeds) {
  TempDir dir;
  const auto data = dir.path() / "data";
  const ScopedEnv crashFrame("NBFLIP_TEST_CRASH_AT_FRAME", "3");
  const ScopedEnv crashScene("NBFLIP_TEST_CRASH_SCENE", "boom");
  ChildDaemon daemon(data, dir.path() / "daemon.log", "127.0.0.1:0", true, 2);
  const pid_t pid = daemon.pid();
  Api api(daemon.port());
  const std::size_t rssBefore = residentBytes(pid);

  const std::string good = api.submit(tinyScene(12, 16, "good"));
  const std::string boom = api.submit(tinyScene(8, 16, "boom"));
  const json failed = api.waitFor(boom, "failed", 30s);
  ASSERT_EQ(failed["status"], "failed") << failed.dump();
  const std::string error = failed["error"];
  EXPECT_NE(error.find("the solver crashed: signal 11 (Segmentation fault) at frame 3"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("twice"), std::string::npos) << error;
  EXPECT_EQ(error.find(dir.path().string()), std::string::npos) << "a server path: " << error;
  EXPECT_EQ(failed["progress"]["frame"], 2);
  // Retried once (from its checkpoint), then failed: never an endless loop.
  EXPECT_EQ(statusHistory(api, boom),
            (std::vector<std::string>{"queued", "running", "queued", "running", "failed"}));

  const json ok = api.waitFor(good, "succeeded", 60s);
  ASSERT_EQ(ok["status"], "succeeded") << ok.dump();
  EXPECT_EQ(body(api.get("/v1/jobs/" + good + "/frames"))["count"], 13);
  EXPECT_TRUE(ok["error"].is_null());

  // The same daemon process, still answering, holding no solver memory.
  EXPECT_FALSE(daemon.exitWithin(0ms)) << "the daemon died";
  EXPECT_EQ(daemon.pid(), pid);
  auto health = api.get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  const std::size_t rssAfter = residentBytes(pid);
#ifndef __SANITIZE_ADDRESS__
  // Not under AddressSanitizer: its allocator keeps freed memory resident on purpose (the
  // quarantine that catches a use after free, 256 MB by default), so RSS says nothing there;
  // LeakSanitizer looks for leaks in that build instead.
  EXPECT_LT(rssAfter, rssBefore + (50u << 20)) << rssBefore << " -> " << rssAfter;
#endif
  std::printf("daemon RSS: %zu kB before, %zu kB after a crashed and a finished job\n",
              rssBefore >> 10, rssAfter >> 10);
  EXPECT_TRUE(childProcesses(pid).empty());
}

TEST(JobIsolation, CancelReachesTheRunningJobProcess) {
  TempDir dir;
  ChildDaemon daemon(dir.path() / "data", dir.path() / "daemon.log");
  Api api(daemon.port());
  pid_t child = 0;
  const std::string id = startLongJob(daemon, api, &child);
  ASSERT_GT(child, 0) << "the job does not run in a process of its own";

  auto r = api.post("/v1/jobs/" + id + "/cancel", "");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  const json job = api.waitFor(id, "cancelled", 10s);
  EXPECT_EQ(job["status"], "cancelled") << job.dump();
  EXPECT_TRUE(diesWithin(child, 2000ms));
  EXPECT_LT(job["progress"]["frame"].get<int>(), 400);
}

TEST(JobIsolation, SigtermCheckpointsTheJobProcessAndRequeuesTheJob) {
  TempDir dir;
  const auto data = dir.path() / "data";
  std::string id;
  {
    ChildDaemon daemon(data, dir.path() / "first.log");
    Api api(daemon.port());
    pid_t child = 0;
    id = startLongJob(daemon, api, &child);
    ASSERT_GT(child, 0);
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(), 0);
    EXPECT_FALSE(processAlive(child));
  }
  EXPECT_TRUE(std::filesystem::exists(data / "jobs" / id / "checkpoint.h5"));
  const std::string log = readFile(dir.path() / "first.log");
  EXPECT_NE(log.find("job suspended for restart"), std::string::npos) << log;

  ChildDaemon daemon(data, dir.path() / "second.log");
  Api api(daemon.port());
  const json job = api.job(id);
  EXPECT_TRUE(job["status"] == "queued" || job["status"] == "running") << job.dump();
  EXPECT_GT(waitForJobProcess(daemon.pid()), 0) << "the requeued job did not start again";
}

TEST(JobIsolation, KillNineOfTheDaemonLeavesNoJobProcess) {
  TempDir dir;
  ChildDaemon daemon(dir.path() / "data", dir.path() / "daemon.log");
  Api api(daemon.port());
  pid_t child = 0;
  startLongJob(daemon, api, &child);
  ASSERT_GT(child, 0);
  daemon.signal(SIGKILL);
  EXPECT_EQ(daemon.wait(), 128 + SIGKILL);
  EXPECT_TRUE(diesWithin(child, 2000ms)) << "job process " << child << " outlived its daemon";
}

TEST(JobIsolation, AJobOverItsMemoryLimitFailsWithOutOfMemory) {
  TempDir dir;
  // 450 MB holds the process (its libraries and one thread), not a 128^3 FLIP grid and its
  // 16 million particles.
  ChildDaemon daemon(dir.path() / "data", dir.path() / "daemon.log", "127.0.0.1:0", true, 1,
                     {"--job-memory-mb", "450"});
  Api api(daemon.port());
  json scene = tinyScene(4, 128, "big");
  scene["solver"] = {{"method", "flip"}};
  const std::string id = api.submit(scene);
  const json job = api.waitFor(id, "failed", 30s);
  ASSERT_EQ(job["status"], "failed") << job.dump();
  const std::string error = job["error"];
  EXPECT_NE(error.find("the solver ran out of memory (limit 472 MB) at frame 0"), std::string::npos)
      << error;
  EXPECT_FALSE(daemon.exitWithin(0ms));
  EXPECT_EQ(api.get("/healthz")->status, 200);
}

TEST(JobIsolation, WallTimeLimitKillsTheJobProcess) {
  TempDir dir;
  ChildDaemon daemon(dir.path() / "data", dir.path() / "daemon.log", "127.0.0.1:0", true, 1,
                     {"--job-wall-seconds", "1"});
  Api api(daemon.port());
  const std::string id = api.submit(tinyScene(400, 16, "long"));
  const json job = api.waitFor(id, "failed", 20s);
  ASSERT_EQ(job["status"], "failed") << job.dump();
  EXPECT_NE(job["error"].get<std::string>().find("longer than this server's limit of 1 s"),
            std::string::npos)
      << job.dump();
  EXPECT_TRUE(childProcesses(daemon.pid()).empty());
}

// The job process on its own: the daemon's channel, driven by hand.
class JobProcessTest : public ::testing::Test {
 protected:
  JobSpec spec(int frames) {
    const json scene = toJson(*parseScene(tinyScene(frames, 16, "direct")).scene);
    JobSpec s;
    s.id = "direct";
    s.dir = dir_.path() / "run";
    s.sceneJson = scene.dump();
    s.meshesJson = "{}";
    s.threads = 1;
    return s;
  }
  static std::filesystem::path nbflipd() {
    return std::string(NBFLIP_BINARY_DIR) + "/server/nbflipd";
  }
  /// Report lines until one of `type` arrives (or the channel closes); returns that one.
  static json until(JobProcess& p, const std::string& type) {
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (!p.reportClosed() && std::chrono::steady_clock::now() < deadline) {
      const auto line = p.readLine(100ms);
      if (!line) continue;
      const json j = json::parse(*line);
      if (j.value("type", "") == type) return j;
    }
    return json();
  }
  TempDir dir_;
};

TEST_F(JobProcessTest, IgnoresBogusControlMessagesAndObeysCancel) {
  JobProcess p(nbflipd(), spec(400), JobLimits{});
  ASSERT_FALSE(until(p, "frame").is_null());
  EXPECT_TRUE(p.send("xyzzy"));
  EXPECT_TRUE(p.send(std::string(100000, 'c')));  // overlong, and starts like "cancel"
  EXPECT_TRUE(p.send("cancel now"));
  EXPECT_TRUE(p.send(std::string("\x00\xff{}", 4)));
  const json frame = until(p, "frame");
  ASSERT_FALSE(frame.is_null()) << "the process stopped on a bogus message";
  EXPECT_TRUE(p.send(kCancelCommand));
  const json end = until(p, "end");
  EXPECT_EQ(end.value("outcome", ""), "cancelled") << end.dump();
  const int status = p.wait(5000ms);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << describeWaitStatus(status);
}

TEST_F(JobProcessTest, StopsWhenItsControlChannelCloses) {
  JobProcess p(nbflipd(), spec(400), JobLimits{});
  ASSERT_FALSE(until(p, "frame").is_null());
  const pid_t pid = p.pid();
  p.closeControl();
  EXPECT_TRUE(diesWithin(pid, 5000ms));
  const int status = p.wait(0ms);
  EXPECT_TRUE(WIFEXITED(status)) << describeWaitStatus(status);
}

TEST_F(JobProcessTest, SuspendWritesACheckpoint) {
  JobProcess p(nbflipd(), spec(400), JobLimits{});
  ASSERT_FALSE(until(p, "frame").is_null());
  EXPECT_TRUE(p.send(kSuspendCommand));
  EXPECT_EQ(until(p, "end").value("outcome", ""), "suspended");
  EXPECT_EQ(WEXITSTATUS(p.wait(5000ms)), 0);
  EXPECT_TRUE(std::filesystem::exists(dir_.path() / "run" / "checkpoint.h5"));
}

TEST(JobRunner, RefusesToRunWithoutADaemon) {
  const std::string command = std::string(NBFLIP_BINARY_DIR) +
                              "/server/nbflipd run-job "
                              "</dev/null 3>&- 2>/dev/null";
  const int status = std::system(command.c_str());
  EXPECT_EQ(WEXITSTATUS(status), kExitUsage);
}

TEST(JobProcessStatus, NamesTheSignal) {
  EXPECT_EQ(describeWaitStatus(SIGSEGV), "signal 11 (Segmentation fault)");
  EXPECT_EQ(describeWaitStatus(SIGABRT), "signal 6 (Aborted)");
  EXPECT_EQ(describeWaitStatus(5 << 8), "exit status 5");
}

TEST(JobLimitsTest, TheEstimateGrowsWithTheGridAndTheFlagsScaleOrReplaceIt) {
  const Scene small = *parseScene(tinyScene(4, 16)).scene;
  const Scene large = *parseScene(tinyScene(4, 128)).scene;
  const std::uint64_t s = estimateJobMemoryBytes(small, 0);
  const std::uint64_t l = estimateJobMemoryBytes(large, 0);
  // 16^3 cells: 400 bytes each and 2 * 8 particles of 64 bytes each.
  EXPECT_EQ(s, 4096u * (400u + 16u * 64u));
  EXPECT_EQ(l, 512u * s);
  EXPECT_EQ(estimateJobMemoryBytes(small, 1000), s + 16000u);

  const JobLimits plain = jobLimits(large, 0, 2, JobLimitSettings{});
  const JobLimits doubled = jobLimits(large, 0, 2, JobLimitSettings{2.0, 0, 0.0});
  EXPECT_EQ(doubled.addressSpaceBytes - plain.addressSpaceBytes, l);
  EXPECT_EQ(plain.threads, 2);
  const JobLimits fixed = jobLimits(large, 0, 1, JobLimitSettings{1.0, 300u << 20, 7.0});
  EXPECT_EQ(fixed.addressSpaceBytes, 300u << 20);
  EXPECT_EQ(fixed.wallSeconds, 7.0);
  EXPECT_EQ(formatBytes(2'100'000'000u), "2.1 GB");
  EXPECT_EQ(formatBytes(350'000'000u), "350 MB");
}

// The store side of crash retries (retryAfterCrash) is in the job-store contract suite,
// tests/server/JobStoreTest.cpp, for both stores.

}  // namespace
}  // namespace nbflip::server::test
