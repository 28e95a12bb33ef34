// A restart loses nothing: nbflipd runs as a child process, is stopped mid-job (SIGTERM, and
// separately SIGKILL), and a new process on the same data dir finishes the job without touching
// the frames that were already finished.
#include <gtest/gtest.h>

#include <map>

#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

constexpr int kFrames = 16;

std::vector<std::string> statusHistory(Api& api, const std::string& id) {
  std::vector<std::string> statuses;
  for (const SseEvent& e : parseSse(api.get("/v1/jobs/" + id + "/events")->body))
    if (e.type == "status") statuses.push_back(e.data["status"]);
  return statuses;
}

void restartMidJob(int stopSignal) {
  TempDir dir;
  const auto data = dir.path() / "data";
  std::string id;
  std::map<std::string, std::string> before;
  {
    ChildDaemon daemon(data, dir.path() / "first.log");
    Api api(daemon.port());
    id = api.submit(tinyScene(kFrames));
    ASSERT_FALSE(id.empty());
    ASSERT_GE(api.waitForFrames(id, 4), 4);
    // The job runs in a process of its own, which the stop reaches (SIGTERM: through its
    // control channel, to checkpoint; SIGKILL: the kernel's parent-death signal).
    ASSERT_FALSE(childProcesses(daemon.pid()).empty());
    daemon.signal(stopSignal);
    const int exit = daemon.wait();
    if (stopSignal == SIGTERM) {
      EXPECT_EQ(exit, 0);
    } else {
      EXPECT_EQ(exit, 128 + SIGKILL);
    }
    before = frameFiles(data / "jobs" / id / "frames");
  }
  int lastBefore = -1;
  for (const auto& [name, bytes] : before)
    lastBefore = std::max(lastBefore, frameOf(name));
  ASSERT_GE(lastBefore, 3);
  ASSERT_LT(lastBefore, kFrames) << "the job finished before the stop; the test proves nothing";

  ChildDaemon daemon(data, dir.path() / "second.log");
  Api api(daemon.port());
  const json job = api.waitFor(id, "succeeded", 120s);
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  EXPECT_EQ(job["progress"]["frame"], kFrames);
  EXPECT_EQ(body(api.get("/v1/jobs/" + id + "/frames"))["count"], kFrames + 1);
  const json stats = body(api.get("/v1/jobs/" + id + "/stats"));
  ASSERT_EQ(stats.size(), static_cast<std::size_t>(kFrames + 1));
  for (int f = 0; f <= kFrames; ++f)
    EXPECT_EQ(stats[f]["frame"], f);

  // Frames finished before the stop are byte for byte what they were. After SIGTERM the job
  // checkpointed where it stood; after SIGKILL it resumes from the last frame's checkpoint, so
  // only the frame being written at the kill may be recomputed.
  const auto after = frameFiles(data / "jobs" / id / "frames");
  int compared = 0;
  for (const auto& [name, bytes] : before) {
    if (stopSignal == SIGKILL && frameOf(name) == lastBefore) continue;
    ASSERT_TRUE(after.count(name)) << name;
    EXPECT_TRUE(after.at(name) == bytes) << name << " changed";
    ++compared;
  }
  EXPECT_GE(compared, 4);

  const auto statuses = statusHistory(api, id);
  EXPECT_EQ(statuses,
            (std::vector<std::string>{"queued", "running", "queued", "running", "succeeded"}));
  // And the event log announced every frame exactly once across both processes.
  std::map<int, int> frameEvents;
  for (const SseEvent& e : parseSse(api.get("/v1/jobs/" + id + "/events")->body))
    if (e.type == "frame") ++frameEvents[e.data["frame"].get<int>()];
  EXPECT_EQ(frameEvents.size(), static_cast<std::size_t>(kFrames + 1));
  for (const auto& [frame, n] : frameEvents)
    EXPECT_EQ(n, 1) << "frame " << frame;
}

TEST(Restart, GracefulStopMidJobResumesFromTheCheckpoint) {
  restartMidJob(SIGTERM);
}

TEST(Restart, HardKillMidJobLosesNothing) {
  restartMidJob(SIGKILL);
}

TEST(Restart, QueuedJobsStayQueuedInOrder) {
  TempDir dir;
  const auto data = dir.path() / "data";
  std::vector<std::string> ids;
  {
    ChildDaemon daemon(data, dir.path() / "first.log");
    Api api(daemon.port());
    ids.push_back(api.submit(tinyScene(200)));
    ASSERT_EQ(api.waitFor(ids[0], "running")["status"], "running");
    for (int i = 0; i < 3; ++i)
      ids.push_back(api.submit(tinyScene(1, 8, std::string("q").append(std::to_string(i)))));
    daemon.signal(SIGKILL);
    daemon.wait();
  }
  ChildDaemon daemon(data, dir.path() / "second.log");
  Api api(daemon.port());
  // The interrupted job runs first again; cancel it so the queued ones follow in order.
  ASSERT_EQ(api.waitFor(ids[0], "running")["status"], "running");
  EXPECT_EQ(body(api.get("/v1/jobs?status=queued"))["count"], 3);
  api.post("/v1/jobs/" + ids[0] + "/cancel", "");
  std::vector<std::string> finishedAt;
  for (std::size_t i = 1; i < ids.size(); ++i) {
    const json j = api.waitFor(ids[i], "succeeded");
    ASSERT_EQ(j["status"], "succeeded");
    finishedAt.push_back(j["finished_at"]);
  }
  EXPECT_TRUE(std::is_sorted(finishedAt.begin(), finishedAt.end()));
}

}  // namespace
}  // namespace nbflip::server::test
